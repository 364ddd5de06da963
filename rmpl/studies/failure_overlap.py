"""``python -m rmpl.studies.failure_overlap --policy LABEL FILE... --policy LABEL FILE... [--json
PATH]``: do different policies fail on the same scenes?

Each ``--policy`` names one checkpoint and its ``rmpl.eval`` results (``eval.json``); several
files (for instance the two 50-scene sets) are joined into one scene set by the per-trial
``scene_seed``. Every policy must have been evaluated on the same scenes (an error
otherwise). A failure is any outcome but ``success``; with ``--failed failure`` only the outcome
``failure`` (the paper's: near-goal stops are not failures), as B's failure target counts it.

With ``N`` scenes and failure sets ``F_a``, ``F_b``, the table gives ``|F_a & F_b|`` beside what
independent failures would share on average, ``E = |F_a| |F_b| / N``, and the lift ``|F_a & F_b|
/ E`` (1: no more shared than chance; ``N / max(|F_a|, |F_b|)``: one policy's failures all among
the other's; ``null`` in the JSON, ``-`` in the table, where ``E = 0``: a policy with no
failure). Shared hard scenes show as lifts well above 1; failures specific to a policy (its seed,
its budget) as lifts near 1.

For the question "does policy b fail less than policy a on these scenes?" each pair also gets the
discordant counts ``only_a = |F_a - F_b|`` and ``only_b = |F_b - F_a|`` and the exact two-sided
McNemar (sign) test on them: under "a and b fail equally often" each of the ``d = only_a +
only_b`` discordant scenes is a's alone with probability 1/2, so

    p = min(1, 2 * sum_{i=0}^{min(only_a, only_b)} C(d, i) / 2^d)     (p = 1 when d = 0).

The scenes are shared, so this paired test is sharper than comparing two binomial rates.
``--obstacles K`` keeps only the trials with ``K`` obstacles (B's table is per count).

Also the number of scenes failed by exactly ``k`` of the ``P`` policies, against the count
independent failures with each policy's own rate would give (a Poisson-binomial over the
policies' rates, the same for every scene): hard scenes put more mass at large ``k``.

The pooled failure rate over all ``P N`` trials, ``p = sum_a |F_a| / (P N)``, comes with two
standard errors. The binomial one, ``sqrt(p (1 - p) / (P N))``, treats the trials as
independent. The policies share the scenes, though, so with ``m_s = (policies failing s) / P``
the scene-clustered one is the standard error of the mean of the ``N`` scene means,

    SE_scenes = sqrt( sum_s (m_s - p)^2 / (N (N - 1)) ),

which equals ``sqrt(p (1 - p) / (N - 1))`` for one policy and stays there however many policies
fail exactly the same scenes, while the binomial one shrinks as ``1 / sqrt(P)``.

``--field NAME`` averages a numeric per-trial field (for instance
``readout_obstacle_error_start``, the readout's miss of the obstacle at the first image) over the
policies on each scene, then over the scenes failed by exactly ``k`` policies (trials without a
value are left out). ``--reference LABEL FILE...`` adds a policy that is not counted in ``k``
(for instance the same checkpoint on the simulator's positions, ``eval.readout=truth``) and
gives its failures among the scenes failed by exactly ``k`` of the others: where every policy
fails and the reference does not, the scene is lost to perception, not to the policy.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np

from rmpl.studies import write_json


def load_policy(files: list[Path], obstacles: int | None = None) -> dict[int, str]:
    """``{scene_seed: outcome}`` over ``files``, only trials with ``obstacles`` obstacles when
    given (ValueError if a file has no such per-trial records or two files share a scene)."""
    return {s: t["outcome"] for s, t in load_trials(files, obstacles).items()}


def load_trials(files: list[Path], obstacles: int | None = None) -> dict[int, dict]:
    """``{scene_seed: per-trial record}`` over ``files``, as :func:`load_policy`."""
    outcomes: dict[int, dict] = {}
    for f in files:
        rows = json.loads(Path(f).read_text()).get("per_trial") or []
        if not rows:
            raise ValueError(f"{f}: no per_trial records (an rmpl.eval eval.json has them)")
        if obstacles is not None:
            if any("num_obstacles" not in t for t in rows):
                raise ValueError(f"--obstacles={obstacles}: {f} has trials without num_obstacles")
            rows = [t for t in rows if int(t["num_obstacles"]) == obstacles]
            if not rows:
                raise ValueError(f"--obstacles={obstacles}: {f} has no trial with that count")
        for t in rows:
            s = int(t["scene_seed"])
            if s in outcomes:
                hint = ""
                if obstacles is None and len({t.get("num_obstacles") for t in rows}) > 1:
                    hint = " (each obstacle count reuses the scene seeds: give --obstacles K)"
                raise ValueError(f"{f}: scene {s} appears twice in one policy's files{hint}")
            outcomes[s] = t
    return outcomes


def failures(outcomes: dict[int, str], failed: str = "not_success") -> set[int]:
    """The scenes whose outcome is not ``success`` (``failed="not_success"``) or is
    ``failure`` (``failed="failure"``: near-goal stops do not count, as B's failure target)."""
    if failed == "failure":
        return {s for s, o in outcomes.items() if o == "failure"}
    return {s for s, o in outcomes.items() if o != "success"}


def mcnemar_exact(only_a: int, only_b: int) -> float:
    """Exact two-sided McNemar p-value of ``only_a`` against ``only_b`` discordant scenes."""
    d = only_a + only_b
    if d == 0:
        return 1.0
    tail = sum(math.comb(d, i) for i in range(min(only_a, only_b) + 1))
    return min(1.0, 2 * tail / 2**d)


def pairwise(fails: dict[str, set[int]], n: int) -> list[dict]:
    """One row per pair of policies: shared failures, their count under independence, lift,
    the discordant counts and their exact McNemar p-value."""
    rows = []
    for a, b in itertools.combinations(fails, 2):
        shared = len(fails[a] & fails[b])
        expected = len(fails[a]) * len(fails[b]) / n
        lift = shared / expected if expected > 0 else None  # a policy without failures
        only_a, only_b = len(fails[a] - fails[b]), len(fails[b] - fails[a])
        rows.append({"a": a, "b": b, "shared": shared, "expected": expected, "lift": lift,
                     "only_a": only_a, "only_b": only_b,
                     "p_mcnemar": mcnemar_exact(only_a, only_b)})  # fmt: skip
    return rows


def count_histogram(fails: dict[str, set[int]], scenes: list[int]) -> dict[str, list[float]]:
    """``observed[k]``: scenes failed by exactly k policies; ``independent[k]``: the expected
    count if every policy failed each scene independently with its own rate."""
    observed = np.array([len(g) for g in scenes_by_count(fails, scenes)], dtype=float)
    dist = np.array([1.0])  # Poisson-binomial by convolution over the policies' rates
    for f in fails.values():
        q = len(f) / len(scenes)
        dist = np.convolve(dist, [1 - q, q])
    return {"observed": observed.tolist(), "independent": (dist * len(scenes)).tolist()}


def pooled(fails: dict[str, set[int]], scenes: list[int]) -> dict[str, float]:
    """The pooled failure rate over all policies' trials with its binomial and its
    scene-clustered standard error (module docstring; needs at least two scenes)."""
    n, p_count = len(scenes), len(fails)
    m = np.array([sum(s in f for f in fails.values()) / p_count for s in scenes])
    rate = float(m.mean())
    return {"rate": rate, "trials": n * p_count,
            "se_binomial": math.sqrt(rate * (1 - rate) / (n * p_count)),
            "se_scenes": math.sqrt(float(np.sum((m - rate) ** 2)) / (n * (n - 1)))}  # fmt: skip


def scenes_by_count(fails: dict[str, set[int]], scenes: list[int]) -> list[list[int]]:
    """``groups[k]``: the scenes failed by exactly ``k`` of the policies."""
    groups: list[list[int]] = [[] for _ in range(len(fails) + 1)]
    for s in scenes:
        groups[sum(s in f for f in fails.values())].append(s)
    return groups


def field_by_count(trials: dict[str, dict[int, dict]], groups: list[list[int]], field: str):
    """Per ``k``: how many scenes have ``field`` and the mean over them of its mean over the
    policies (None where no scene has a value). KeyError if no trial has the field at all."""
    if not any(field in t for tr in trials.values() for t in tr.values()):
        raise KeyError(f"--field={field}: no per-trial record has it")
    out = []
    for group in groups:
        per_scene = []
        for s in group:
            vals = [tr[s].get(field) for tr in trials.values()]
            try:
                vals = [float(v) for v in vals if v is not None]
            except (TypeError, ValueError):
                raise ValueError(f"--field={field}: scene {s} has a non-numeric value") from None
            if vals:
                per_scene.append(sum(vals) / len(vals))
        mean = sum(per_scene) / len(per_scene) if per_scene else None
        out.append({"scenes": len(per_scene), "mean": mean})
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", nargs="+", required=True, metavar="LABEL FILE",
                    help="a label, then the policy's eval.json files")  # fmt: skip
    ap.add_argument("--obstacles", type=int, metavar="K", help="only the trials with K obstacles")
    ap.add_argument("--failed", choices=("not_success", "failure"), default="not_success",
                    help="what counts as failed: any outcome but success, or only failure")  # fmt: skip
    ap.add_argument(
        "--field",
        metavar="NAME",
        help="a numeric per-trial field to average over the scenes failed by k",
    )
    ap.add_argument(
        "--reference",
        nargs="+",
        metavar="LABEL FILE",
        help="a label and eval.json files of a policy not counted in k",
    )
    ap.add_argument("--json", type=Path, help="also write the tables here")
    a = ap.parse_args(argv)
    try:
        if len(a.policy) < 2 or any(len(p) < 2 for p in a.policy):
            raise ValueError("--policy: give at least two, each as a label and its eval.json files")
        if a.obstacles is not None and a.obstacles < 1:
            raise ValueError(f"--obstacles={a.obstacles}: give a count of at least 1")
        if a.reference is not None and len(a.reference) < 2:
            raise ValueError("--reference: give a label and its eval.json files")
        trials = [(p[0], load_trials([Path(f) for f in p[1:]], a.obstacles)) for p in a.policy]
        loaded = [(label, {s: t["outcome"] for s, t in tr.items()}) for label, tr in trials]
        if a.reference is not None:
            ref = load_policy([Path(f) for f in a.reference[1:]], a.obstacles)
            loaded.append((f"--reference {a.reference[0]}", ref))
        scenes = sorted(loaded[0][1])
        for label, out in loaded[1:]:
            if sorted(out) != scenes:
                raise ValueError(
                    f"{label}: evaluated on other scenes than {loaded[0][0]} "
                    f"({len(set(out) ^ set(scenes))} differ); use the same eval.seed and trials"
                )
        if a.reference is not None:
            loaded.pop()
        if len({label for label, _ in loaded}) != len(loaded):
            raise ValueError("--policy: two policies have the same label")
        fails = {label: failures(out, a.failed) for label, out in loaded}
        groups = scenes_by_count(fails, scenes)
        fields = None if a.field is None else field_by_count(dict(trials), groups, a.field)
        if len(scenes) < 2:
            raise ValueError(f"{len(scenes)} scene: the pooled standard errors need at least two")
    except (OSError, ValueError, KeyError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else e
        print(f"error: {msg}", file=sys.stderr)
        raise SystemExit(2) from None
    ref_fails = None if a.reference is None else failures(ref, a.failed)
    n = len(scenes)
    only = "" if a.obstacles is None else f" with {a.obstacles} obstacle" + "s" * (a.obstacles > 1)
    what = "failures" if a.failed == "failure" else "non-successes"
    print(f"{n} scenes{only}, {len(fails)} policies, failed = {what}")
    for label, f in fails.items():
        print(f"  {label}: {len(f)} failures ({len(f) / n:.0%})")
    rows = pairwise(fails, n)
    width = max(len(k) for k in fails)
    print(f"\n{'policy a':{width}s}  {'policy b':{width}s}  shared  independent  lift  "
          "only a  only b  McNemar p")  # fmt: skip
    for r in rows:
        lift = "-" if r["lift"] is None else f"{r['lift']:4.1f}"
        print(f"{r['a']:{width}s}  {r['b']:{width}s}  {r['shared']:6d}  {r['expected']:11.1f}  "
              f"{lift:>4s}  {r['only_a']:6d}  {r['only_b']:6d}  {r['p_mcnemar']:9.3g}")  # fmt: skip
    pool = pooled(fails, scenes)
    print(
        f"\npooled: {pool['rate']:.1%} failures over {pool['trials']} trials, SE "
        f"{pool['se_binomial']:.1%} binomial, {pool['se_scenes']:.1%} with scenes as clusters"
    )
    hist = count_histogram(fails, scenes)
    if ref_fails is not None:
        hist["reference"] = {
            "label": a.reference[0],
            "failures": [len(ref_fails.intersection(g)) for g in groups],
        }
    if fields is not None:
        hist["field"] = {"name": a.field, "by_k": fields}
    head = "\nscenes failed by k policies:  k  observed  independent"
    if fields is not None:
        head += f"  mean {a.field}"
    if ref_fails is not None:
        head += f"  {a.reference[0]} fails"
    print(head)
    for k, (o, e) in enumerate(zip(hist["observed"], hist["independent"])):
        line = f"{'':30s}{k:2d}  {o:8.0f}  {e:11.1f}"
        if fields is not None:
            v = fields[k]["mean"]
            line += f"  {'-' if v is None else f'{v:.4g}':>{len(a.field) + 5}s}"
        if ref_fails is not None:
            line += f"  {hist['reference']['failures'][k]:>{len(a.reference[0]) + 3}d} / {o:.0f}"
        print(line)
    result = {"scenes": n, "obstacles": a.obstacles, "failed": a.failed,
              "failures": {k: sorted(v) for k, v in fails.items()},
              "pairs": rows, "by_count": hist, "pooled": pool}  # fmt: skip
    if a.json:
        write_json(a.json, result)
    return result


if __name__ == "__main__":
    main()
