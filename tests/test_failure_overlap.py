"""rmpl.studies.failure_overlap: shared failures across policies against independence."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rmpl.studies.failure_overlap import (
    count_histogram,
    main,
    mcnemar_exact,
    pairwise,
    pooled,
)


def _eval(path, seeds, failed, counts=None):
    rows = [{"scene_seed": s, "outcome": "failure" if s in failed else "success"} for s in seeds]
    if counts is not None:
        for r in rows:
            r["num_obstacles"] = counts(r["scene_seed"])
    path.write_text(json.dumps({"trials": len(rows), "per_trial": rows}))
    return str(path)


def test_pairs_and_counts_by_hand(tmp_path):
    # 10 scenes over two files per policy; a fails {0, 1, 2, 3}, b fails {2, 3, 7}, c fails {9}
    lo, hi = range(5), range(5, 10)
    pol = {"a": {0, 1, 2, 3}, "b": {2, 3, 7}, "c": {9}}
    args = []
    for name, f in pol.items():
        args += ["--policy", name, _eval(tmp_path / f"{name}1.json", lo, f)]
        args.append(_eval(tmp_path / f"{name}2.json", hi, f))
    out = main([*args, "--json", str(tmp_path / "o.json")])
    assert out["scenes"] == 10 and out["failures"] == {k: sorted(v) for k, v in pol.items()}
    ab = next(r for r in out["pairs"] if (r["a"], r["b"]) == ("a", "b"))
    assert ab["shared"] == 2 and ab["expected"] == pytest.approx(4 * 3 / 10)
    assert ab["lift"] == pytest.approx(2 / 1.2)
    # discordant: a alone on 0, 1; b alone on 7; p = 2 (C(3,0) + C(3,1)) / 2^3, capped at 1
    assert (ab["only_a"], ab["only_b"], ab["p_mcnemar"]) == (2, 1, 1.0)
    ac = next(r for r in out["pairs"] if (r["a"], r["b"]) == ("a", "c"))
    assert ac["shared"] == 0 and ac["lift"] == 0
    # scene 2 and 3: 2 policies; 0, 1, 7, 9: 1; the other 4: none
    assert out["by_count"]["observed"] == [4, 4, 2, 0]
    ind = out["by_count"]["independent"]
    assert sum(ind) == pytest.approx(10)
    assert ind[3] == pytest.approx(10 * 0.4 * 0.3 * 0.1)  # all three fail one scene
    assert ind[0] == pytest.approx(10 * 0.6 * 0.7 * 0.9)
    assert json.loads((tmp_path / "o.json").read_text())["by_count"]["observed"] == [4, 4, 2, 0]


def test_two_policy_histogram_is_the_product_of_rates():
    fails = {"x": {0, 1}, "y": {1, 2, 3}}
    h = count_histogram(fails, list(range(10)))
    assert h["observed"] == [6, 3, 1]
    assert h["independent"] == pytest.approx(
        [10 * 0.8 * 0.7, 10 * (0.2 * 0.7 + 0.8 * 0.3), 10 * 0.2 * 0.3]
    )
    assert pairwise(fails, 10)[0]["expected"] == pytest.approx(0.6)


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    a = _eval(tmp_path / "a.json", range(5), {1})
    b = _eval(tmp_path / "b.json", range(1, 6), {1})  # other scenes
    for argv, msg in (
        (["--policy", "a", a, "--policy", "b", b], "evaluated on other scenes"),
        (["--policy", "a", a, "--policy", "a", a], "same label"),
        (["--policy", "a", a, a, "--policy", "b", a], "appears twice"),
        (["--policy", "a", a], "at least two"),
        (["--policy", "a", a, "--policy", "b", str(tmp_path / "missing.json")], "missing.json"),
    ):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and msg in err and "\n" not in err
    r = subprocess.run([sys.executable, "-m", "rmpl.studies.failure_overlap", "--policy", "a", a,
                        "--policy", "b", b], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and r.stderr.startswith("error:")


def test_a_policy_without_failures_gives_no_lift_and_strict_json(tmp_path, capsys):
    # E = 0 for every pair with "none": the lift is undefined, written as null (never NaN)
    a = _eval(tmp_path / "a.json", range(6), {1, 2})
    z = _eval(tmp_path / "z.json", range(6), set())
    out = main(["--policy", "a", a, "--policy", "none", z, "--json", str(tmp_path / "o.json")])
    assert out["pairs"][0]["expected"] == 0 and out["pairs"][0]["lift"] is None

    def no_constants(name):
        raise AssertionError(f"non-standard JSON constant {name}")

    text = (tmp_path / "o.json").read_text()
    assert json.loads(text, parse_constant=no_constants)["pairs"][0]["lift"] is None
    line = capsys.readouterr().out.splitlines()[5].split()  # a, b, shared, independent, lift, ...
    assert line[4] == "-" and line[5:7] == ["2", "0"] and float(line[7]) == pytest.approx(0.5)


def _brute_force_p(only_a, only_b):
    """Two-sided sign test by enumeration: the probability, over all 2^d fair assignments of the
    discordant scenes, of a split at least as uneven as the observed one."""
    d = only_a + only_b
    worst = abs(only_a - only_b)
    hits = sum(abs(2 * bin(m).count("1") - d) >= worst for m in range(2**d))
    return hits / 2**d


@pytest.mark.parametrize(
    "only_a,only_b", [(0, 0), (1, 0), (6, 0), (0, 6), (5, 2), (3, 3), (9, 4), (1, 11)]
)
def test_mcnemar_is_the_two_sided_sign_test(only_a, only_b):
    assert mcnemar_exact(only_a, only_b) == pytest.approx(_brute_force_p(only_a, only_b))
    assert mcnemar_exact(only_a, only_b) == mcnemar_exact(only_b, only_a)
    if only_b == 0 and only_a > 0:
        assert mcnemar_exact(only_a, 0) == pytest.approx(2.0 ** (1 - only_a))


def test_obstacles_keeps_one_count(tmp_path, capsys):
    # 12 scenes: seeds 0-5 have 1 obstacle, 6-11 have 2; a fails {1, 2, 7}, b fails {7, 8, 9, 10}
    count = lambda s: 1 if s < 6 else 2  # noqa: E731
    a = _eval(tmp_path / "a.json", range(12), {1, 2, 7}, count)
    b = _eval(tmp_path / "b.json", range(12), {7, 8, 9, 10}, count)
    two = main(["--policy", "a", a, "--policy", "b", b, "--obstacles", "2"])
    assert two["scenes"] == 6 and two["obstacles"] == 2
    assert two["failures"] == {"a": [7], "b": [7, 8, 9, 10]}
    assert (two["pairs"][0]["only_a"], two["pairs"][0]["only_b"]) == (0, 3)
    assert two["pairs"][0]["p_mcnemar"] == pytest.approx(0.25)
    assert "6 scenes with 2 obstacles" in capsys.readouterr().out
    everything = main(["--policy", "a", a, "--policy", "b", b])
    assert everything["scenes"] == 12 and everything["obstacles"] is None
    # rmpl.eval's files reuse the scene seeds for every count: without --obstacles, a hint
    reused = _eval(tmp_path / "r.json", [0, 1, 0, 1], set(), lambda s: 1)
    rows = json.loads(Path(reused).read_text())
    for r, k in zip(rows["per_trial"], (1, 1, 2, 2)):
        r["num_obstacles"] = k
    Path(reused).write_text(json.dumps(rows))
    with pytest.raises(SystemExit):
        main(["--policy", "a", reused, "--policy", "b", reused])
    assert "give --obstacles K" in capsys.readouterr().err
    assert (
        main(["--policy", "a", reused, "--policy", "b", reused, "--obstacles", "2"])["scenes"] == 2
    )
    bare = _eval(tmp_path / "bare.json", range(12), set())  # no num_obstacles
    for k, msg, other in ((3, "no trial with that count", b), (0, "at least 1", b),
                          (1, "without num_obstacles", bare)):  # fmt: skip
        with pytest.raises(SystemExit) as e:
            main(["--policy", "a", a, "--policy", "b", other, "--obstacles", str(k)])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: --obstacles=") and msg in err and "\n" not in err


def test_pooled_standard_errors_by_hand():
    # 4 scenes, a fails {0}, b fails {0, 1}: m = [1, 1/2, 0, 0], p = 3/8
    out = pooled({"a": {0}, "b": {0, 1}}, [0, 1, 2, 3])
    assert out["rate"] == pytest.approx(3 / 8) and out["trials"] == 8
    assert out["se_binomial"] == pytest.approx(math.sqrt(3 / 8 * 5 / 8 / 8))
    dev2 = (5 / 8) ** 2 + (1 / 8) ** 2 + 2 * (3 / 8) ** 2  # = 44 / 64
    assert out["se_scenes"] == pytest.approx(math.sqrt(dev2 / (4 * 3)))


def test_one_policy_and_identical_failures_keep_the_one_policy_se():
    scenes = list(range(20))
    one = pooled({"a": {1, 4, 9, 16}}, scenes)
    p = 4 / 20
    assert one["se_scenes"] == pytest.approx(math.sqrt(p * (1 - p) / 19))
    five = pooled({k: {1, 4, 9, 16} for k in "abcde"}, scenes)
    assert five["rate"] == pytest.approx(p) and five["se_scenes"] == pytest.approx(one["se_scenes"])
    assert five["se_binomial"] == pytest.approx(one["se_binomial"] / math.sqrt(5))


def test_clustered_se_matches_binomial_only_when_failures_are_independent():
    rng = np.random.default_rng(0)
    scenes = list(range(4000))
    indep = {str(i): {s for s in scenes if rng.random() < 0.1} for i in range(3)}
    out = pooled(indep, scenes)
    assert out["se_scenes"] == pytest.approx(out["se_binomial"], rel=0.1)
    hard = {s for s in scenes if rng.random() < 0.1}  # every policy fails the same hard scenes
    shared = pooled({str(i): hard for i in range(3)}, scenes)
    assert shared["se_scenes"] == pytest.approx(math.sqrt(3) * shared["se_binomial"], rel=0.05)


def test_field_and_reference_split_by_k(tmp_path, capsys):
    # 6 scenes; a fails {0, 1, 2}, b fails {0, 1}: k=2 on {0, 1}, k=1 on {2}, k=0 on {3, 4, 5}
    def ev(name, failed, miss):
        rows = [{"scene_seed": s, "outcome": "failure" if s in failed else "success",
                 "miss": miss(s)} for s in range(6)]  # fmt: skip
        (tmp_path / f"{name}.json").write_text(json.dumps({"per_trial": rows}))
        return str(tmp_path / f"{name}.json")

    a = ev("a", {0, 1, 2}, lambda s: 0.1 * s)
    b = ev("b", {0, 1}, lambda s: None if s == 5 else 0.3 * s)  # b has no value on scene 5
    ref = ev("ref", {1, 4}, lambda s: 0.0)
    out = main(["--policy", "a", a, "--policy", "b", b, "--field", "miss",
                "--reference", "truth", ref, "--json", str(tmp_path / "o.json")])  # fmt: skip
    by_k = out["by_count"]["field"]["by_k"]
    assert [g["scenes"] for g in by_k] == [3, 1, 2]
    assert by_k[2]["mean"] == pytest.approx((0.0 + 0.2) / 2)  # scene 0: 0, scene 1: (0.1+0.3)/2
    assert by_k[1]["mean"] == pytest.approx((0.2 + 0.6) / 2)
    assert by_k[0]["mean"] == pytest.approx(((0.3 + 0.9) / 2 + (0.4 + 1.2) / 2 + 0.5) / 3)
    assert out["by_count"]["reference"] == {"label": "truth", "failures": [1, 0, 1]}
    assert out["pooled"]["rate"] == pytest.approx(5 / 12)
    assert "truth fails" in capsys.readouterr().out
    saved = json.loads((tmp_path / "o.json").read_text())
    assert saved["by_count"]["reference"]["failures"] == [1, 0, 1]
    other = _eval(tmp_path / "other.json", range(1, 7), set())
    for argv, msg in (
        (["--field", "nope"], "--field=nope: no per-trial record has it"),
        (["--field", "outcome"], "--field=outcome: scene 3 has a non-numeric value"),
        (["--reference", "truth", other], "--reference truth: evaluated on other scenes"),
        (["--reference", "truth"], "--reference: give a label"),
    ):
        with pytest.raises(SystemExit) as e:
            main(["--policy", "a", a, "--policy", "b", b, *argv])
        assert e.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error:") and msg in err and "\n" not in err


def test_failed_failure_leaves_near_goal_stops_out(tmp_path):
    # a: near goal on 0, failure on 1; b: failure on 0 and 2
    def ev(name, outcome):
        rows = [{"scene_seed": s, "outcome": outcome.get(s, "success")} for s in range(5)]
        (tmp_path / f"{name}.json").write_text(json.dumps({"per_trial": rows}))
        return str(tmp_path / f"{name}.json")

    a = ev("a", {0: "near_goal", 1: "failure"})
    b = ev("b", {0: "failure", 2: "failure"})
    both = main(["--policy", "a", a, "--policy", "b", b])
    assert both["failures"] == {"a": [0, 1], "b": [0, 2]}
    assert both["pooled"]["rate"] == pytest.approx(4 / 10)
    strict = main(["--policy", "a", a, "--policy", "b", b, "--failed", "failure"])
    assert strict["failures"] == {"a": [1], "b": [0, 2]}
    assert strict["pooled"]["rate"] == pytest.approx(3 / 10)
    assert strict["by_count"]["observed"] == [2, 3, 0]
