"""Training runs as the report reads them: loading, grouping and the curves across seeds.

A DIR is a run directory (``episodes.jsonl`` in it) or anything above run directories (a sweep
``sweeps/rpl_single/`` with ``seed=0/ ...``). Runs are grouped by the config's ``name``; a group
is labelled ``RPL (name)`` when the baseline RMP is on and ``VL (name)`` when it is off. Grouped
by directory, the label keeps the overrides that tell the groups apart (``RPL (recipe=paper)``
for ``obs=state,recipe=paper`` beside ``obs=state,recipe=reward``).

Curves across seeds: each seed's curve y_i(x) (x = env steps) is linearly interpolated onto a
common grid x_1..x_G spanning the union of the seeds' ranges (no extrapolation: a seed counts
only inside its own range); the band is mean_i y_i(x_g) +- std_i y_i(x_g) (population std), and
the mean is dotted where fewer than all seeds contribute (partial runs). The running mean over
the last ``w`` episodes is m_k = (1/|W_k|) sum_{j in W_k} y_j, W_k = {max(0, k-w+1), ..., k}.
Re-logged episodes after a resume keep the last record per episode.

Wall-clock: the run's elapsed training time at env step s is the sum over the loop's phases
(rmpl/timing.py) of each phase's cumulative wall seconds as last logged at or before s
(``logs/scalars/perf/time_<phase>_s.csv``, logged at every episode end; exact across resumes,
since the clock is checkpointed). An evaluation's wall-clock is that at its step (its own
duration falls to the next point).
"""

from __future__ import annotations

import json
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

WINDOW = 20
GRID = 200
LATE_FRACTION = 0.25  # failure modes and final distances: the last 25% of training episodes


class ReportError(Exception):
    """Bad input: one line for stderr."""


@dataclass
class Run:
    path: Path
    name: str
    seed: int | None
    config: dict
    episodes: list[dict]
    evals: list[dict]
    finished: dict | None = None
    heldout: dict[str, dict] = field(default_factory=dict)  # eval_NAME.json copies, by NAME

    @property
    def steps(self) -> int:
        return int(self.episodes[-1]["step"]) if self.episodes else 0

    def col(self, key: str, rows: list[dict] | None = None) -> np.ndarray:
        """Column ``key`` as floats (None -> NaN)."""
        rows = self.episodes if rows is None else rows
        return np.array(
            [np.nan if r.get(key) is None else float(r[key]) for r in rows], dtype=float
        )


@dataclass
class Group:
    name: str
    label: str
    runs: list[Run] = field(default_factory=list)


def read_jsonl(path: Path, key: str) -> list[dict]:
    """Records of a JSONL file; a torn last line (a job still writing) is skipped; the last record
    per ``key`` wins (a resumed run re-logs what came after its checkpoint), sorted by ``key``."""
    if not path.exists():
        return []
    out: dict = {}
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and key in rec:
            out[rec[key]] = rec
    return [out[k] for k in sorted(out)]


def load_run(run_dir: Path) -> Run:
    cfg_path = run_dir / "config.yaml"
    cfg = (yaml.safe_load(cfg_path.read_text()) or {}) if cfg_path.exists() else {}
    seed = cfg.get("seed")
    if seed is None:
        m = re.search(r"seed=(-?\d+)", run_dir.name)
        seed = int(m[1]) if m else None
    name = str(cfg.get("name") or run_dir.parent.name)
    fin = run_dir / "finished"
    finished = None
    if fin.exists():
        try:
            finished = json.loads(fin.read_text() or "{}")
        except json.JSONDecodeError:
            finished = {}
    episodes = read_jsonl(run_dir / "episodes.jsonl", "episode")
    evals = read_jsonl(run_dir / "evals.jsonl", "step")
    return Run(run_dir, name, seed, cfg, episodes, evals, finished, read_heldout(run_dir))


def read_heldout(run_dir: Path) -> dict[str, dict]:
    """The canonical ``rmpl.eval`` copies beside a run's checkpoint (``eval_NAME.json``: the
    experiment's own evaluation settings; tagged diagnostic copies, ``eval_NAME,...json``, are
    left out), by NAME; an unreadable file is skipped."""
    out = {}
    for f in sorted(run_dir.glob("eval_*.json")):
        if "," in f.stem:
            continue
        try:
            data = json.loads(f.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and "success_rate" in data:
            out[f.stem[len("eval_") :]] = data
    return out


def clip_run(run: Run, max_step: int | None) -> Run:
    """``run`` with its episodes and evaluations after env step ``max_step`` dropped (None: as is),
    so that runs of different budgets are compared at the same budget. A clipped run counts as
    partial (no ``finished`` record) when anything was dropped."""
    if max_step is None:
        return run
    if max_step <= 0:
        raise ReportError(f"--max-step={max_step} must be a positive number of env steps")
    eps = [r for r in run.episodes if int(r["step"]) <= max_step]
    evs = [r for r in run.evals if int(r["step"]) <= max_step]
    cut = len(eps) < len(run.episodes) or len(evs) < len(run.evals)
    return Run(run.path, run.name, run.seed, run.config, eps, evs, None if cut else run.finished)


def find_runs(dirs: list[Path]) -> list[Run]:
    """Every run directory at or below ``dirs`` (deduplicated), or :class:`ReportError`."""
    seen: dict[Path, Run] = {}
    for d in dirs:
        d = Path(d)
        if not d.is_dir():
            raise ReportError(f"{d}: no such directory")
        found = sorted({p.parent.resolve() for p in d.rglob("episodes.jsonl")})
        if not found:
            raise ReportError(
                f"{d}: no run below it (no episodes.jsonl); pass a run or sweep directory"
            )
        for rd in found:
            seen.setdefault(rd, load_run(rd))
    return list(seen.values())


def variant_of(run_dir: Path) -> str:
    """A run directory's name without its seed: ``ramp_s2`` -> ``ramp``, ``x,seed=3`` -> ``x``."""
    name = re.sub(r"(^|,)seed=-?\d+(?=,|$)", "", run_dir.name).strip(",")
    return re.sub(r"_s(eed)?-?\d+$", "", name) or "default"


def group_runs(runs: list[Run], by: str = "experiment") -> list[Group]:
    """Groups by experiment name (``by="experiment"``) or by run directory name without the seed
    (``by="dir"``, :func:`variant_of`: for variants that share one experiment), in the
    order first seen; runs sorted by seed."""
    if by not in ("experiment", "dir"):
        raise ReportError(f"--group-by={by}; allowed: experiment, dir")
    groups: dict[str, Group] = {}
    for r in runs:
        key = r.name if by == "experiment" else variant_of(r.path)
        if key not in groups:
            baseline = (r.config.get("rmp") or {}).get("baseline")
            kind = {True: "RPL", False: "VL"}.get(baseline, "run")
            groups[key] = Group(key, f"{kind} ({key})")
        groups[key].runs.append(r)
    for g in groups.values():
        g.runs.sort(key=lambda r: (r.seed is None, r.seed, str(r.path)))
    if by == "dir" and len(groups) > 1:  # label by what tells the variants apart
        common = set.intersection(*(set(k.split(",")) for k in groups))
        for k, g in groups.items():  # the one with nothing else is named by what all share
            rest = ",".join(t for t in k.split(",") if t not in common) or k
            g.label = g.label.replace(f"({k})", f"({rest})")
    return list(groups.values())


def running_mean(y: np.ndarray, window: int = WINDOW) -> np.ndarray:
    """Trailing mean over the last ``window`` finite values (partial window at the start)."""
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    c = np.concatenate([[0.0], np.cumsum(np.where(ok, y, 0.0))])
    n = np.concatenate([[0], np.cumsum(ok)])
    k = np.arange(1, len(y) + 1)
    lo = np.maximum(k - window, 0)
    cnt = n[k] - n[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, (c[k] - c[lo]) / np.maximum(cnt, 1), np.nan)


def align(
    xs: list[np.ndarray], ys: list[np.ndarray], grid: np.ndarray | None = None, n: int = GRID
):
    """Interpolate each (x_i, y_i) onto ``grid`` (default: ``n`` points over the union of the
    ranges); NaN outside a seed's own range. Returns (grid, Y) with Y of shape (seeds, len(grid))."""
    pairs = [(np.asarray(x, float), np.asarray(y, float)) for x, y in zip(xs, ys)]
    pairs = [(x[np.isfinite(y)], y[np.isfinite(y)]) for x, y in pairs]
    pairs = [(x, y) for x, y in pairs if len(x)]
    if not pairs:
        return np.zeros(0), np.zeros((0, 0))
    if grid is None:
        lo, hi = min(x[0] for x, _ in pairs), max(x[-1] for x, _ in pairs)
        grid = np.linspace(lo, hi, n) if hi > lo else np.array([lo])
    Y = np.stack([np.interp(grid, x, y, left=np.nan, right=np.nan) for x, y in pairs])
    for i, (x, y) in enumerate(pairs):  # np.interp is exact at a single point; keep it
        Y[i, np.isclose(grid, x[0]) & ~np.isfinite(Y[i])] = y[0]
    return np.asarray(grid, float), Y


def mean_std(Y: np.ndarray):
    """Mean, std (population) and seed count per grid point, ignoring NaN."""
    cnt = np.isfinite(Y).sum(axis=0)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns -> NaN
        m = np.nanmean(Y, axis=0)
        s = np.nanstd(Y, axis=0)
    return m, s, cnt


def episode_curves(g: Group, key: str, window: int = WINDOW):
    """Per-seed running means of an episode column on env steps, aligned."""
    runs = [r for r in g.runs if r.episodes]
    return align([r.col("step") for r in runs], [running_mean(r.col(key), window) for r in runs])


def success_curves(g: Group, window: int = WINDOW):
    runs = [r for r in g.runs if r.episodes]
    ys = [
        running_mean(np.array([e["outcome"] == "success" for e in r.episodes], float), window)
        for r in runs
    ]
    return align([r.col("step") for r in runs], ys)


def snap_steps(steps: list[np.ndarray]) -> list[np.ndarray]:
    """Each run's evaluation steps moved onto one shared step per cluster (its smallest step):
    an evaluation every N steps runs at the first episode end past each multiple, so the seeds'
    k-th evaluations differ by up to an episode. A cluster: steps closer than half the smallest
    gap between two evaluations of one run (no snapping where no run has two)."""
    gaps = [np.diff(s).min() for s in steps if len(s) > 1]
    if not gaps or not steps:
        return steps
    tol = 0.5 * min(gaps)
    u = np.unique(np.concatenate(steps))
    rep = u.copy()
    for i in range(1, len(u)):
        rep[i] = rep[i - 1] if u[i] - rep[i - 1] < tol else u[i]
    return [rep[np.searchsorted(u, s)] for s in steps]


def eval_curves(g: Group, key: str = "success_rate"):
    """Eval metric per seed on the union of the group's eval steps, the seeds' k-th evaluations
    on one step (:func:`snap_steps`)."""
    runs = [r for r in g.runs if r.evals]
    if not runs:
        return np.zeros(0), np.zeros((0, 0))
    steps = snap_steps([r.col("step", r.evals) for r in runs])
    grid = np.unique(np.concatenate(steps))
    return align(steps, [r.col(key, r.evals) for r in runs], grid=grid)


def wall_clock(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, elapsed wall seconds) of a run from its phase logs (module docstring); empty
    arrays when the run has none."""
    phases = []
    for f in sorted((Path(run_dir) / "logs" / "scalars" / "perf").glob("time_*_s.csv")):
        try:
            a = np.loadtxt(f, delimiter=",", ndmin=2)
        except ValueError:  # a torn last line of a job still writing: keep the whole rows
            rows = [r.split(",") for r in f.read_text().splitlines()]
            a = np.array([[float(x) for x in r] for r in rows if len(r) == 2], ndmin=2)
        if a.size:
            phases.append(a[np.argsort(a[:, 0], kind="stable")])
    if not phases:
        return np.zeros(0), np.zeros(0)
    steps = np.unique(np.concatenate([a[:, 0] for a in phases]))
    wall = np.zeros(len(steps))
    for a in phases:
        i = np.searchsorted(a[:, 0], steps, side="right") - 1  # the last record at or before
        wall += np.where(i >= 0, a[np.maximum(i, 0), 1], 0.0)
    return steps, wall


def eval_wall_curves(g: Group, key: str = "success_rate", n: int = GRID):
    """Eval metric per seed against the run's wall-clock hours at each evaluation, aligned on
    ``n`` points; runs without phase logs are left out."""
    xs, ys = [], []
    for r in g.runs:
        steps, wall = wall_clock(r.path)
        if not r.evals or not len(steps):
            continue
        at = r.col("step", r.evals)
        xs.append(np.interp(at, steps, wall, left=0.0) / 3600.0)
        ys.append(r.col(key, r.evals))
    return align(xs, ys, n=n)


def _fraction_split(run: Run, frac: float) -> tuple[list[dict], list[dict]]:
    """(first ``frac``, last ``frac``) of a run's episodes by env steps."""
    if not run.episodes:
        return [], []
    s = run.col("step")
    return [e for e, x in zip(run.episodes, s) if x <= frac * s[-1]], [
        e for e, x in zip(run.episodes, s) if x >= (1 - frac) * s[-1]
    ]


def late_episodes(g: Group, frac: float = LATE_FRACTION) -> list[dict]:
    return [e for r in g.runs for e in _fraction_split(r, frac)[1]]
