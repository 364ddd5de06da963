"""rmpl.studies.readout_errors: quantile bins of per-trial readout errors against outcomes."""

import json
import subprocess
import sys

import numpy as np
import pytest

from rmpl.studies.readout_errors import binned, load_trials, main


def _eval_json(path, errors, outcomes, collided):
    trials = [
        {
            "outcome": o,
            "collided": c,
            "readout_obstacle_error": e,
            "readout_goal_error": 2 * e,
            "readout_obstacle_error_start": e / 2,
            "readout_goal_error_start": e,
        }  # fmt: skip
        for e, o, c in zip(errors, outcomes, collided)
    ]
    path.write_text(json.dumps({"trials": len(trials), "per_trial": trials}))
    return path


def test_bins_partition_the_trials_and_count_outcomes(tmp_path):
    rng = np.random.default_rng(0)
    err = rng.uniform(0.0, 0.1, 60)
    # failures only among the largest errors: the last tercile holds every collision
    big = err > np.quantile(err, 2 / 3)
    out = ["failure" if b and i % 2 else "success" for i, b in enumerate(big)]
    col = [o == "failure" for o in out]
    a = _eval_json(tmp_path / "a.json", err[:30], out[:30], col[:30])
    b = _eval_json(tmp_path / "b.json", err[30:], out[30:], col[30:])
    trials = load_trials([a, b])
    rows = binned(trials, "readout_obstacle_error", 3)
    assert sum(r["n"] for r in rows) == 60
    assert rows[0]["success"] == rows[1]["success"] == 1.0
    n_fail = sum(o == "failure" for o in out)
    assert rows[2]["collision"] == pytest.approx(n_fail / rows[2]["n"])
    assert rows[2]["success_se"] == pytest.approx(
        np.sqrt(rows[2]["success"] * (1 - rows[2]["success"]) / rows[2]["n"])
    )
    assert rows[0]["lo"] == pytest.approx(err.min()) and rows[2]["hi"] == pytest.approx(err.max())
    start = binned(trials, "readout_obstacle_error_start", 3)  # the same ranks, half the values
    assert [r["n"] for r in start] == [r["n"] for r in rows]
    assert start[2]["hi"] == pytest.approx(rows[2]["hi"] / 2)
    main([str(a), str(b), "--out", str(tmp_path / "fig.png")])
    assert (tmp_path / "fig.png").stat().st_size > 0 and (tmp_path / "fig.svg").exists()


def test_the_offsets_give_the_bias_and_rms_per_axis_by_outcome(tmp_path, capsys):
    from rmpl.studies.readout_errors import offset_stats

    path = _eval_json(tmp_path / "a.json", [0.01, 0.02, 0.05], ["success", "success", "failure"],
                      [False, False, True])  # fmt: skip
    d = json.loads(path.read_text())
    offsets = [[[0.0, 0.0, 0.01]], [[0.0, 0.0, -0.03]], [[0.05, 0.0, 0.0], [0.03, 0.0, 0.0]]]
    for t, o in zip(d["per_trial"], offsets):
        t["readout_obstacle_offset_start"] = o
    path.write_text(json.dumps(d))
    st = offset_stats(load_trials([path]))
    assert st["all"]["n"] == 4 and st["success"]["n"] == 2 and st["other"]["n"] == 2
    assert st["success"]["mean"] == pytest.approx([0.0, 0.0, -0.01])
    assert st["success"]["rms"] == pytest.approx([0.0, 0.0, np.sqrt((0.01**2 + 0.03**2) / 2)])
    assert st["other"]["mean"] == pytest.approx([0.04, 0.0, 0.0])
    assert st["all"]["mean"] == pytest.approx([0.02, 0.0, -0.005])
    # along a unit axis: depth is the projection, lateral the rest
    ax = np.array([0.6, 0.0, 0.8])
    dep = offset_stats(load_trials([path]), ax)["other"]
    assert dep["depth_mean"] == pytest.approx(0.6 * 0.04)
    assert dep["depth_rms"] == pytest.approx(0.6 * np.sqrt((0.05**2 + 0.03**2) / 2))
    assert dep["lateral_rms"] == pytest.approx(0.8 * np.sqrt((0.05**2 + 0.03**2) / 2))
    from rmpl.studies.readout_errors import add_offset_components

    trials = load_trials([path])
    keys = add_offset_components(trials, ax)
    assert keys[-1] == "readout_obstacle_offset_start_depth"
    assert trials[2]["readout_obstacle_offset_start_x"] == pytest.approx(0.04)  # two obstacles
    assert trials[2]["readout_obstacle_offset_start_depth"] == pytest.approx(0.6 * 0.04)
    z = binned(trials, "readout_obstacle_offset_start_z", 3)
    assert [r["n"] for r in z] == [1, 1, 1] and z[0]["success"] == 1.0  # the -3 cm one
    assert add_offset_components([{"outcome": "success"}], ax) == ()
    main([str(path), "--offsets-out", str(tmp_path / "off.png")])
    assert "start offset p_hat - p" in capsys.readouterr().out
    assert (tmp_path / "off.png").stat().st_size > 0 and (tmp_path / "off.svg").exists()
    bare = _eval_json(tmp_path / "b.json", [0.01], ["success"], [False])
    with pytest.raises(SystemExit) as e:
        main(
            [
                str(bare),
                "--out",
                str(tmp_path / "bins.png"),
                "--offsets-out",
                str(tmp_path / "none.png"),
            ]
        )
    assert e.value.code == 2 and not (tmp_path / "none.png").exists()
    assert not (tmp_path / "bins.png").exists()  # refused before any output
    assert offset_stats([{"outcome": "success"}]) == {}


def test_files_without_readout_errors_are_one_line_exit_2(tmp_path):
    p = tmp_path / "e.json"
    p.write_text(json.dumps({"per_trial": [{"outcome": "success", "readout_goal_error": None}]}))
    r = subprocess.run([sys.executable, "-m", "rmpl.studies.readout_errors", str(p)],
                       capture_output=True, text=True, timeout=120)  # fmt: skip
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "obs.readout" in r.stderr


def test_readout_fits_find_a_quadratic_map_the_linear_one_misses():
    """rmpl.studies.readout_fits on a target that is exactly quadratic in u: the quadratic ridge
    recovers it (held-out error ~0), the linear one cannot, and the MLP lies in between."""
    import torch

    from rmpl.studies.readout_fits import compare, quadratic

    g = torch.Generator().manual_seed(0)
    u = torch.randn(2000, 4, generator=g, dtype=torch.float64)
    assert quadratic(u).shape == (2000, 4 + 10)
    y = torch.stack([u[:, 0] * u[:, 1], u[:, 2] ** 2, u[:, 3]], 1) * 0.05
    held = torch.arange(2000) >= 1600
    res = compare(u, y, held, epochs=20)
    assert res["quadratic"][1] < 0.05  # cm: exact up to the ridge's shrinkage
    assert res["linear"][1] > 5.0
    assert res["quadratic"][1] < res["mlp"][1] < res["linear"][1]
