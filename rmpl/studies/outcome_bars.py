"""``python -m rmpl.studies.outcome_bars --mode LABEL FILE... --mode LABEL FILE... --out DIR
[--target-failure 0.05] [--json PATH]``: how each evaluation mode ends its episodes, per obstacle
count, as stacked bars.

Each ``--mode`` names one way of evaluating (a readout, a leaf, a checkpoint budget) and its
``rmpl.eval`` results, one ``eval.json`` per seed. Per file and obstacle count (the per-trial
``num_obstacles``) the trials split into four shares that add up to 1::

    success + near_goal + failure_collision + failure_other = 1

(``failure_collision``: a failure whose episode touched an obstacle; ``failure_other``: a
failure without a collision, a stall or a wander). The bars show each share's mean over the
mode's files, and the failure total's standard deviation over them as an error bar; the dashed
line is the failure target (failures are stacked at the bottom, so a bar whose failure part
ends under the line meets it) (``--target-failure``, Experiment B's 5% on 1-2 obstacles). Writes
``DIR/outcomes.png`` and ``.svg`` and prints the table (Markdown).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from rmpl.studies import save_figure, write_json

SHARES = ("success", "near_goal", "failure_collision", "failure_other")
STACK = ("failure_collision", "failure_other", "near_goal", "success")  # bottom to top
COLORS = {"success": "#2ca02c", "near_goal": "#bcbd22", "failure_collision": "#d62728",
          "failure_other": "#7f7f7f"}  # fmt: skip


def shares(per_trial: list[dict]) -> dict[int, dict[str, float]]:
    """``{num_obstacles: {share: fraction}}`` of one evaluation's trials (module docstring)."""
    out: dict[int, dict[str, float]] = {}
    for n in sorted({int(t["num_obstacles"]) for t in per_trial}):
        rows = [t for t in per_trial if int(t["num_obstacles"]) == n]
        k = {s: 0 for s in SHARES}
        for t in rows:
            if t["outcome"] == "failure":
                k["failure_collision" if t["collided"] else "failure_other"] += 1
            elif t["outcome"] in ("success", "near_goal"):
                k[t["outcome"]] += 1
            else:
                raise ValueError(f"unknown outcome {t['outcome']!r}")
        out[n] = {s: v / len(rows) for s, v in k.items()}
    return out


def load_mode(files: list[Path]) -> dict[int, dict[str, list[float]]]:
    """``{num_obstacles: {share: [fraction per file]}}`` (ValueError when a file has no
    per-trial records or the files do not hold the same obstacle counts)."""
    per_file = []
    for f in files:
        rows = json.loads(Path(f).read_text()).get("per_trial") or []
        if not rows:
            raise ValueError(f"{f}: no per_trial records (an rmpl.eval eval.json has them)")
        per_file.append(shares(rows))
    counts = sorted(per_file[0])
    for f, s in zip(files, per_file):
        if sorted(s) != counts:
            raise ValueError(f"{f}: obstacle counts {sorted(s)}, the mode's first file {counts}")
    return {n: {s: [p[n][s] for p in per_file] for s in SHARES} for n in counts}


def summary(modes: dict[str, dict]) -> dict:
    """Per mode and count: each share's mean, the failure total's mean and std over files."""
    out: dict = {}
    for label, by_n in modes.items():
        out[label] = {}
        for n, sh in by_n.items():
            fail = np.add(sh["failure_collision"], sh["failure_other"])
            out[label][str(n)] = {s: float(np.mean(v)) for s, v in sh.items()} | {
                "failure": float(fail.mean()), "failure_std": float(fail.std()),
                "files": len(fail),
            }  # fmt: skip
    return out


def figure(table: dict, out_dir: Path, target: float | None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(table)
    counts = sorted({int(n) for t in table.values() for n in t})
    width = max(7.5, 2.2 + 1.1 * len(labels) * len(counts))  # room for the title with few bars
    fig, axes = plt.subplots(1, len(counts), figsize=(width, 4.2), sharey=True, squeeze=False)
    x = np.arange(len(labels))
    for ax, n in zip(axes[0], counts):
        bottom = np.zeros(len(labels))
        for s in STACK:
            v = np.array([table[m].get(str(n), {}).get(s, np.nan) for m in labels])
            ax.bar(x, v, bottom=bottom, color=COLORS[s], label=s.replace("_", " "), width=0.7)
            bottom = bottom + np.nan_to_num(v)
        fail = np.array([table[m].get(str(n), {}).get("failure", np.nan) for m in labels])
        err = np.array([table[m].get(str(n), {}).get("failure_std", 0.0) for m in labels])
        # the failure total is the bottom two shares: its error bar sits on their top
        ax.errorbar(x, fail, yerr=err, fmt="none", ecolor="k", capsize=3, lw=1)
        if target is not None:
            ax.axhline(target, color="k", ls="--", lw=1)
        ax.set_title(f"{n} obstacle{'s' if n > 1 else ''}")
        ax.set_xticks(x, labels, rotation=35, ha="right", fontsize=8)
        ax.set_ylim(0, 1)
    axes[0][0].set_ylabel("share of trials (failures at the bottom)")
    handles, names = axes[0][0].get_legend_handles_labels()
    extra = f"; dashed: failure target {target:.0%}" if target is not None else ""
    fig.legend(handles, names, loc="upper center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"outcomes per evaluation mode (mean over seeds; bar: failure std{extra})",
                 fontsize=9, y=0.93)  # fmt: skip
    paths = save_figure(fig, out_dir / "outcomes", rect=(0, 0, 1, 0.88))
    return paths


def markdown(table: dict) -> str:
    counts = sorted({int(n) for t in table.values() for n in t})
    head = "| mode | seeds | " + " | ".join(
        f"success / failure (collision + other), {n}" for n in counts
    )
    lines = [head + " |", "|---|---|" + "---|" * len(counts)]
    for m, t in table.items():
        cells = []
        for n in counts:
            r = t.get(str(n))
            cells.append("-" if r is None else (
                f"{r['success']:.0%} / {r['failure']:.0%} +- {r['failure_std']:.0%} "
                f"({r['failure_collision']:.0%} + {r['failure_other']:.0%})"))  # fmt: skip
        files = max(r["files"] for r in t.values())
        lines.append(f"| {m} | {files} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mode", action="append", nargs="+", required=True, metavar="LABEL FILE",
                    help="a label, then the mode's eval.json files (one per seed)")  # fmt: skip
    ap.add_argument("--out", type=Path, required=True, help="directory for outcomes.png/.svg")
    ap.add_argument("--target-failure", type=float, default=0.05,
                    help="the failure target drawn as a line (negative: none)")  # fmt: skip
    ap.add_argument("--json", type=Path, help="also write the table here")
    a = ap.parse_args(argv)
    try:
        if any(len(m) < 2 for m in a.mode):
            raise ValueError("--mode: give a label and at least one eval.json file")
        if len({m[0] for m in a.mode}) != len(a.mode):
            raise ValueError("--mode: two modes have the same label")
        modes = {m[0]: load_mode([Path(f) for f in m[1:]]) for m in a.mode}
    except (OSError, ValueError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    table = summary(modes)
    target = a.target_failure if a.target_failure >= 0 else None
    paths = figure(table, a.out, target)
    print(markdown(table))
    print("\nwrote " + ", ".join(map(str, paths)))
    if a.json:
        write_json(a.json, table)
    return table


if __name__ == "__main__":
    main()
