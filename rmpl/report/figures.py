"""The four figures of a training report (``python -m rmpl.report DIR ...``), as PNG and SVG::

    reward        normalised running-mean episode reward over env steps (the paper's Fig. 3 style)
    success       training-episode success (running mean); deterministic eval success,
                  collision and near goal
    reward_terms  r_collide, r_goal, r_dist, r_ctrl (running means of per-episode sums)
    diagnostics   Q(s0,a0) vs return, action magnitude/saturation, colliding links,
                  final distance early vs late, success by scene difficulty

and, for docs/results.md, :func:`learning_curves`: validation success over env steps and over
wall-clock hours (the paper's Fig. 3 shape), one band per row.

Reward normalisation: r_hat = (m - lo) / (hi - lo), lo/hi = min/max of the per-seed running means
over every run in the figure. Bands: :mod:`rmpl.report.runs`.
"""

from __future__ import annotations

import textwrap
from collections import Counter
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rmpl.report.runs import (  # noqa: E402
    LATE_FRACTION,
    WINDOW,
    Group,
    _fraction_split,
    episode_curves,
    eval_curves,
    eval_wall_curves,
    late_episodes,
    mean_std,
    success_curves,
)

TERMS = ("r_collide", "r_goal", "r_dist", "r_ctrl")
FIGURES = ("reward", "success", "reward_terms", "diagnostics")


def band(ax, grid, Y, label, color, ls="-"):
    if Y.size == 0:
        return
    m, s, cnt = mean_std(Y)
    full = cnt == Y.shape[0]
    ax.plot(grid, np.where(full, m, np.nan), ls, color=color, label=label)
    if not full.all():
        ax.plot(grid, np.where(cnt > 0, m, np.nan), ":", color=color, lw=1)
    ax.fill_between(grid, m - s, m + s, color=color, alpha=0.2, lw=0)


def _colors(groups):
    cyc = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    return {g.name: cyc[i % len(cyc)] for i, g in enumerate(groups)}


def _save(fig, out_dir: Path, stem: str, bottom: float = 0.02) -> list[Path]:
    """PNG and SVG of ``fig``; ``bottom``: the share of the height kept below the axes (a legend)."""
    paths = [out_dir / f"{stem}.png", out_dir / f"{stem}.svg"]
    note = "curves: mean ± std over seeds on a common env-step grid; dotted: fewer than all seeds (partial runs)"
    fig.text(0.005, 0.003, note, fontsize=7, color="0.4")
    fig.tight_layout(rect=(0, bottom, 1, 1))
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
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.2 + 0.3 * len(groups)), sharey=True)
    for g in groups:
        band(a1, *success_curves(g, window), g.label, col[g.name])
        band(a2, *eval_curves(g), g.label, col[g.name], ls="o-")
        band(a3, *eval_curves(g, "collision_rate"), None, col[g.name], ls="o-")
        band(a3, *eval_curves(g, "near_goal_rate"), None, col[g.name], ls="s--")
    a1.set_title(f"training episodes (exploring): success,\nrunning mean of {window}", fontsize=10)
    a2.set_title("periodic deterministic evaluation:\nsuccess", fontsize=10)
    a3.set_title("the same evaluations:\ncollision (o-), near goal (s--)", fontsize=10)
    a1.set_ylabel("rate")
    for a in (a1, a2, a3):
        a.set_xlabel("env steps")
        a.set_ylim(-0.03, 1.03)
        a.grid(alpha=0.3)
    handles, names = a2.get_legend_handles_labels()
    bottom = 0.05 + 0.045 * len(groups)
    fig.legend(handles, names, loc="lower center", bbox_to_anchor=(0.5, 0.03), fontsize=8,
               frameon=False)  # fmt: skip
    return _save(fig, out_dir, "success", bottom)


def learning_curves(groups: list[Group], out: Path, title: str) -> list[Path]:
    """Periodic validation success of each group over env steps and over the wall-clock hours of
    training (one core per run), mean +- std over seeds; ``out`` without suffix: PNG only."""
    col = _colors(groups)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for g in groups:
        band(a1, *eval_curves(g), g.label, col[g.name], ls="o-")
        band(a2, *eval_wall_curves(g), g.label, col[g.name])
    a1.set_xlabel("env steps (demonstrations and DAgger included)")
    a2.set_xlabel("wall-clock hours of training, one core per run")
    a1.set_ylabel("validation success rate")
    for a in (a1, a2):
        a.set_ylim(-0.03, 1.03)
        a.grid(alpha=0.3)
    a1.legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=10)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    path = out.with_suffix(".png")
    fig.text(0.005, 0.003, "mean ± std over seeds; dotted: fewer than all seeds", fontsize=7,
             color="0.4")  # fmt: skip
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return [path]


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
