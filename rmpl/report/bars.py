"""Outcome bars (the paper's Fig. 4 shape): how each row ends its trials, per part of a table
(an obstacle count of B, the seen shapes or the cylinder of C), as stacked bars.

Per row and part the trials split into four shares that add up to 1::

    success + near_goal + failure_collision + failure_other = 1

(``failure_collision``: a failure whose episode touched an obstacle; ``failure_other``: a failure
without a collision, a stall or a wander). A bar shows each share over the row's pooled trials
(failures at the bottom) and, as an error bar on the failure total, its standard deviation over
the row's seeds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SHARES = ("success", "near_goal", "failure_collision", "failure_other")
STACK = ("failure_collision", "failure_other", "near_goal", "success")  # bottom to top
COLORS = {"success": "#2ca02c", "near_goal": "#bcbd22", "failure_collision": "#d62728",
          "failure_other": "#7f7f7f"}  # fmt: skip


def shares(trials: list[dict]) -> dict[str, float]:
    """The four shares of ``trials`` (``outcome``, ``collided``); ValueError on another outcome."""
    k = dict.fromkeys(SHARES, 0)
    for t in trials:
        if t["outcome"] == "failure":
            k["failure_collision" if t.get("collided") else "failure_other"] += 1
        elif t["outcome"] in ("success", "near_goal"):
            k[t["outcome"]] += 1
        else:
            raise ValueError(f"unknown outcome {t['outcome']!r}")
    return {s: v / max(len(trials), 1) for s, v in k.items()}


def figure(table: dict[str, dict[str, dict]], out: Path, title: str) -> list[Path]:
    """Stacked bars of ``table[row][part]`` (:func:`shares` plus ``failure_std``) as ``out``
    with the suffixes .png and .svg; one panel per part."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(table)
    parts = list(dict.fromkeys(p for t in table.values() for p in t))
    width = max(7.5, 2.2 + 1.1 * len(rows) * len(parts))
    # the rotated row labels take about 0.045 in per character below the axes: the panel keeps
    # its ~3 in whatever their length
    height = 3.6 + 0.045 * max(map(len, rows), default=0)
    fig, axes = plt.subplots(1, len(parts), figsize=(width, height), sharey=True, squeeze=False)
    x = np.arange(len(rows))
    for ax, part in zip(axes[0], parts):
        cells = [table[r].get(part, {}) for r in rows]
        bottom = np.zeros(len(rows))
        for s in STACK:
            v = np.array([c.get(s, np.nan) for c in cells])
            ax.bar(x, v, bottom=bottom, color=COLORS[s], label=s.replace("_", " "), width=0.7)
            bottom = bottom + np.nan_to_num(v)
        fail = np.array([c.get("failure_collision", np.nan) + c.get("failure_other", 0.0)
                         for c in cells])  # fmt: skip
        err = np.array([c.get("failure_std") or 0.0 for c in cells])
        ax.errorbar(x, fail, yerr=err, fmt="none", ecolor="k", capsize=3, lw=1)
        ax.set_title(str(part))
        ax.set_xticks(x, rows, rotation=35, ha="right", fontsize=8)
        ax.set_ylim(0, 1)
    axes[0][0].set_ylabel("share of trials (failures at the bottom)")
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, loc="upper center", ncol=4, fontsize=8, frameon=False)
    import textwrap

    head = f"{title} (pooled over seeds; bar: failure std over seeds)"
    fig.suptitle(textwrap.fill(head, int(12 * width)), fontsize=9, y=1 - 0.3 / height)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.55 / height))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    files = [out.with_suffix(".png"), out.with_suffix(".svg")]
    for f in files:
        fig.savefig(f, dpi=120)
    plt.close(fig)
    return files
