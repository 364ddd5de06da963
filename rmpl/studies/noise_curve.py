"""``python -m rmpl.studies.noise_curve EVAL_JSON... --out PNG``: success and collision rate
against the obstacle-position error a state policy was given (``eval.obstacle_noise``).

Each ``eval.json`` comes from ``python -m rmpl.eval ... eval.obstacle_noise=S`` (a file without
the key counts as S = 0). The figure answers "how precisely must perception place the obstacle"
for the policy evaluated; docs/learning.md sets it beside the VAEs' probe errors.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def load_points(paths: list[Path]) -> list[dict]:
    """One point per file, sorted by noise: sigma (m), success, collision, trials."""
    pts = []
    for p in paths:
        d = json.loads(Path(p).read_text())
        pts.append({
            "sigma": float(d.get("obstacle_noise", 0.0)), "success": float(d["success_rate"]),
            "collision": float(d["collision_rate"]), "trials": int(d["trials"]), "file": str(p),
        })  # fmt: skip
    return sorted(pts, key=lambda r: r["sigma"])


def plot(points: list[dict], out: Path, marks: dict[str, float] | None = None) -> list[Path]:
    """Success / collision vs sigma with binomial standard errors; ``marks``: label -> sigma
    (vertical lines, e.g. the per-axis error of a VAE's probe). Writes PNG and SVG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = [100 * r["sigma"] for r in points]
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for key, style in (("success", "o-"), ("collision", "s--")):
        y = [100 * r[key] for r in points]
        e = [100 * math.sqrt(max(r[key] * (1 - r[key]), 1e-9) / r["trials"]) for r in points]
        ax.errorbar(x, y, yerr=e, fmt=style, capsize=3, label=key)
    for label, s in (marks or {}).items():
        ax.axvline(100 * s, color="grey", lw=0.8, ls=":")
        ax.text(100 * s, 50, label, rotation=90, va="center", ha="right", fontsize=8)
    ax.set_xlabel("obstacle position error per axis, sigma (cm, one offset per episode)")
    ax.set_ylabel("% of trials")
    ax.set_ylim(-5, 105)
    ax.grid(alpha=0.3)
    ax.legend(loc="center left")
    from rmpl.studies import save_figure

    return save_figure(fig, out)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("evals", nargs="+", type=Path)
    p.add_argument("--out", type=Path, required=True, help="figure path (.png and .svg)")
    p.add_argument("--mark", action="append", default=[], metavar="LABEL=SIGMA",
                   help="a vertical line, e.g. 'default VAE=0.055'")  # fmt: skip
    args = p.parse_args(argv)
    marks = {}
    for m in args.mark:
        label, _, v = m.rpartition("=")
        if not label:
            p.error(f"--mark {m!r}: expected LABEL=SIGMA")
        marks[label] = float(v)
    pts = load_points(args.evals)
    for r in pts:
        print(f"sigma {100 * r['sigma']:5.1f} cm  success {r['success']:5.0%}  "
              f"collision {r['collision']:5.0%}  ({r['trials']} trials)")  # fmt: skip
    for f in plot(pts, args.out, marks):
        print(f"[rmpl.studies.noise_curve] wrote {f}")


if __name__ == "__main__":
    main()
