"""rmpl.studies.failure_overlap: shared failures across policies against independence."""

import json
import subprocess
import sys

import pytest

from rmpl.studies.failure_overlap import count_histogram, main, pairwise


def _eval(path, seeds, failed):
    rows = [{"scene_seed": s, "outcome": "failure" if s in failed else "success"} for s in seeds]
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
    assert capsys.readouterr().out.splitlines()[5].split()[-1] == "-"
