"""Command-line and config plumbing shared by every Hydra entry point.

* ``seed=A..B`` on the command line expands to a multirun over seeds A..B (inclusive), exactly
  like ``-m seed=range(A,B+1)``; it composes with other sweeps (``experiment=a,b seed=0..4``).
* Bad input (a malformed range, an unknown experiment, an impossible setting) ends the program
  with one line on stderr naming the setting and exit code 2 (:func:`fail`).
* :func:`run_entry` wraps a Hydra main so that those errors never print a traceback; a sweep
  checks the env settings of all its jobs before it launches any (:func:`precheck_sweep`), so a
  bad one fails the same way under every launcher (joblib, submitit_local, submitit_slurm).
"""

from __future__ import annotations

import re
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

from omegaconf import OmegaConf

from rmpl.errors import UsageError, fail  # also imported from here by older code

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"

# conf/hydra/launcher/submitit_{local,slurm}.yaml keep the plugin's names (hydra/launcher=
# submitit_slurm) with rmpl's resources; Hydra checks such a file against the plugin's schema of
# the same name and warns that this is deprecated. Module level: submitit jobs import this module
# (the pickled entry point refers to it) before they compose their config.
warnings.filterwarnings("ignore", message=r"\s*'hydra/launcher/submitit_\w+' is validated")
_RANGE = re.compile(r"^(?P<key>[\w.]+)=(?P<a>[^.=,]*)\.\.(?P<b>[^.=,]*)$")


def bad_input() -> tuple[type[Exception], ...]:
    """Exceptions that mean bad input (one line, exit 2) rather than a bug."""
    from rmpl.env.task import ConfigError

    return (UsageError, ConfigError)


PATH_KEYS = (
    "run",
    "checkpoint",
    "trainer.extend_from",
    "hydra.run.dir",
    "hydra.sweep.dir",
)  # paths


def quote_paths(argv: list[str]) -> list[str]:
    """Quote path values that Hydra's override grammar would split (``,``) or misparse (``=``):
    the run directories rmpl writes are named ``KEY=VALUE,KEY=VALUE``, so
    ``run=outputs/train/x/debug=smoke,seed=1`` must reach Hydra as one string."""
    out = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if (
            sep
            and key in PATH_KEYS
            and value[:1] not in ("'", '"')
            and any(c in value for c in "=,")
        ):
            q = "'" if "'" not in value else '"'
            arg = f"{key}={q}{value}{q}"
        out.append(arg)
    return out


def expand_ranges(argv: list[str]) -> list[str]:
    """Rewrite ``key=A..B`` into ``key=range(A,B+1)`` and add ``-m`` when any sweep is present."""
    out, sweep = [], False
    for arg in argv:
        m = _RANGE.match(arg)
        if m:
            key, a, b = m["key"], m["a"], m["b"]
            if not (re.fullmatch(r"-?\d+", a) and re.fullmatch(r"-?\d+", b)):
                raise UsageError(f"{key}={a}..{b}: a range needs two integers, e.g. {key}=0..4")
            lo, hi = int(a), int(b)
            if hi < lo:
                raise UsageError(
                    f"{key}={a}..{b}: the range is empty (end below start); e.g. {key}=0..4"
                )
            out.append(f"{key}=range({lo},{hi + 1})")
            sweep = True
        else:
            if "=" in arg and not arg.startswith("-") and _is_sweep_value(arg.split("=", 1)[1]):
                sweep = True
            out.append(arg)
    if sweep and not any(a in ("-m", "--multirun") for a in out):
        out.insert(0, "-m")
    return out


def _is_sweep_value(v: str) -> bool:
    if v.startswith(("range(", "choice(", "glob(")):
        return True
    depth, quote = 0, None
    for ch in v:
        if quote:  # a quoted value ('a,b' or "a,b") is one value, commas and all
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "[({":
            depth += 1
        elif ch in "])}":
            depth -= 1
        elif ch == "," and depth == 0:
            return True
    return False


def check_experiment_names(argv: list[str]) -> None:
    """An unknown ``experiment=`` fails with the list of known ones (before Hydra starts)."""
    known = sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml"))
    for arg in argv:
        if arg.startswith("experiment="):
            for name in arg.split("=", 1)[1].split(","):
                if name and name not in known:
                    raise UsageError(f"experiment={name} is unknown; known: {', '.join(known)}")


def flatten(node, prefix: str = "") -> dict:
    """A nested dict as ``{"a.b.c": leaf}`` (lists are leaves)."""
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            out.update(flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: node}


def job_dirname(
    overrides: str,
    run: str | None = None,
    checkpoint: str | None = None,
    extend_from: str | None = None,
) -> str:
    """A job's directory name: its overrides (Hydra's ``override_dirname``), then the run or
    checkpoint an evaluation reads (``run=sweeps+study+x_s0``: the path with ``/`` as ``+``), so
    that evaluations of different runs get directories of their own, and the run a training
    job extends (``trainer.extend_from``, as ``extend_from=...``). Paths outside the working
    directory keep their last three components."""
    parts = [overrides] if overrides else []
    for key, path in (("run", run), ("checkpoint", checkpoint), ("extend_from", extend_from)):
        if path:
            p = Path(str(path))
            try:
                p = p.resolve().relative_to(Path.cwd().resolve())
            except ValueError:
                p = Path(*p.resolve().parts[-3:])
            parts.append(f"{key}={'+'.join(p.parts)}")
    return ",".join(parts)


def register_resolvers() -> None:
    """Custom OmegaConf resolvers: ``rmpl_job_dir`` (:func:`job_dirname`, conf/config.yaml)."""
    OmegaConf.register_new_resolver(
        "rmpl_job_dir",
        lambda o, r=None, c=None, e=None: job_dirname(o or "", r, c, e),
        replace=True,
    )


register_resolvers()  # module level too: a process that composes rmpl's config (a submitit job,
# a test) imports this module first


def run_entry(hydra_main: Callable[[], object], job_name: str | None = None) -> None:
    """Run a ``@hydra.main`` function with range expansion and one-line errors."""
    register_resolvers()
    try:
        argv = expand_ranges(quote_paths(sys.argv[1:]))
        check_experiment_names(argv)
    except UsageError as e:
        fail(str(e))
    precheck_sweep(argv)
    if job_name and not any(a.startswith("hydra.job.name=") for a in argv):
        argv = with_override(argv, f"hydra.job.name={job_name}")
    sys.argv = [sys.argv[0], *argv]
    try:
        hydra_main()
    except UsageError as e:
        fail(str(e))


def precheck_sweep(argv: list[str]) -> None:
    """A sweep stops on an impossible env setting of any of its jobs before it launches one
    (one line, exit 2), whatever the launcher: a SLURM array is not queued to fail job by job.

    Only what Hydra can compose is checked (the env config of every job, as
    :func:`rmpl.settings.task_config` builds it); anything else is left to Hydra and to the jobs.
    """
    if not any(a in ("-m", "--multirun") for a in argv):
        return
    overrides = [a for a in argv if "=" in a and not a.startswith(("-", "hydra.", "hydra/"))]
    try:
        from hydra import compose, initialize_config_dir
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
        from hydra.core.override_parser.overrides_parser import OverridesParser

        parsed = OverridesParser.create().parse_overrides(overrides)
        jobs = BasicSweeper.split_arguments(parsed, max_batch_size=None)[0]
        envs = {}
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            for job in jobs:
                env = to_container(compose("config", overrides=list(job)).env)
                envs.setdefault(repr(sorted(env.items())), env)
    except Exception:  # noqa: BLE001 - Hydra reports what it cannot parse or compose itself
        return
    from rmpl.settings import task_config

    try:
        for env in envs.values():
            task_config(env, pixels=False)
    except bad_input() as e:
        fail(str(e))


def with_override(argv: list[str], override: str) -> list[str]:
    """``argv`` with ``override`` placed after the last override (``key=value``), so that Hydra's
    argument parser keeps the overrides together whatever flags come after them (``-m``)."""
    last = max((i for i, a in enumerate(argv) if "=" in a and not a.startswith("-")), default=None)
    if last is None:
        return [*argv, override]
    return [*argv[: last + 1], override, *argv[last + 1 :]]


def hydra_app(task: Callable, name: str) -> Callable[[], None]:
    """The ``main`` of ``python -m rmpl.<name>``: Hydra over ``conf/``, then
    ``task(cfg, output_dir)``; bad input ends with one ``error:`` line and exit code 2."""
    import hydra
    from hydra.core.hydra_config import HydraConfig

    @hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
    def _main(cfg) -> None:
        try:
            task(cfg, Path(HydraConfig.get().runtime.output_dir))
        except bad_input() as e:
            print(f"error: {e}", flush=True)
            raise SystemExit(2) from None

    return lambda: run_entry(_main, job_name=name)


def positive(name: str, value, kind=int) -> None:
    if not isinstance(value, kind | float if kind is float else kind) or value <= 0:
        raise UsageError(f"{name}={value!r} must be a positive {kind.__name__}")


def to_container(node) -> dict:
    return OmegaConf.to_container(node, resolve=True)
