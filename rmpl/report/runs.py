"""``python -m rmpl.report DIR [DIR ...] [--out OUT]``: figures and a Markdown summary of runs.

A DIR is a run directory (``episodes.jsonl`` in it) or anything above run directories (a sweep
``sweeps/rpl_single/`` with ``seed=0/ ...``); several DIRs put several experiments side by side.
Runs are grouped by the config's ``name``; a group is labelled ``RPL (name)`` when the baseline
RMP is on and ``VL (name)`` when it is off. Files are written into OUT (default: the first DIR)::

    reward.png/svg        normalised running-mean episode reward over env steps (Fig. 4 style)
    success.png/svg       training-episode success (running mean) and deterministic eval success
    reward_terms.png/svg  r_collide, r_goal, r_dist, r_ctrl (running means of per-episode sums)
    diagnostics.png/svg   Q(s0,a0) vs return, action magnitude/saturation, colliding links,
                          final distance early vs late, success by scene difficulty
    report.md             the table below, failure modes, sample efficiency, figure links

Curves across seeds: each seed's curve y_i(x) (x = env steps) is linearly interpolated onto a
common grid x_1..x_G spanning the union of the seeds' ranges (no extrapolation: a seed counts
only inside its own range); the band is mean_i y_i(x_g) +- std_i y_i(x_g) (population std), and
the mean is dotted where fewer than all seeds contribute (partial runs). The running mean over
the last ``w`` episodes is m_k = (1/|W_k|) sum_{j in W_k} y_j, W_k = {max(0, k-w+1), ..., k}.
Reward normalisation: r_hat = (m - lo) / (hi - lo), lo/hi = min/max of the per-seed running means
over every run in the figure. Re-logged episodes after a resume keep the last record per episode.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import textwrap
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from rmpl.outcomes import RATES  # noqa: E402  (eval.json keys)

TERMS = ("r_collide", "r_goal", "r_dist", "r_ctrl")
FIGURES = ("reward", "success", "reward_terms", "diagnostics")
WINDOW = 20
GRID = 200
SUCCESS_TARGET = 0.8
# failure-mode thresholds (stated in report.md); computed on the last 25% of training episodes
LATE_FRACTION = 0.25
MOSTLY = 0.5  # a failure kind is "mostly" when it is at least this share of the failures
NOTABLE = 0.2  # a kind is mentioned when it is at least this share
SATURATED = 0.25  # mean fraction of action dims with |a| > 0.99
JOINT_LIMIT_RAD = 0.05  # an episode is "at a joint limit" when its margin is below this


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


# --------------------------------------------------------------------------- loading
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
    (``by="dir"``, :func:`variant_of`: for studies whose variants share one experiment), in the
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
    return list(groups.values())


# --------------------------------------------------------------------------- curves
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


def band(ax, grid, Y, label, color, ls="-"):
    if Y.size == 0:
        return
    m, s, cnt = mean_std(Y)
    full = cnt == Y.shape[0]
    ax.plot(grid, np.where(full, m, np.nan), ls, color=color, label=label)
    if not full.all():
        ax.plot(grid, np.where(cnt > 0, m, np.nan), ":", color=color, lw=1)
    ax.fill_between(grid, m - s, m + s, color=color, alpha=0.2, lw=0)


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


def eval_curves(g: Group, key: str = "success_rate"):
    """Eval metric per seed on the union of the group's eval steps."""
    runs = [r for r in g.runs if r.evals]
    if not runs:
        return np.zeros(0), np.zeros((0, 0))
    grid = np.unique(np.concatenate([r.col("step", r.evals) for r in runs]))
    return align(
        [r.col("step", r.evals) for r in runs], [r.col(key, r.evals) for r in runs], grid=grid
    )


# --------------------------------------------------------------------------- figures
def _colors(groups):
    cyc = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return {g.name: cyc[i % len(cyc)] for i, g in enumerate(groups)}


def _save(fig, out_dir: Path, stem: str) -> list[Path]:
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.svg"]
    note = "curves: mean ± std over seeds on a common env-step grid; dotted: fewer than all seeds (partial runs)"
    fig.text(0.005, 0.003, note, fontsize=7, color="0.4")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    for p in paths:
        fig.savefig(p, dpi=120)
    plt.close(fig)
    return paths


def reward_figure(groups: list[Group], out_dir: Path, window: int = WINDOW) -> list[Path]:
    curves = {g.name: episode_curves(g, "return", window) for g in groups}
    vals = np.concatenate([Y[np.isfinite(Y)] for _, Y in curves.values()] + [np.zeros(0)])
    lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
    scale = hi - lo if hi > lo else 1.0
    col = _colors(groups)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for g in groups:
        grid, Y = curves[g.name]
        band(ax, grid, (Y - lo) / scale, g.label, col[g.name])
    ax.set_xlabel("env steps")
    ax.set_ylabel(
        f"normalised avg episode reward\n(running mean {window} ep.; [{lo:.1f}, {hi:.1f}] -> [0, 1])"
    )
    ax.set_title("Episode reward (mean ± std over seeds; min/max over all runs shown)")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    return _save(fig, out_dir, "reward")


def success_figure(groups: list[Group], out_dir: Path, window: int = WINDOW) -> list[Path]:
    col = _colors(groups)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for g in groups:
        band(a1, *success_curves(g, window), g.label, col[g.name])
        grid, Y = eval_curves(g)
        band(a2, grid, Y, g.label, col[g.name], ls="o-")
    a1.set_title(f"training episodes (exploring), running mean of {window}")
    a2.set_title("periodic deterministic evaluation")
    a1.set_ylabel("success rate")
    for a in (a1, a2):
        a.set_xlabel("env steps")
        a.set_ylim(-0.03, 1.03)
        a.grid(alpha=0.3)
        a.legend(loc="best")
    return _save(fig, out_dir, "success")


def reward_terms_figure(groups: list[Group], out_dir: Path, window: int = WINDOW) -> list[Path]:
    col = _colors(groups)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    for ax, term in zip(axes.flat, TERMS):
        for g in groups:
            band(ax, *episode_curves(g, term, window), g.label, col[g.name])
        ax.set_title(f"{term} (per-episode sum, running mean of {window})")
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best")
    return _save(fig, out_dir, "reward_terms")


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


def _difficulty_bars(ax, groups, key, col, bins=4):
    data = {
        g.name: [(e.get(key), e["outcome"] == "success") for e in late_episodes(g, 0.5)]
        for g in groups
    }
    vals = np.array(
        [v for d in data.values() for v, _ in d if v is not None and np.isfinite(v)], float
    )
    ax.set_title(f"success by {key} (last 50% of training; n = episodes)", fontsize=9)
    if vals.size == 0:
        ax.text(0.5, 0.5, "no data", ha="center", transform=ax.transAxes)
        return
    edges = (
        np.linspace(vals.min(), vals.max(), bins + 1)
        if vals.max() > vals.min()
        else np.array([vals.min() - 1e-3, vals.min() + 1e-3])
    )
    nb, w = len(edges) - 1, 0.8 / max(len(groups), 1)
    for i, g in enumerate(groups):
        pts = [(v, s) for v, s in data[g.name] if v is not None and np.isfinite(v)]
        idx = np.clip(np.searchsorted(edges, [v for v, _ in pts], side="right") - 1, 0, nb - 1)
        succ = np.array([s for _, s in pts], float)
        n = np.bincount(idx, minlength=nb)
        rate = np.bincount(idx, weights=succ, minlength=nb) / np.maximum(n, 1)
        xs = np.arange(nb) + (i - (len(groups) - 1) / 2) * w
        ax.bar(xs, rate, w, color=col[g.name], label=g.label)
        for x, r, c in zip(xs, rate, n):
            ax.text(x, r + 0.02, f"n={c}", ha="center", fontsize=6)
    ax.set_xticks(
        np.arange(nb), [f"{a:.3g}-{b:.3g}" for a, b in zip(edges[:-1], edges[1:])], fontsize=7
    )
    ax.set_xlabel(f"{key} (m)")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.15)


def diagnostics_figure(
    groups: list[Group], out_dir: Path, modes: dict[str, str], window: int = WINDOW
) -> list[Path]:
    col = _colors(groups)
    fig, axes = plt.subplots(3, 3, figsize=(16, 13))
    ax = axes[0, 0]
    markers = "os^vDP*X"
    sc = None
    for i, g in enumerate(groups):
        for r in g.runs:
            q, ret, s = r.col("q_start"), r.col("return"), r.col("step")
            ok = np.isfinite(q) & np.isfinite(ret)
            if ok.any():
                prog = s[ok] / max(s[-1], 1)
                lab = g.label if r is g.runs[0] else None
                sc = ax.scatter(
                    ret[ok],
                    q[ok],
                    c=prog,
                    cmap="viridis",
                    vmin=0,
                    vmax=1,
                    s=10,
                    marker=markers[i % 8],
                    label=lab,
                )
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="training progress (fraction of the run's env steps)")
        ax.legend(loc="best", fontsize=7)
    else:
        ax.text(0.5, 0.5, "no q_start logged", ha="center", transform=ax.transAxes)
    ax.set_xlabel("realised episode return (undiscounted sum of rewards)")
    ax.set_ylabel("critic Q(s0, a0) at episode start")
    ax.set_title(
        "Q estimate vs return (Q is discounted, return is not:\ncompare trends, not levels)",
        fontsize=9,
    )
    ax = axes[0, 1]
    ax2 = ax.twinx()  # separate scales: Q is discounted (and may be normalised), return is not
    for g in groups:
        band(ax, *episode_curves(g, "q_start", window), f"{g.label} Q(s0,a0)", col[g.name])
        band(ax2, *episode_curves(g, "return", window), f"{g.label} return", col[g.name], ls="--")
    ax.set_title(
        f"running means ({window} ep.): Q(s0,a0) solid, left; return dashed, right", fontsize=9
    )
    ax.set_xlabel("env steps")
    ax.set_ylabel("critic Q(s0, a0)")
    ax2.set_ylabel("undiscounted episode return")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7)
    for ax, key, title in (
        (axes[0, 2], "action_abs", "mean |a| per episode"),
        (axes[1, 0], "action_saturated", "fraction of action dims with |a| > 0.99"),
    ):
        for g in groups:
            band(ax, *episode_curves(g, key, window), g.label, col[g.name])
        ax.set_title(f"{title} (running mean {window})", fontsize=9)
        ax.set_xlabel("env steps")
        ax.legend(fontsize=7)
    ax = axes[1, 1]
    counts = {
        g.name: Counter(
            e.get("collision_body", "").split("/")[-1]
            for r in g.runs
            for e in r.episodes
            if e.get("collided")
        )
        for g in groups
    }
    bodies = sorted(set().union(*counts.values()))
    w = 0.8 / max(len(groups), 1)
    for i, g in enumerate(groups):
        xs = np.arange(len(bodies)) + (i - (len(groups) - 1) / 2) * w
        ax.bar(xs, [counts[g.name][b] for b in bodies], w, color=col[g.name], label=g.label)
    ax.set_xticks(np.arange(len(bodies)), [b or "?" for b in bodies], rotation=30, fontsize=7)
    ax.set_title("colliding robot body (all training episodes)", fontsize=9)
    ax.set_ylabel("collisions")
    if not bodies:
        ax.text(0.5, 0.5, "no collisions", ha="center", transform=ax.transAxes)
    ax.legend(fontsize=7)
    ax = axes[1, 2]
    env = (groups[0].runs[0].config.get("env") or {}) if groups else {}
    all_d = [
        e["final_dist"]
        for g in groups
        for r in g.runs
        for e in r.episodes
        if e.get("final_dist") is not None
    ]
    edges = np.linspace(0, max(all_d + [0.1]), 25)
    for g in groups:
        parts = [_fraction_split(r, LATE_FRACTION) for r in g.runs]
        for k, ls in ((0, ":"), (1, "-")):
            d = [e["final_dist"] for p in parts for e in p[k]]
            if d:
                ax.hist(
                    d,
                    edges,
                    histtype="step",
                    ls=ls,
                    color=col[g.name],
                    lw=1.5,
                    label=f"{g.label} {('first', 'last')[k]} 25%",
                )
    for key, ls in (("goal_radius", "-"), ("near_goal_radius", "--")):
        if key in env:
            ax.axvline(env[key], color="k", ls=ls, lw=0.8, label=key)
    ax.set_xlabel("final distance to goal (m)")
    ax.set_ylabel("episodes")
    ax.set_title("final distance: first vs last 25% of training", fontsize=9)
    ax.legend(fontsize=7)
    _difficulty_bars(axes[2, 0], groups, "obstacle_offset", col)
    _difficulty_bars(axes[2, 1], groups, "start_goal_dist", col)
    ax = axes[2, 2]
    ax.axis("off")
    text = "\n\n".join(f"{g.label}:\n" + _wrap(modes.get(g.name, ""), 60) for g in groups)
    ax.text(
        0,
        1,
        "failure modes (last 25% of training)\n\n" + text,
        va="top",
        fontsize=8,
        family="monospace",
    )
    return _save(fig, out_dir, "diagnostics")


def _wrap(s: str, n: int) -> str:
    return "\n".join(textwrap.wrap(s, n))


# --------------------------------------------------------------------------- numbers
def failure_modes(g: Group, near_goal_radius: float | None = None) -> str:
    """A short text derived from the last 25% of the group's training episodes (thresholds:
    module constants MOSTLY, NOTABLE, SATURATED, JOINT_LIMIT_RAD)."""
    eps = late_episodes(g)
    if not eps:
        return "no episodes"
    n = len(eps)
    fails = [e for e in eps if e["outcome"] == "failure"]
    parts = []
    if not fails:
        parts.append(f"no failures in {n} episodes")
    else:
        coll = [e for e in fails if e.get("collided")]
        hover = [e for e in fails if not e.get("collided")]
        if coll and len(coll) / len(fails) >= NOTABLE:
            body, c = Counter(
                e.get("collision_body", "").split("/")[-1] or "?" for e in coll
            ).most_common(1)[0]
            word = "mostly collisions" if len(coll) / len(fails) >= MOSTLY else "collisions"
            parts.append(
                f"{word} ({len(coll) / len(fails):.0%} of failures), most often {body} ({c / len(coll):.0%} of collisions)"
            )
        if hover and len(hover) / len(fails) >= NOTABLE:
            r = (
                f" > near-goal radius {near_goal_radius:g} m"
                if near_goal_radius
                else " outside the near-goal radius"
            )
            md = float(np.median([e["final_dist"] for e in hover]))
            word = "mostly hovering" if len(hover) / len(fails) >= MOSTLY else "hovering"
            parts.append(
                f"{word}: no collision but final distance{r} in {len(hover) / len(fails):.0%} of failures (median {md:.3f} m)"
            )
        parts.insert(0, f"{len(fails) / n:.0%} of {n} episodes fail")
    near = sum(e["outcome"] == "near_goal" for e in eps) / n
    if near >= NOTABLE:
        parts.append(f"stops short: near goal without success in {near:.0%} of episodes")
    sat = float(np.nanmean([e.get("action_saturated", np.nan) for e in eps]))
    if np.isfinite(sat) and sat >= SATURATED:
        parts.append(f"saturated actions ({sat:.0%} of dims)")
    jl = [e.get("joint_limit_margin") for e in eps if e.get("joint_limit_margin") is not None]
    at_lim = float(np.mean(np.array(jl) < JOINT_LIMIT_RAD)) if jl else 0.0
    if at_lim >= NOTABLE:
        parts.append(
            f"at joint limits (margin < {JOINT_LIMIT_RAD} rad) in {at_lim:.0%} of episodes"
        )
    return "; ".join(parts)


def _pm(vals) -> str:
    vals = [v for v in vals if v is not None and np.isfinite(v)]
    if not vals:
        return "n/a"
    return f"{np.mean(vals):.2f} ± {np.std(vals):.2f}" + (
        f" (n={len(vals)})" if len(vals) > 1 else " (n=1)"
    )


def first_reach(grid: np.ndarray, Y: np.ndarray, target: float) -> float | None:
    """First grid step where the seed-mean curve is >= target, counting only grid steps where
    every seed has data (the solid part of the plotted curve); None: never."""
    if Y.size == 0:
        return None
    m, _, cnt = mean_std(Y)
    hit = np.nonzero((cnt == Y.shape[0]) & (m >= target - 1e-12))[0]
    return float(grid[hit[0]]) if hit.size else None


def group_summary(g: Group) -> dict:
    last = [r.evals[-1] for r in g.runs if r.evals]
    best = [max(e["success_rate"] for e in r.evals) for r in g.runs if r.evals]
    reach = []
    for r in g.runs:
        hit = [e["episode"] for e in r.evals if e["success_rate"] >= SUCCESS_TARGET]
        reach.append(hit[0] if hit else None)
    got = [x for x in reach if x is not None]
    steps = [r.steps for r in g.runs]
    fin = sum(r.finished is not None for r in g.runs)
    seeds = ",".join(str(r.seed) for r in g.runs)
    return {
        "seeds": f"{len(g.runs)} ({fin} finished, {len(g.runs) - fin} partial; seeds {seeds})",
        "env steps": f"{min(steps)}" if min(steps) == max(steps) else f"{min(steps)}-{max(steps)}",
        "training episodes (all seeds)": str(sum(len(r.episodes) for r in g.runs)),
        "final eval success": _pm([e["success_rate"] for e in last]),
        "final eval near goal": _pm([e["near_goal_rate"] for e in last]),
        "final eval failure": _pm([e["failure_rate"] for e in last]),
        "final eval collision": _pm([e["collision_rate"] for e in last]),
        "best eval success": _pm(best) + (f", max {max(best):.2f}" if best else ""),
        f"episodes to eval success >= {SUCCESS_TARGET}": (
            f"{np.mean(got):.0f} ({len(got)}/{len(reach)} seeds)" if got else "never"
        ),
        **heldout_rows(g),
        **timing_rows(g),
        "_final_success": float(np.mean([e["success_rate"] for e in last])) if last else None,
    }


def heldout_rows(g: Group) -> dict[str, str]:
    """Rows from the held-out evaluations (``rmpl.eval`` on the final checkpoint): per eval
    name, success / near goal / failure / collision as mean ± std across the seeds that have one,
    and success per obstacle count where the evaluation has counts."""
    rows: dict[str, str] = {}
    names = sorted({n for r in g.runs for n in r.heldout})
    for name in names:
        docs = [r.heldout[name] for r in g.runs if name in r.heldout]
        trials = sorted({int(d.get("trials", 0)) for d in docs})
        seeds = f"{len(docs)} seed{'s' if len(docs) != 1 else ''}"
        head = f"held-out `{name}` ({'/'.join(map(str, trials))} trials, {seeds})"
        for key, label in zip(RATES, ("success", "near goal", "failure", "collision")):
            rows[f"{head} {label}"] = _pm([d.get(key) for d in docs])
        agree = scene_agreement(docs)
        if agree is not None:
            seen, expect = agree
            rows[f"{head} scenes failed by 0..{len(docs)} seeds (if independent)"] = (
                "/".join(str(int(n)) for n in seen)
                + " ("
                + "/".join(f"{e:.1f}" for e in expect)
                + ")"
            )
        counts = sorted({c for d in docs for c in d.get("by_count", {})}, key=int)
        for c in counts:
            vals = [
                d["by_count"][c].get("success_rate") for d in docs if c in d.get("by_count", {})
            ]
            rows[f"{head} success, {c} obstacle(s)"] = _pm(vals)
    return rows


def scene_agreement(docs: list[dict]) -> tuple[np.ndarray, np.ndarray] | None:
    """Do the seeds fail the same scenes? For held-out evaluations of ``n >= 2`` seeds on the
    same scenes (``per_trial[i]["scene_seed"]``, and ``num_obstacles`` where counts vary):
    ``seen[k]``, the number of scenes that exactly ``k`` of the seeds fail (0..n), and
    ``expect[k]``, that number if every seed failed every scene independently at its own
    overall failure rate ``p_s`` (the Poisson-binomial law, ``prod_s ((1 - p_s) + p_s x)``'s
    coefficients, times the number of scenes). Scenes that many seeds fail more often than
    ``expect`` says are hard scenes, not seed noise. None when fewer than 2 seeds share scenes."""
    outcomes = []
    for d in docs:
        trials = d.get("per_trial") or []
        try:
            outcomes.append(
                {
                    (t["scene_seed"], t.get("num_obstacles")): t["outcome"] != "success"
                    for t in trials
                }
            )
        except (KeyError, TypeError):
            return None
    if len(outcomes) < 2:
        return None
    scenes = set(outcomes[0]).intersection(*outcomes[1:])
    if not scenes:
        return None
    k = np.array([sum(o[sc] for o in outcomes) for sc in sorted(scenes)])
    seen = np.bincount(k, minlength=len(outcomes) + 1)
    law = np.array([1.0])
    for o in outcomes:
        p = np.mean([o[sc] for sc in scenes])
        law = np.convolve(law, [1.0 - p, p])
    return seen, law * len(scenes)


TIMING_PHASES = ("update", "env", "eval", "demos", "store", "label", "act")


def timing_rows(g: Group) -> dict[str, str]:
    """Wall-clock per seed (minutes) and wall ms per env step of the main phases of the loop,
    from the ``timing`` block of each finished run (:mod:`rmpl.timing`); mean ± std across the
    seeds that have one. Empty when no run has it (runs made before session 7)."""
    timed = [r.finished["timing"] for r in g.runs if r.finished and "timing" in r.finished]
    if not timed:
        return {}
    rows = {"wall-clock per seed, min": _pm([t["total"]["wall_s"] / 60 for t in timed])}
    rows["wall ms per env step, all phases"] = _pm([t["total"]["ms_per_step"] for t in timed])
    for p in TIMING_PHASES:
        vals = [t[p]["ms_per_step"] for t in timed if p in t]
        if vals:
            rows[f"wall ms per env step, {p}"] = _pm(vals)
    return rows


def sample_efficiency(groups: list[Group], summaries: dict[str, dict]) -> list[str]:
    """'A reaches B's final success (x) at N env steps' for every ordered pair of groups."""
    lines = []
    for a in groups:
        grid, Y = eval_curves(a)
        for b in groups:
            target = summaries[b.name]["_final_success"]
            if a is b or target is None:
                continue
            at = first_reach(grid, Y, target)
            full = grid[np.isfinite(Y).all(axis=0)] if Y.size else grid
            span = f"{full[-1]:.0f}" if len(full) else "0"
            where = f"at {at:.0f} env steps" if at is not None else f"never within {span} env steps"
            note = " (trivial: that target is 0)" if target == 0 else ""
            lines.append(
                f"{a.label} first reaches {b.label}'s final eval success ({target:.2f}): {where}{note}"
                " (seed-mean eval curve where all seeds have data)"
            )
    return lines


def markdown_table(groups: list[Group], summaries: dict[str, dict]) -> str:
    rows = list(
        dict.fromkeys(k for g in groups for k in summaries[g.name] if not k.startswith("_"))
    )
    out = ["| | " + " | ".join(g.label for g in groups) + " |", "|---|" + "---|" * len(groups)]
    out += [
        f"| {k} | " + " | ".join(summaries[g.name].get(k, "n/a") for g in groups) + " |"
        for k in rows
    ]
    return "\n".join(out)


# --------------------------------------------------------------------------- the report
def make_report(
    dirs: list[Path],
    out_dir: Path | None = None,
    window: int = WINDOW,
    group_by: str = "experiment",
    max_step: int | None = None,
) -> dict:
    """Figures + report.md for the runs at or below ``dirs``; returns paths and the table.
    ``group_by``: see :func:`group_runs`; ``max_step``: see :func:`clip_run`."""
    runs = [clip_run(r, max_step) for r in find_runs([Path(d) for d in dirs])]
    groups = group_runs(runs, by=group_by)
    out_dir = Path(out_dir or dirs[0])
    out_dir.mkdir(parents=True, exist_ok=True)
    summaries = {g.name: group_summary(g) for g in groups}
    modes = {
        g.name: failure_modes(g, (g.runs[0].config.get("env") or {}).get("near_goal_radius"))
        for g in groups
    }
    files = reward_figure(groups, out_dir, window) + success_figure(groups, out_dir, window)
    files += reward_terms_figure(groups, out_dir, window) + diagnostics_figure(
        groups, out_dir, modes, window
    )
    table = markdown_table(groups, summaries)
    eff = sample_efficiency(groups, summaries)
    md = [
        "# rmpl report",
        "",
        "Runs: " + ", ".join(sorted({str(Path(d)) for d in dirs})),
        "",
        *([f"Clipped at {max_step} env steps (`--max-step`).", ""] if max_step else []),
        table,
        "",
    ]
    md += [
        "Final eval = the last periodic deterministic evaluation of each seed (a partial run's latest); held-out = `python -m rmpl.eval` on the final checkpoint with the experiment's own settings (the `eval_NAME.json` copy in each run directory), where one was run; mean ± std across seeds.",
        "",
    ]
    md += (
        ["## Sample efficiency", ""]
        + ([f"- {s}" for s in eff] or ["- (needs two groups with evaluations)"])
        + [""]
    )
    md += [
        "## Failure modes",
        "",
        f"From the last {LATE_FRACTION:.0%} of each seed's training episodes (by env steps). Thresholds: a kind is named at >= {NOTABLE:.0%} of failures, 'mostly' at >= {MOSTLY:.0%}; saturated actions at a mean >= {SATURATED:.0%} of dims with |a| > 0.99; joint limits at a margin < {JOINT_LIMIT_RAD} rad in >= {NOTABLE:.0%} of episodes; hovering = a failure without collision (final distance >= near-goal radius).",
        "",
    ]
    md += [f"- **{g.label}**: {modes[g.name]}" for g in groups] + [""]
    md += ["## Figures", ""] + [f"![{s}]({s}.png) ([svg]({s}.svg))" for s in FIGURES] + [""]
    (out_dir / "report.md").write_text("\n".join(md))
    return {
        "files": [*files, out_dir / "report.md"],
        "table": table,
        "sample_efficiency": eff,
        "failure_modes": modes,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m rmpl.report", description=__doc__.splitlines()[0])
    p.add_argument("dirs", nargs="+", type=Path, help="run or sweep directories")
    p.add_argument(
        "--out", type=Path, default=None, help="output directory (default: the first DIR)"
    )
    p.add_argument("--window", type=int, default=WINDOW, help="running-mean window in episodes")
    p.add_argument(
        "--group-by", default="experiment", choices=("experiment", "dir"),
        help="one curve per experiment name, or per run directory name without its seed",
    )  # fmt: skip
    p.add_argument(
        "--max-step", type=int, default=None,
        help="drop every episode and evaluation after this many env steps (equal budgets)",
    )  # fmt: skip
    args = p.parse_args(argv)
    try:
        if args.window <= 0:
            raise ReportError(f"--window={args.window} must be a positive integer")
        res = make_report(args.dirs, args.out, args.window, args.group_by, args.max_step)
    except ReportError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    print(res["table"])
    for s in res["sample_efficiency"]:
        print(s)
    print(f"wrote {len(res['files'])} files to {res['files'][0].parent}")
    return 0


if __name__ == "__main__":
    main()
