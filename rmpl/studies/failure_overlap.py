"""``python -m rmpl.studies.failure_overlap --policy LABEL FILE... --policy LABEL FILE... [--json
PATH]``: do different policies fail on the same scenes?

Each ``--policy`` names one checkpoint and its ``rmpl.eval`` results (``eval.json``); several
files (for instance the two 50-scene sets) are joined into one scene set by the per-trial
``scene_seed``. Every policy must have been evaluated on the same scenes (an error
otherwise). A failure is any outcome but ``success``.

With ``N`` scenes and failure sets ``F_a``, ``F_b``, the table gives ``|F_a & F_b|`` beside what
independent failures would share on average, ``E = |F_a| |F_b| / N``, and the lift ``|F_a & F_b|
/ E`` (1: no more shared than chance; ``N / max(|F_a|, |F_b|)``: one policy's failures all among
the other's; ``null`` in the JSON, ``-`` in the table, where ``E = 0``: a policy with no
failure). Shared hard scenes show as lifts well above 1; failures specific to a policy (its seed,
its budget) as lifts near 1.

Also the number of scenes failed by exactly ``k`` of the ``P`` policies, against the count
independent failures with each policy's own rate would give (a Poisson-binomial over the
policies' rates, the same for every scene): hard scenes put more mass at large ``k``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import numpy as np

from rmpl.studies import write_json


def load_policy(files: list[Path]) -> dict[int, str]:
    """``{scene_seed: outcome}`` over ``files`` (ValueError if a file has no per-trial records
    or two files share a scene)."""
    outcomes: dict[int, str] = {}
    for f in files:
        rows = json.loads(Path(f).read_text()).get("per_trial") or []
        if not rows:
            raise ValueError(f"{f}: no per_trial records (an rmpl.eval eval.json has them)")
        for t in rows:
            s = int(t["scene_seed"])
            if s in outcomes:
                raise ValueError(f"{f}: scene {s} appears twice in one policy's files")
            outcomes[s] = t["outcome"]
    return outcomes


def failures(outcomes: dict[int, str]) -> set[int]:
    return {s for s, o in outcomes.items() if o != "success"}


def pairwise(fails: dict[str, set[int]], n: int) -> list[dict]:
    """One row per pair of policies: shared failures, their count under independence, lift."""
    rows = []
    for a, b in itertools.combinations(fails, 2):
        shared = len(fails[a] & fails[b])
        expected = len(fails[a]) * len(fails[b]) / n
        lift = shared / expected if expected > 0 else None  # a policy without failures
        rows.append({"a": a, "b": b, "shared": shared, "expected": expected, "lift": lift})
    return rows


def count_histogram(fails: dict[str, set[int]], scenes: list[int]) -> dict[str, list[float]]:
    """``observed[k]``: scenes failed by exactly k policies; ``independent[k]``: the expected
    count if every policy failed each scene independently with its own rate."""
    p = len(fails)
    observed = np.zeros(p + 1)
    for s in scenes:
        observed[sum(s in f for f in fails.values())] += 1
    dist = np.array([1.0])  # Poisson-binomial by convolution over the policies' rates
    for f in fails.values():
        q = len(f) / len(scenes)
        dist = np.convolve(dist, [1 - q, q])
    return {"observed": observed.tolist(), "independent": (dist * len(scenes)).tolist()}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", nargs="+", required=True, metavar="LABEL FILE",
                    help="a label, then the policy's eval.json files")  # fmt: skip
    ap.add_argument("--json", type=Path, help="also write the tables here")
    a = ap.parse_args(argv)
    try:
        if len(a.policy) < 2 or any(len(p) < 2 for p in a.policy):
            raise ValueError("--policy: give at least two, each as a label and its eval.json files")
        loaded = [(p[0], load_policy([Path(f) for f in p[1:]])) for p in a.policy]
        scenes = sorted(loaded[0][1])
        for label, out in loaded[1:]:
            if sorted(out) != scenes:
                raise ValueError(
                    f"{label}: evaluated on other scenes than {loaded[0][0]} "
                    f"({len(set(out) ^ set(scenes))} differ); use the same eval.seed and trials"
                )
        if len({label for label, _ in loaded}) != len(loaded):
            raise ValueError("--policy: two policies have the same label")
    except (OSError, ValueError, KeyError) as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    fails = {label: failures(out) for label, out in loaded}
    n = len(scenes)
    print(f"{n} scenes, {len(fails)} policies")
    for label, f in fails.items():
        print(f"  {label}: {len(f)} failures ({len(f) / n:.0%})")
    rows = pairwise(fails, n)
    width = max(len(k) for k in fails)
    print(f"\n{'policy a':{width}s}  {'policy b':{width}s}  shared  independent  lift")
    for r in rows:
        lift = "-" if r["lift"] is None else f"{r['lift']:4.1f}"
        print(f"{r['a']:{width}s}  {r['b']:{width}s}  {r['shared']:6d}  {r['expected']:11.1f}  "
              f"{lift:>4s}")  # fmt: skip
    hist = count_histogram(fails, scenes)
    print("\nscenes failed by k policies:  k  observed  independent")
    for k, (o, e) in enumerate(zip(hist["observed"], hist["independent"])):
        print(f"{'':30s}{k:2d}  {o:8.0f}  {e:11.1f}")
    result = {"scenes": n, "failures": {k: sorted(v) for k, v in fails.items()},
              "pairs": rows, "by_count": hist}  # fmt: skip
    if a.json:
        write_json(a.json, result)
    return result


if __name__ == "__main__":
    main()
