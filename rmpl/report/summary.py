"""The table and text of a training report: ``report.md`` beside the figures.

Per group of runs: seeds, env steps, the last and best periodic evaluation (mean +- population
std across seeds), the canonical held-out evaluations (``eval_NAME.json`` beside each run), the
wall-clock per phase, sample efficiency between groups and the failure modes of the last 25% of
training episodes (thresholds: the module constants, stated in report.md).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from rmpl.outcomes import RATES  # eval.json keys
from rmpl.report.figures import (
    FIGURES,
    diagnostics_figure,
    reward_figure,
    reward_terms_figure,
    success_figure,
)
from rmpl.report.runs import (
    LATE_FRACTION,
    WINDOW,
    Group,
    clip_run,
    eval_curves,
    find_runs,
    group_runs,
    late_episodes,
    mean_std,
)

SUCCESS_TARGET = 0.8
MOSTLY = 0.5  # a failure kind is "mostly" when it is at least this share of the failures
NOTABLE = 0.2  # a kind is mentioned when it is at least this share
SATURATED = 0.25  # mean fraction of action dims with |a| > 0.99
JOINT_LIMIT_RAD = 0.05  # an episode is "at a joint limit" when its margin is below this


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
    seeds that have one. Empty when no run has it (runs made before rmpl.timing)."""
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
