"""``python -m rmpl.studies.readout_errors EVAL_JSON... [--bins 3] [--out PNG] [--offsets-out PNG
[--title T]]``: do a readout policy's failures come with the readout's larger errors?

Each ``eval.json`` is an ``rmpl.eval`` result of a policy trained with ``obs.readout=true``: its
per-trial records carry ``readout_goal_error`` and ``readout_obstacle_error``, the mean over the
episode's steps of ``||p_hat - p||`` between the position the actor read and the simulator's
(rmpl/rollout.py). The trials of all files are pooled and split into ``--bins`` quantile bins
of each error; per bin the table gives the trials, the success rate and the collision rate,
with the binomial standard error ``sqrt(p (1 - p) / n)``. If the failures came from the
readout's error, the success rate would fall from the first bin to the last.

Where the records carry them (``rmpl.eval`` since session 11), the same for the errors at the
episode's first observation (``*_start``): the per-episode mean is confounded by the episode's
length (a collision ends it early, before the arm nears the obstacle), the first one is not.

Also prints the mean error over successes and over the other trials, per file and pooled; and,
where the records carry ``readout_obstacle_offset_start`` (the vector from each present obstacle
to its nearest slot at the first observation, ``p_hat - p``), its mean (the bias) and rms per
world axis over successes and the other trials, and split into the front camera's depth (along
its optical axis) and the rest; its per-trial components (x, y, z, depth) are binned like the
errors: whether a miss that costs an episode has a direction.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

KEYS = ("readout_obstacle_error", "readout_goal_error")
START = ("readout_obstacle_error_start", "readout_goal_error_start",
         "readout_obstacle_miss_start")  # at the first observation  # fmt: skip
OFFSET = "readout_obstacle_offset_start"


def load_trials(paths: list[Path]) -> list[dict]:
    """The per-trial records of every file that carry readout errors (ValueError if none)."""
    out = []
    for p in paths:
        d = json.loads(Path(p).read_text())
        rows = [t for t in d.get("per_trial", []) if t.get(KEYS[0]) is not None]
        out += [{**t, "file": str(p)} for t in rows]
    if not out:
        raise ValueError("no trial with readout errors (evaluate a policy with obs.readout=true)")
    return out


def binned(trials: list[dict], key: str, bins: int) -> list[dict]:
    """Quantile bins of ``key``: lo, hi (m), n, success and collision rates with their
    standard errors. Every trial falls in exactly one bin."""
    vals = np.array([t[key] for t in trials], float)
    edges = np.quantile(vals, np.linspace(0, 1, bins + 1))
    idx = np.clip(np.searchsorted(edges, vals, side="right") - 1, 0, bins - 1)
    rows = []
    for b in range(bins):
        part = [t for t, i in zip(trials, idx) if i == b]
        n = len(part)
        row = {"lo": float(edges[b]), "hi": float(edges[b + 1]), "n": n}
        for name, hit in (("success", lambda t: t["outcome"] == "success"),
                          ("collision", lambda t: bool(t["collided"]))):  # fmt: skip
            p = sum(map(hit, part)) / n if n else float("nan")
            row[name] = p
            row[f"{name}_se"] = math.sqrt(p * (1 - p) / n) if n else float("nan")
        rows.append(row)
    return rows


def camera_axis() -> np.ndarray:
    """The front camera's optical axis (unit, world frame): from its position to its target."""
    from rmpl.env.scene import Arena

    a = np.asarray(Arena.FRONT_CAM_TARGET, float) - np.asarray(Arena.FRONT_CAM_POS, float)
    return a / np.linalg.norm(a)


COMPONENTS = ("x", "y", "z", "depth")


def depth_lateral(e: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``e`` (n, 3) split along a unit ``axis``: ``(e . a, ||e - (e . a) a||)``."""
    depth = e @ axis
    return depth, np.linalg.norm(e - depth[:, None] * axis, axis=1)


def add_offset_components(trials: list[dict], axis: np.ndarray) -> tuple[str, ...]:
    """Give each trial that carries :data:`OFFSET` the mean over its obstacles of each world
    component of ``p_hat - p`` and of its camera depth ``e . a`` (m), as keys
    ``readout_obstacle_offset_start_{x,y,z,depth}``, so that they are binned like the errors.
    Returns the keys that every trial now carries."""
    for t in trials:
        if t.get(OFFSET):
            a = np.asarray(t[OFFSET], float).reshape(-1, 3)
            for c, v in zip(COMPONENTS, (*a.mean(0), float((a @ axis).mean()))):
                t[f"{OFFSET}_{c}"] = float(v)
    keys = tuple(f"{OFFSET}_{c}" for c in COMPONENTS)
    return keys if trials and all(keys[0] in t for t in trials) else ()


def offset_stats(trials: list[dict], axis: np.ndarray | None = None) -> dict[str, dict]:
    """Per group (all, success, other): ``n`` obstacles, and the ``mean`` and ``rms`` of
    ``p_hat - p`` per world axis (m) over the present obstacles of the trials that carry
    :data:`OFFSET`. With a unit ``axis`` (the camera's optical axis), also the offset's component
    along it, ``e . a`` (``depth_mean``, ``depth_rms``: the error in the camera's depth, positive
    away from the camera), and the rms of the rest, ``||e - (e . a) a||`` (``lateral_rms``).
    Empty if no trial carries offsets."""
    out = {}
    with_off = [t for t in trials if t.get(OFFSET)]
    for name, keep in (("all", lambda t: True), ("success", lambda t: t["outcome"] == "success"),
                       ("other", lambda t: t["outcome"] != "success")):  # fmt: skip
        rows = [o for t in with_off if keep(t) for o in t[OFFSET]]
        if rows:
            a = np.asarray(rows, float).reshape(-1, 3)
            out[name] = {"n": len(a), "mean": a.mean(0).tolist(),
                         "rms": np.sqrt((a**2).mean(0)).tolist()}  # fmt: skip
            if axis is not None:
                depth, lateral = depth_lateral(a, axis)
                out[name].update(depth_mean=float(depth.mean()),
                                 depth_rms=float(np.sqrt((depth**2).mean())),
                                 lateral_rms=float(np.sqrt((lateral**2).mean())))  # fmt: skip
    return out


def plot(tables: dict[str, list[dict]], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows_n = (len(tables) + 1) // 2
    fig, axes = plt.subplots(rows_n, 2, figsize=(10.4, 3.6 * rows_n), squeeze=False)
    for ax in axes.flat[len(tables) :]:
        ax.axis("off")
    for ax, (key, rows) in zip(axes.flat, tables.items()):
        x = np.arange(len(rows))
        for name, off, color in (("success", -0.2, "tab:green"), ("collision", 0.2, "tab:red")):
            ax.bar(x + off, [100 * r[name] for r in rows], 0.4,
                   yerr=[100 * r[f"{name}_se"] for r in rows], capsize=3, color=color, label=name)  # fmt: skip
        ax.set_xticks(x, [f"{100 * r['lo']:.1f}-{100 * r['hi']:.1f}\n(n={r['n']})" for r in rows])
        ax.set_xlabel(f"{key.removeprefix('readout_').replace('_', ' ')} (cm, quantile bins)")
        ax.set_ylabel("% of trials")
        ax.set_ylim(0, 105)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    from rmpl.studies import save_figure

    return save_figure(fig, out)


def plot_offsets(trials: list[dict], axis: np.ndarray, out: Path, title: str = "") -> list[Path]:
    """Each present obstacle's start offset as a point: its camera depth error ``e . a`` against
    the rest's length ``||e - (e . a) a||`` (cm), green where the trial succeeded, red where not."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.6, 4.4))
    for name, ok, color in (("success", True, "tab:green"), ("other", False, "tab:red")):
        rows = [o for t in trials if t.get(OFFSET) and (t["outcome"] == "success") == ok
                for o in t[OFFSET]]  # fmt: skip
        if rows:
            a = 100 * np.asarray(rows, float).reshape(-1, 3)
            depth, lateral = depth_lateral(a, axis)
            ax.scatter(depth, lateral, s=14, color=color, alpha=0.7, label=f"{name} (n={len(a)})")
    ax.axvline(0, color="0.5", lw=0.8)
    ax.set_xlabel("camera depth error e . a (cm, > 0: read too far from the camera)")
    ax.set_ylabel("lateral error (cm)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    from rmpl.studies import save_figure

    return save_figure(fig, out)


def _mean(trials, key, ok):
    v = [t[key] for t in trials if (t["outcome"] == "success") == ok]
    return f"{100 * np.mean(v):.2f} cm (n={len(v)})" if v else "-"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("evals", nargs="+", type=Path)
    p.add_argument("--bins", type=int, default=3)
    p.add_argument("--out", type=Path, help="figure path (.png and .svg)")
    p.add_argument(
        "--offsets-out",
        type=Path,
        help="scatter of the start offsets, camera depth against lateral (.png, .svg)",
    )
    p.add_argument("--title", default="", help="title of the offsets scatter")
    a = p.parse_args(argv)
    if a.bins < 1:
        print(f"error: --bins={a.bins}: must be >= 1", file=sys.stderr)
        raise SystemExit(2)
    try:
        trials = load_trials(a.evals)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    if a.offsets_out and not any(t.get(OFFSET) for t in trials):
        print(f"error: --offsets-out: no trial carries {OFFSET} (rmpl.eval since session 25)",
              file=sys.stderr)  # fmt: skip
        raise SystemExit(2)
    print(f"{len(trials)} trials from {len(a.evals)} file(s)")
    components = add_offset_components(trials, camera_axis())
    for f in sorted({t["file"] for t in trials}) + ["pooled"]:
        ts = trials if f == "pooled" else [t for t in trials if t["file"] == f]
        for key in KEYS + tuple(k for k in START if all(t.get(k) is not None for t in ts)):
            print(f"  {f}: {key}: success {_mean(ts, key, True)}, other {_mean(ts, key, False)}")
    keys = KEYS + tuple(k for k in START if all(t.get(k) is not None for t in trials)) + components
    tables = {key: binned(trials, key, a.bins) for key in keys}
    for key, rows in tables.items():
        print(f"\n{key} (pooled)   n   success     collision")
        for r in rows:
            print(f"  {100 * r['lo']:5.2f}-{100 * r['hi']:5.2f} cm  {r['n']:3d}  "
                  f"{r['success']:4.0%} +- {r['success_se']:3.0%}  "
                  f"{r['collision']:4.0%} +- {r['collision_se']:3.0%}")  # fmt: skip
    stats = offset_stats(trials, camera_axis())
    if stats:
        print("\nstart offset p_hat - p (pooled, cm)  n   mean x / y / z        rms x / y / z"
              "        camera depth mean / rms, lateral rms")  # fmt: skip
        for name, v in stats.items():
            m, r = (" / ".join(f"{100 * c:5.2f}" for c in v[k]) for k in ("mean", "rms"))
            print(f"  {name:<8} {v['n']:4d}  {m}   {r}   {100 * v['depth_mean']:5.2f} / "
                  f"{100 * v['depth_rms']:4.2f}, {100 * v['lateral_rms']:4.2f}")  # fmt: skip
    if a.out:
        for f in plot(tables, a.out):
            print(f"[rmpl.studies.readout_errors] wrote {f}")
    if a.offsets_out:
        for f in plot_offsets(trials, camera_axis(), a.offsets_out, a.title):
            print(f"[rmpl.studies.readout_errors] wrote {f}")


if __name__ == "__main__":
    main()
