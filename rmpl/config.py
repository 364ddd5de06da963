"""Command-line and config plumbing shared by every Hydra entry point.

* ``seed=A..B`` on the command line expands to a multirun over seeds A..B (inclusive), exactly
  like ``-m seed=range(A,B+1)``; it composes with other sweeps (``experiment=a,b seed=0..4``).
* Bad input (a malformed range, an unknown experiment, an impossible setting) ends the program
  with one line on stderr naming the setting and exit code 2 (:func:`fail`).
* :func:`run_entry` wraps a Hydra main so that those errors never print a traceback; every job's
  config is composed and its typed settings checked before Hydra launches any (:func:`precheck`),
  so a misspelt key or a bad setting fails the same way under every launcher (joblib,
  submitit_local, submitit_slurm); a sweep of more than :data:`SWEEP_LIMIT` jobs needs
  ``sweep_limit=N``.
"""

from __future__ import annotations

import math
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
    """Run a ``@hydra.main`` function with range expansion and one-line errors: a malformed
    range, an unknown experiment, key or option, a sweep above its limit (:func:`sweep_limit`)
    or a bad setting of any job (:func:`precheck`) stops before Hydra starts."""
    register_resolvers()
    try:
        given, limit = take_sweep_limit(quote_paths(sys.argv[1:]))
        argv = expand_ranges(given)
        check_experiment_names(argv)
        check_sweep_size(argv, limit, given)
    except UsageError as e:
        fail(str(e))
    precheck(argv)
    if job_name and not any(a.startswith("hydra.job.name=") for a in argv):
        argv = with_override(argv, f"hydra.job.name={job_name}")
    sys.argv = [sys.argv[0], *argv]
    try:
        hydra_main()
    except UsageError as e:
        fail(str(e))


SWEEP_LIMIT = 1000  # jobs a sweep may launch without an explicit sweep_limit=N


def take_sweep_limit(argv: list[str]) -> tuple[list[str], int]:
    """(``argv`` without ``sweep_limit=N``, the limit): how many jobs a sweep may launch
    (default :data:`SWEEP_LIMIT`). A command-line setting only: it is not a setting of the runs,
    so it never enters a run's directory name or config."""
    out, limit = [], SWEEP_LIMIT
    for arg in argv:
        if arg.startswith("sweep_limit="):
            v = arg.split("=", 1)[1]
            if not re.fullmatch(r"\d+", v) or int(v) < 1:
                raise UsageError(f"sweep_limit={v} must be a positive integer (jobs)")
            limit = int(v)
        else:
            out.append(arg)
    return out, limit


def _overrides(argv: list[str]) -> list[str]:
    """The config overrides of ``argv`` (not flags, not Hydra's own settings)."""
    return [a for a in argv if "=" in a and not a.startswith(("-", "hydra.", "hydra/"))]


def count_jobs(argv: list[str]) -> int:
    """How many jobs the overrides of ``argv`` launch (the product of their sweeps' sizes),
    counted without listing them; 1 without ``-m``."""
    if not any(a in ("-m", "--multirun") for a in argv):
        return 1
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.core.override_parser.types import ChoiceSweep, RangeSweep

    try:
        parsed = OverridesParser.create().parse_overrides(_overrides(argv))
    except Exception:  # noqa: BLE001 - precheck reports what Hydra cannot parse
        return 1
    n = 1
    for o in parsed:
        v = o.value() if o.is_sweep_override() else None
        if isinstance(v, RangeSweep):
            n *= max(0, math.ceil((v.stop - v.start) / v.step)) if v.step else 0
        elif isinstance(v, ChoiceSweep):
            n *= len(v.list)
    return n


def check_sweep_size(argv: list[str], limit: int, given: list[str] | None = None) -> None:
    """A sweep of more than ``limit`` jobs (default :data:`SWEEP_LIMIT`) stops with one line:
    ``seed=0..100000`` is more likely a typo than a plan; ``sweep_limit=N`` allows N. ``given``:
    the arguments as typed (before :func:`expand_ranges`), for the message."""
    n = count_jobs(argv)
    if n > limit:
        sweeps = " ".join(
            a for a in (given or argv)
            if "=" in a and (_RANGE.match(a) or _is_sweep_value(a.split("=", 1)[1]))
        )  # fmt: skip
        raise UsageError(
            f"{sweeps}: {n} jobs, more than the limit of {limit}; to launch them, add "
            f"sweep_limit={n}"
        )


# settings that are gone, and where their meaning went (a one-line hint in place of Hydra's)
RETIRED = {
    "eval.readout": "the deployed perception is the run's obs.deploy (rmpl.eval reads it from "
    "the run); the simulator's positions are eval.privileged=positions",
    "eval.perception": "the set CNN's settings are the run's obs.deploy.cnn",
    "eval.depth_margin": "the depth margin is the run's obs.deploy.depth_margin",
    "eval.depth_side": "the depth margin's row lies on both sides (obs.deploy.depth_margin)",
    "eval.clearance_radius": "the spheres' radius is the run's obs.clearance_radius",
    "eval.obstacle_noise": "it was removed",
    "obs.obstacle_noise": "it was removed",
}


def composition_error(e: Exception, defaults: dict) -> str:
    """One line for a Hydra composition error: an unknown key (with the nearest known one), an
    unknown option of a group (with the known ones), else the first line of Hydra's message."""
    import difflib

    msg = str(e).strip()
    m = re.search(r"Could not override '([^']+)'", msg)
    if m and "not in struct" in str(e.__cause__):
        key = m[1]
        for old, hint in RETIRED.items():
            if key == old or key.startswith(old + "."):
                return f"{key} is no longer a setting: {hint}"
        near = difflib.get_close_matches(key, list(defaults), n=1, cutoff=0.6)
        return f"{key} is not a setting" + (f"; did you mean {near[0]}?" if near else "")
    m = re.search(r"Could not find '([^'/]+)/([^']+)'", msg)
    if m:
        known = re.findall(r"^\t(\S+)$", msg.split("Config search path")[0], flags=re.M)
        return f"{m[1]}={m[2]} is unknown; known: {', '.join(known)}"
    return msg.splitlines()[0]


def precheck(argv: list[str]) -> None:
    """Every job's config is composed and its settings checked (:func:`rmpl.settings.check_config`)
    before Hydra launches one: a misspelt key or option and an impossible setting end with one
    line and exit 2, whatever the launcher (a SLURM array is not queued to fail job by job)."""
    from hydra import compose, initialize_config_dir
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    from rmpl.settings import check_config

    overrides = _overrides(argv)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        try:
            if any(a in ("-m", "--multirun") for a in argv):
                parsed = OverridesParser.create().parse_overrides(overrides)
                jobs = BasicSweeper.split_arguments(parsed, max_batch_size=None)[0]
            else:
                jobs = [overrides]
            cfgs = [compose("config", overrides=list(job)) for job in jobs]
        except HydraException as e:
            fail(composition_error(e, flatten(to_container(compose("config")))))
    try:
        seen = set()
        for cfg in cfgs:
            key = repr(to_container(cfg))
            if key not in seen:
                seen.add(key)
                check_config(cfg)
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
