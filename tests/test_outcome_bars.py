"""rmpl.studies.outcome_bars: outcome shares per obstacle count, over seeds, as a figure."""

import json

import pytest

from rmpl.studies.outcome_bars import load_mode, main, shares, summary


def _trial(outcome, collided, n):
    return {"outcome": outcome, "collided": collided, "num_obstacles": n}


def _write(path, trials):
    path.write_text(json.dumps({"per_trial": trials}))
    return path


def test_shares_split_failures_by_collision_and_add_up_to_one():
    rows = [_trial("success", False, 1), _trial("failure", True, 1), _trial("failure", False, 1),
            _trial("near_goal", True, 1), _trial("success", False, 2)]  # fmt: skip
    s = shares(rows)
    assert s[1] == {"success": 0.25, "near_goal": 0.25, "failure_collision": 0.25,
                    "failure_other": 0.25}  # fmt: skip
    assert s[2]["success"] == 1.0 and sum(s[2].values()) == 1.0
    with pytest.raises(ValueError, match="unknown outcome"):
        shares([_trial("crashed", True, 1)])


def test_the_failure_std_is_over_seeds(tmp_path):
    a = _write(
        tmp_path / "a.json", [_trial("failure", True, 1)] + [_trial("success", False, 1)] * 3
    )
    b = _write(tmp_path / "b.json", [_trial("success", False, 1)] * 4)
    t = summary({"m": load_mode([a, b])})["m"]["1"]
    assert t["failure"] == pytest.approx(0.125) and t["failure_std"] == pytest.approx(0.125)
    assert t["files"] == 2 and t["success"] == pytest.approx(0.875)


def test_the_command_writes_the_figure_and_table(tmp_path, capsys):
    a = _write(tmp_path / "a.json", [_trial("success", False, n) for n in (1, 2, 3)])
    b = _write(tmp_path / "b.json", [_trial("failure", False, n) for n in (1, 2, 3)])
    table = main(["--mode", "readout", str(a), "--mode", "leaf", str(b), "--out",
                  str(tmp_path / "fig"), "--json", str(tmp_path / "t.json")])  # fmt: skip
    assert (tmp_path / "fig" / "outcomes.png").stat().st_size > 0
    assert (tmp_path / "fig" / "outcomes.svg").exists()
    assert table["leaf"]["2"]["failure_other"] == 1.0
    assert json.loads((tmp_path / "t.json").read_text()) == table
    assert "| readout | 1 |" in capsys.readouterr().out


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    a = _write(tmp_path / "a.json", [_trial("success", False, 1)])
    c = _write(tmp_path / "c.json", [_trial("success", False, 2)])
    for argv in (["--mode", "x", str(a), str(c)], ["--mode", "x", str(a), "--mode", "x", str(a)],
                 ["--mode", "x", str(tmp_path / "missing.json")], ["--mode", "x"]):  # fmt: skip
        with pytest.raises(SystemExit) as e:
            main([*argv, "--out", str(tmp_path / "f")])
        assert e.value.code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
