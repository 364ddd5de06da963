"""``python -m rmpl.report``: figures and table from a real two-seed smoke sweep; bad input -> 2.

The curve helpers are checked against their definitions (trailing window mean, exact linear
interpolation, no extrapolation); the report itself only on runs the real trainer produced.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rmpl import report

ROOT = Path(__file__).resolve().parent.parent
NAME = "rpl_single"
STATE = ("obs=state",)  # privileged state: a fast real run


def _run(args, timeout):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    return subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout, env=env
    )


# --------------------------------------------------------------------------- helpers
def test_running_mean_is_the_trailing_window_mean():
    rng = np.random.default_rng(0)
    y = rng.normal(size=57)
    y[[3, 30, 31]] = np.nan  # missing values are skipped, not counted
    w = 20
    got = report.running_mean(y, w)
    for k in range(len(y)):
        win = y[max(0, k - w + 1) : k + 1]
        assert got[k] == pytest.approx(np.nanmean(win), abs=1e-12)
    assert np.isnan(report.running_mean(np.array([np.nan, np.nan]), 3)).all()


def test_align_interpolates_exactly_and_never_extrapolates():
    # y = a x + b is reproduced exactly by linear interpolation at any grid point inside the range
    xs = [np.array([0.0, 10, 35, 100]), np.array([5.0, 20, 60])]
    ys = [2 * xs[0] + 1, -xs[1] + 3]
    grid, Y = report.align(xs, ys, n=41)
    assert grid[0] == 0 and grid[-1] == 100 and len(grid) == 41
    np.testing.assert_allclose(Y[0], 2 * grid + 1)
    inside = (grid >= 5) & (grid <= 60)
    np.testing.assert_allclose(Y[1][inside], -grid[inside] + 3)
    assert np.isnan(Y[1][~inside]).all()
    m, s, cnt = report.mean_std(Y)
    both = inside
    np.testing.assert_allclose(m[both], (Y[0][both] + Y[1][both]) / 2)
    np.testing.assert_allclose(s[both], np.abs(Y[0][both] - Y[1][both]) / 2)
    np.testing.assert_array_equal(cnt, np.where(inside, 2, 1))
    np.testing.assert_allclose(m[~inside], Y[0][~inside])


def test_first_reach_uses_the_seed_mean_curve():
    grid = np.array([100.0, 200, 300, 400])
    Y = np.array([[0.0, 0.5, 1.0, 1.0], [0.0, 0.0, 0.5, 1.0]])  # mean 0, .25, .75, 1
    assert report.first_reach(grid, Y, 0.75) == 300
    assert report.first_reach(grid, Y, 0.0) == 100
    assert report.first_reach(grid, Y, 1.01) is None
    # a step where a seed has no evaluation yet does not count (it would be one seed's value)
    Y[1, :2] = np.nan  # the mean where both have data: -, -, .75, 1
    assert report.first_reach(grid, Y, 0.5) == 300


def test_scene_agreement_counts_scenes_and_the_independent_law():
    def doc(fails, counts=None):
        return {"per_trial": [{"scene_seed": 10 + i, "num_obstacles": None if counts is None else counts[i],
                               "outcome": "failure" if f else "success"} for i, f in enumerate(fails)]}  # fmt: skip

    # two seeds, each failing half of 4 scenes, the same two: 2 scenes by both, 2 by neither
    seen, expect = report.scene_agreement([doc([1, 1, 0, 0]), doc([1, 1, 0, 0])])
    assert seen.tolist() == [2, 0, 2]
    np.testing.assert_allclose(expect, [1.0, 2.0, 1.0])  # 4 x (1/4, 1/2, 1/4)
    # disjoint failures: every scene failed by exactly one seed
    assert report.scene_agreement([doc([1, 1, 0, 0]), doc([0, 0, 1, 1])])[0].tolist() == [0, 4, 0]
    # unequal rates p = 1/4, 3/4: the Poisson-binomial law (3/16, 10/16, 3/16) x 4
    _, expect = report.scene_agreement([doc([1, 0, 0, 0]), doc([1, 1, 1, 0])])
    np.testing.assert_allclose(expect, [0.75, 2.5, 0.75])
    # only shared scenes count; the same seed with another obstacle count is another scene
    a, b = doc([1, 0], counts=[1, 1]), doc([1, 0], counts=[2, 2])
    assert report.scene_agreement([a, b]) is None
    assert report.scene_agreement([doc([1, 0])]) is None


def test_read_jsonl_keeps_the_last_record_and_skips_a_torn_line(tmp_path):
    # a resumed run re-logs episodes written after its last checkpoint; a live job may be mid-line
    p = tmp_path / "episodes.jsonl"
    p.write_text(
        '{"episode": 0, "v": 1}\n{"episode": 1, "v": 2}\n{"episode": 1, "v": 3}\n{"episode": 2, "v"'
    )
    assert [(r["episode"], r["v"]) for r in report.read_jsonl(p, "episode")] == [(0, 1), (1, 3)]


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kind", ["missing", "empty"])
def test_bad_dir_exits_2_with_one_line(tmp_path, capsys, kind):
    d = tmp_path / "nothing_here"
    if kind == "empty":
        (d / "seed=0").mkdir(parents=True)
        (d / "seed=0" / "config.yaml").write_text("name: x\n")
    with pytest.raises(SystemExit) as e:
        report.main([str(d)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(d) in err
    assert not (d / "report.md").exists()


def test_bad_dir_cli_exits_2(tmp_path):
    r = _run(["-m", "rmpl.report", str(tmp_path / "nope")], timeout=120)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "no such directory" in r.stderr


# --------------------------------------------------------------------------- a real sweep
@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("report") / "sweep"
    cmd = [
        "-m",
        "rmpl.train",
        f"experiment={NAME}",
        *STATE,
        "seed=0..1",
        "debug=smoke",
        f"hydra.sweep.dir={d}",
        "trainer.progress=false",
    ]
    r = _run(cmd, timeout=1800)
    assert r.returncode == 0, f"trainer failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    runs = sorted(p.parent for p in d.rglob("episodes.jsonl"))
    assert len(runs) == 2, runs
    return d, runs


@pytest.mark.slow
def test_report_on_a_real_two_seed_sweep(sweep):
    d, runs = sweep
    r = _run(["-m", "rmpl.report", str(d)], timeout=300)
    assert r.returncode == 0, r.stderr
    for stem in report.FIGURES:
        png, svg = d / f"{stem}.png", d / f"{stem}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
        assert "<svg" in svg.read_text()[:2000], svg
    md = (d / "report.md").read_text()
    label = f"RPL ({NAME})"
    # the table is printed and written; its numbers are the logged ones
    for text in (md, r.stdout):
        assert f"| | {label} |" in text
        assert "2 (2 finished, 0 partial; seeds 0,1)" in text
    last = [json.loads((rd / "evals.jsonl").read_text().splitlines()[-1]) for rd in runs]
    succ = [e["success_rate"] for e in last]
    assert f"| final eval success | {np.mean(succ):.2f} ± {np.std(succ):.2f} (n=2) |" in md
    coll = [e["collision_rate"] for e in last]
    assert f"| final eval collision | {np.mean(coll):.2f} ± {np.std(coll):.2f} (n=2) |" in md
    steps = {
        json.loads((rd / "episodes.jsonl").read_text().splitlines()[-1])["step"] for rd in runs
    }
    assert f"| env steps | {'-'.join(str(s) for s in sorted(steps))} |" in md
    assert f"- **{label}**: " in md  # failure-mode text
    # where the time went: each run's checkpointed phase clock (rmpl.timing)
    mins = [
        json.loads((rd / "finished").read_text())["timing"]["total"]["wall_s"] / 60 for rd in runs
    ]
    assert f"| wall-clock per seed, min | {np.mean(mins):.2f} ± {np.std(mins):.2f} (n=2) |" in md
    assert "| wall ms per env step, update |" in md
    for stem in report.FIGURES:
        assert f"]({stem}.png)" in md


@pytest.mark.slow
def test_report_marks_a_run_without_finished_as_partial(sweep, tmp_path):
    # copy one real run and drop its `finished` marker: a job still running
    import shutil

    d, runs = sweep
    dst = tmp_path / "live" / "seed=1"
    shutil.copytree(
        runs[1], dst, ignore=shutil.ignore_patterns("replay*", "*.pt", "recordings", "logs")
    )
    (dst / "finished").unlink()
    res = report.make_report([runs[0], tmp_path / "live"], out_dir=tmp_path / "out")
    assert "2 (1 finished, 1 partial; seeds 0,1)" in res["table"]
    assert all(p.exists() for p in res["files"])


def test_variant_of_strips_only_the_seed():
    v = report.variant_of
    assert v(Path("sweeps/study/ramp_s2")) == "ramp"
    assert v(Path("sweeps/study/rpl_multi_ramp_s10")) == "rpl_multi_ramp"
    assert v(Path("sweeps/x/rmp.action_scale=2,seed=3")) == "rmp.action_scale=2"
    assert v(Path("sweeps/x/seed=0")) == "default"
    assert v(Path("sweeps/study/paper")) == "paper"


def test_group_by_dir_separates_variants_of_one_experiment(sweep, tmp_path):
    import shutil

    _, runs = sweep  # the two seeds of one experiment
    for i, r in enumerate(runs):
        shutil.copytree(r, tmp_path / f"a_s{i}")
    shutil.copytree(runs[0], tmp_path / "b_s0")
    found = report.find_runs([tmp_path])
    assert len(report.group_runs(found)) == 1  # one experiment name
    groups = report.group_runs(found, by="dir")
    assert [(g.name, len(g.runs)) for g in groups] == [("a", 2), ("b", 1)]
    with pytest.raises(report.ReportError, match="group-by"):
        report.group_runs(found, by="seed")


def test_clip_run_compares_runs_at_one_budget(sweep, tmp_path):
    _, runs = sweep
    run = report.load_run(runs[0])
    steps = sorted({int(r["step"]) for r in run.episodes})
    assert len(steps) >= 3 and run.finished is not None
    cut = steps[len(steps) // 2]
    clipped = report.clip_run(run, cut)
    assert clipped.episodes and all(int(r["step"]) <= cut for r in clipped.episodes)
    assert len(clipped.episodes) == sum(int(r["step"]) <= cut for r in run.episodes)
    assert all(int(r["step"]) <= cut for r in clipped.evals)
    assert clipped.finished is None  # something was dropped: partial
    whole = report.clip_run(run, 10**9)
    assert whole.episodes == run.episodes and whole.finished == run.finished
    assert report.clip_run(run, None) is run
    with pytest.raises(report.ReportError, match="max-step"):
        report.clip_run(run, 0)
    res = report.make_report([runs[0]], tmp_path / "r", max_step=cut)
    assert f"Clipped at {cut} env steps" in (tmp_path / "r" / "report.md").read_text()
    assert res["files"]


def test_report_reads_the_canonical_heldout_copies_only(sweep, tmp_path):
    """Rows from ``eval_NAME.json`` beside each run (a real ``rmpl.eval`` result here, with a
    short trial count); tagged diagnostic copies (``eval_NAME,...json``) are left out."""
    import shutil

    from hydra import compose, initialize_config_dir

    from rmpl.eval import run_eval

    _, runs = sweep
    dst = [tmp_path / f"v_s{i}" for i in range(2)]
    for r, d in zip(runs, dst):
        shutil.copytree(r, d, ignore=shutil.ignore_patterns("eval_*.json"))
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(
            "config",
            overrides=[
                f"experiment={NAME}",
                *STATE,
                "debug=smoke",
                "eval.trials=2",
                f"run={dst[0]}",
            ],
        )
    res = run_eval(cfg, tmp_path / "e")
    (tagged,) = dst[0].glob(f"eval_{NAME},*.json")  # debug=smoke, eval.trials=2: a tagged copy
    before = report.markdown_table(*_summaries(dst))
    assert "held-out" not in before  # only a tagged copy so far
    shutil.copy(tagged, dst[0] / f"eval_{NAME}.json")  # as if run with the default settings
    table = report.markdown_table(*_summaries(dst))
    s = res["success_rate"]
    row = f"| held-out `{NAME}` (2 trials, 1 seed) success | {s:.2f} ± 0.00 (n=1) |"
    assert row in table


def _summaries(dirs):
    groups = report.group_runs(report.find_runs(dirs), by="dir")
    return groups, {g.name: report.group_summary(g) for g in groups}


DIAGNOSTICS = (
    "return", "r_collide", "r_goal", "r_dist", "r_ctrl", "q_start", "action_abs",
    "action_saturated", "final_dist", "start_goal_dist", "obstacle_offset", "length",
    "joint_limit_margin",
)  # fmt: skip


def test_every_diagnostic_of_a_real_run_is_logged_and_finite(sweep):
    """Each training episode of a real (smoke) run carries every diagnostic the report reads:
    reward terms, Q(s0, a0) next to the realised return, action magnitude and saturation, the
    colliding link, final distance and scene difficulty; the logger wrote their curves."""
    d, runs = sweep
    for rd in runs:
        eps = [json.loads(x) for x in (rd / "episodes.jsonl").read_text().splitlines()]
        assert eps
        for e in eps:
            for k in DIAGNOSTICS:
                assert e[k] is not None and np.isfinite(e[k]), (rd.name, k, e[k])
            assert 0.0 <= e["action_saturated"] <= 1.0
            assert isinstance(e["collision_body"], str)
            assert (e["collision_body"] != "") == e["collided"]
            assert e["outcome"] in ("success", "near_goal", "failure")
        scalars = rd / "logs" / "scalars"
        for k in ("return", "r_collide", "r_goal", "r_dist", "r_ctrl", "action_saturated"):
            assert (scalars / "episode" / f"{k}.csv").read_text().strip(), k
        for k in ("loss_qvalue", "td_error"):
            assert (scalars / "loss" / f"{k}.csv").read_text().strip(), k
    g = report.group_runs(report.find_runs([d]))[0]
    text = report.failure_modes(g, 0.07)
    assert isinstance(text, str) and text


# --------------------------------------------------------------------------- wall-clock, compute
def test_wall_clock_sums_each_phases_last_record_at_or_before_each_step(tmp_path):
    perf = tmp_path / "logs" / "scalars" / "perf"
    perf.mkdir(parents=True)
    (perf / "time_update_s.csv").write_text("10,1.0\n20,3.0\n30,6.0\n")
    (perf / "time_eval_s.csv").write_text("20,5.0\n")  # first logged after the first evaluation
    (perf / "env_steps_per_s.csv").write_text("10,99.0\n")  # not a phase
    steps, wall = report.runs.wall_clock(tmp_path)
    assert steps.tolist() == [10, 20, 30] and wall.tolist() == [1.0, 8.0, 11.0]
    assert report.runs.wall_clock(tmp_path / "none")[0].size == 0


def test_pretraining_counts_each_model_once_with_its_recorded_clock(tmp_path):
    """The pretraining part of a row's compute line: each model its runs' pretrained.json name,
    once however many runs share it, with the wall-clock its archived metrics.json records;
    what is not recorded says so."""
    from rmpl.archive import archive_pretrained
    from rmpl.report.results import pretraining

    outputs, data = tmp_path / "outputs", tmp_path / "data"
    vae, cnn = outputs / "vae" / "vae_a", outputs / "perception" / "set_cnn_b"
    for d, m in ((vae, {"collect_s": 360.0, "train_s": 540.0}), (cnn, {"goal_rms_cm": 2.0})):
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps(m))
    runs = []
    for i in range(2):
        r = data / "runs" / "rpl_single" / f"seed={i}"
        r.mkdir(parents=True)
        (r / "config.yaml").write_text("obs:\n  kind: vision\n")
        names = archive_pretrained(r, {"vae": vae, "perception": cnn, "x": tmp_path / "elsewhere"},
                                   data=data, outputs=outputs)  # fmt: skip
        assert names == {"perception": "perception/set_cnn_b", "vae": "vae/vae_a"}
        runs.append(r)
    assert (data / "pretrain" / "vae" / "vae_a" / "metrics.json").is_file()
    line = pretraining(runs, data)
    assert line == ("pretraining, once for these runs: VAE vae_a 0.25 h wall-clock (collection "
                    "6 min, fit 9 min), set CNN set_cnn_b (time not recorded)")  # fmt: skip
    old = data / "runs" / "rpl_single" / "seed=2"  # archived before its models were named
    old.mkdir()
    (old / "config.yaml").write_text("obs:\n  kind: vision\n")
    assert pretraining([*runs, old], data).endswith(", 1 image run(s): models not recorded")
    state = data / "runs" / "rpl_single" / "obs=state"
    state.mkdir()
    (state / "config.yaml").write_text("obs:\n  kind: state\n")
    assert pretraining([state], data) is None


def test_archived_pretraining_keeps_the_first_clocked_record_and_fills_an_unclocked_one(tmp_path):
    """A model pretrained again (its name is its settings) keeps its first record with both
    clocks; a record without them is replaced by one with them; a fit whose data's collection
    went unrecorded says so on the compute line."""
    from rmpl.archive import archive_pretrained
    from rmpl.report.results import pretraining

    outputs, data = tmp_path / "outputs", tmp_path / "data"
    vae, cnn = outputs / "vae" / "vae_a", outputs / "perception" / "set_cnn_b"
    kept_vae = data / "pretrain" / "vae" / "vae_a" / "metrics.json"
    kept_cnn = data / "pretrain" / "perception" / "set_cnn_b" / "metrics.json"
    for f, m in ((kept_vae, {"collect_s": 360.0, "train_s": 540.0}), (kept_cnn, {"goal": 2.0})):
        f.parent.mkdir(parents=True)
        f.write_text(json.dumps(m))
    for d, m in ((vae, {"collect_s": 0.01, "train_s": 900.0}),
                 (cnn, {"collect_s": None, "train_s": 120.0})):  # fmt: skip
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps(m))
    r = data / "runs" / "rpl_single" / "seed=0"
    r.mkdir(parents=True)
    archive_pretrained(r, {"vae": vae, "perception": cnn}, data=data, outputs=outputs)
    assert json.loads(kept_vae.read_text()) == {"collect_s": 360.0, "train_s": 540.0}
    assert json.loads(kept_cnn.read_text()) == {"collect_s": None, "train_s": 120.0}
    assert pretraining([r], data) == (
        "pretraining, once for these runs: VAE vae_a 0.25 h wall-clock (collection 6 min, fit "
        "9 min), set CNN set_cnn_b fit 2 min (its data's collection not recorded)"
    )


@pytest.mark.slow
def test_results_page_states_each_rows_compute_and_draws_as_learning_curves(sweep, tmp_path):
    """A's recommended-RPL row filled from the real runs' checkpoints: its compute line is the sum
    of the runs' `finished` clocks on this CPU, and the row gets A's learning-curve figure."""
    import shutil

    from rmpl.report import results
    from rmpl.timing import host

    _, runs = sweep
    cpu = wall = 0.0
    for i, rd in enumerate(runs):
        dst = tmp_path / "runs" / "rpl_single" / f"seed={i}"  # as docs/data/ keeps it
        shutil.copytree(rd, dst)
        label = f"learned seed={i}"
        doc = {"per_checkpoint": [{"label": label, "checkpoint": str(dst / "checkpoint.pt")}],
               "per_trial": [{"scene_seed": 9_000_000 + k, "outcome": "success", "group": label,
                              "collided": False} for k in range(3)]}  # fmt: skip
        (dst / "eval_rpl_single,eval.scenes=test,eval.trials=100.json").write_text(json.dumps(doc))
        fin = json.loads((rd / "finished").read_text())
        assert fin["host"]["cpu"] == host()["cpu"] and fin["host"]["threads"] == 1
        cpu += fin["timing"]["total"]["cpu_s"]
        wall += fin["timing"]["total"]["wall_s"]
        steps, w = report.runs.wall_clock(dst)  # what the figure's wall-clock axis reads
        assert (
            len(steps) and np.all(np.diff(w) >= 0) and 0 < w[-1] <= fin["timing"]["total"]["wall_s"]
        )
    text = results.render(tmp_path, img=tmp_path / "img")
    line = next(x for x in text.splitlines() if x.startswith("- recommended, RPL: "))
    assert (
        f"2 run(s): {cpu / 3600:.1f} core-hours of CPU time, {wall / 3600:.1f} h wall-clock" in line
    )
    assert host()["cpu"] in line and "not recorded" not in line
    png = tmp_path / "img" / "results_A_curves.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "](img/results_A_curves.png)" in text


@pytest.mark.slow
def test_the_files_git_tracks_of_a_run_rebuild_the_results_page(sweep, tmp_path):
    """What a test-scene evaluation keeps in docs/data/ (rmpl/archive.py) is what git tracks, it
    leaves the heavy files out, and the page built from it is the page built from whole runs;
    the runs themselves (sweeps/) are ignored."""
    import shutil
    import subprocess

    from rmpl.archive import archive_eval, archive_run
    from rmpl.report import results

    _, runs = sweep
    work, whole = tmp_path / "work", tmp_path / "whole"  # a checkout; docs/data with whole runs
    for i, rd in enumerate(runs):
        dst = work / "sweeps" / "rpl_single" / f"seed={i}"
        shutil.copytree(rd, dst)
        label = f"learned seed={i}"
        doc = {"per_checkpoint": [{"label": label, "checkpoint": str(dst / "checkpoint.pt")}],
               "per_trial": [{"scene_seed": 9_000_000 + k, "outcome": ("success", "failure")[k % 2],
                              "group": label, "collided": k % 2 == 1} for k in range(4)]}  # fmt: skip
        (dst / "eval_rpl_single,eval.scenes=test,eval.trials=100.json").write_text(json.dumps(doc))
        shutil.copytree(dst, whole / "runs" / "rpl_single" / f"seed={i}")
    floor = work / "outputs/eval/rpl_single/eval.scenes=test,eval.trials=100,policy=zero"
    floor.mkdir(parents=True)
    (floor / "eval.json").write_text(
        json.dumps({"per_trial": [{"scene_seed": 9_000_000, "outcome": "failure"}]})
    )
    shutil.copytree(floor, whole / "eval" / "rpl_single" / floor.name)
    data = work / "docs" / "data"
    for d in sorted((work / "sweeps" / "rpl_single").iterdir()):
        assert archive_run(d, data, work / "sweeps") == data / "runs" / "rpl_single" / d.name
    assert archive_eval(floor, data, work / "outputs" / "eval") is not None
    assert archive_run(work / "elsewhere", data, work / "sweeps") is None  # outside sweeps/

    def ignored(paths):
        out = subprocess.run(
            ["git", "check-ignore", "--no-index", "--stdin"],
            input="\n".join(paths), cwd=ROOT, capture_output=True, text=True,
        ).stdout  # fmt: skip
        return set(out.split("\n")) - {""}

    kept = sorted(str(f.relative_to(work)) for f in data.rglob("*") if f.is_file())
    names = {Path(r).name for r in kept}
    assert {"finished", "episodes.jsonl", "evals.jsonl", "config.yaml", "eval.json"} <= names
    assert any("/logs/scalars/perf/time_" in r for r in kept)
    assert not any(n.endswith((".pt", ".rrd", ".memmap")) or "replay" in n for n in names), names
    assert not ignored(kept)  # git tracks all of docs/data ...
    raw = sorted(str(f.relative_to(work)) for f in (work / "sweeps").rglob("*") if f.is_file())
    assert any("/replay" in r for r in raw) and ignored(raw) == set(raw)  # ... and no run file
    page = results.render(whole, img=tmp_path / "img_whole")
    assert "- recommended, RPL: 2 run(s)" in page and "core-hours" in page
    assert results.render(data, img=tmp_path / "img_kept") == page


def test_group_by_dir_labels_keep_the_overrides_that_differ(sweep, tmp_path):
    import shutil

    _, runs = sweep
    for name in (
        "obs=state,recipe=paper,seed=0",
        "obs=state,recipe=reward,seed=0",
        "obs=state,seed=0",
    ):
        shutil.copytree(runs[0], tmp_path / name)
    groups = report.group_runs(report.find_runs([tmp_path]), by="dir")
    labels = {g.name: g.label for g in groups}
    assert labels == {"obs=state": "RPL (obs=state)", "obs=state,recipe=paper": "RPL (recipe=paper)",
                      "obs=state,recipe=reward": "RPL (recipe=reward)"}  # fmt: skip


def test_the_seeds_kth_evaluations_share_one_step_of_the_curve():
    from rmpl.report.runs import snap_steps

    # evaluations every 10k steps land at the first episode end past each multiple: a few hundred
    # steps apart between seeds; the curve has one point per evaluation, with every seed in it
    a, b = np.array([10010.0, 20100, 30383]), np.array([10200.0, 20020, 30020])
    sa, sb = snap_steps([a, b])
    np.testing.assert_array_equal(sa, [10010, 20020, 30020])
    np.testing.assert_array_equal(sb, [10010, 20020, 30020])
    grid, Y = report.align([sa, sb], [np.array([0.0, 0.5, 0.55]), np.array([0.0, 0.1, 0.15])],
                           grid=np.unique(np.concatenate([sa, sb])))  # fmt: skip
    m, _, cnt = report.mean_std(Y)
    np.testing.assert_array_equal(cnt, [2, 2, 2])
    np.testing.assert_allclose(m, [0.0, 0.3, 0.35])
    # a run that stopped early keeps its own range: its missing evaluations stay missing
    sa, sc = snap_steps([a, np.array([10100.0])])
    np.testing.assert_array_equal(sc, [10010])
    # steps one evaluation apart are never merged
    np.testing.assert_array_equal(snap_steps([a])[0], a)
