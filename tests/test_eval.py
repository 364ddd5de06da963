"""rmpl.eval end to end on a short real training run."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from smoke import compose_cfg, tiny_run

from rmpl.errors import UsageError
from rmpl.eval import grid_cell, run_eval, settings_tag
from rmpl.train import train

ROOT = Path(__file__).resolve().parent.parent
TRAIN = tiny_run(120, horizon=30, checkpoint_every=None)


def _cfg(*extra, experiment="rpl_single"):
    """A training config: the paper's recipe on privileged state (fast, no teacher)."""
    return compose_cfg(*extra, experiment=experiment)


def _ecfg(*extra, experiment="rpl_single"):
    """An evaluation config: the experiment's own settings (its default recipe, perception and
    obs) plus ``extra``; what a run is evaluated with comes from the run."""
    return compose_cfg(*extra, experiment=experiment, recipe="teacher", obs="vision")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    train(_cfg(*TRAIN), d)
    return d


def test_eval_of_a_trained_run_writes_a_consistent_eval_json(trained, tmp_path):
    cfg = _ecfg("debug=smoke", "eval.trials=3", "env.horizon=30", f"run={trained}")
    res = run_eval(cfg, tmp_path / "a")
    data = json.loads((tmp_path / "a" / "eval.json").read_text())
    assert data["trials"] == 3 == len(data["per_trial"])
    n = {
        k: sum(t["outcome"] == k for t in data["per_trial"])
        for k in ("success", "near_goal", "failure")
    }
    assert sum(n.values()) == 3
    assert data["success_rate"] == pytest.approx(n["success"] / 3)
    lo, hi = data["success_ci95"]  # one checkpoint: the Wilson interval of its trials
    assert 0 <= lo <= data["success_rate"] <= hi <= 1 and hi - lo > 0.3
    assert data["failure_rate"] == pytest.approx(n["failure"] / 3)
    for t in data["per_trial"]:
        for k in ("outcome", "collided", "final_dist", "min_clearance", "joint_limit_margin"):
            assert k in t
    # the copy beside the checkpoint, named by the settings that differ from the experiment's
    tag = settings_tag(cfg)
    assert tag == "env.horizon=30,eval.trials=3"
    copy = json.loads((trained / f"eval_{cfg.name},{tag}.json").read_text())
    assert copy["per_trial"] == data["per_trial"] and copy["settings"] == data["settings"] == tag
    # same checkpoint, same seeds: the same numbers
    res2 = run_eval(cfg, tmp_path / "b")
    strip = lambda r: [{k: v for k, v in t.items() if k != "recording"} for t in r["per_trial"]]  # noqa: E731
    assert strip(res) == strip(res2)


def test_floors_and_obstacle_counts(tmp_path):
    cfg = _ecfg(
        "debug=smoke",
        "eval.trials=2",
        "env.horizon=30",
        "policy=zero",
        "eval.obstacle_counts=[0,2]",
    )
    res = run_eval(cfg, tmp_path)
    assert set(res["by_count"]) == {"0", "2"} and res["trials"] == 4
    assert res["per_checkpoint"][1]["num_obstacles"] == 2
    # one policy: "across seeds" is over checkpoints, not over the obstacle counts
    for k, v in res["across_seeds"].items():  # (with 0 and 2 obstacles the collisions differ)
        assert v == {"mean": pytest.approx(res[k]), "std": 0.0}, k


def test_missing_or_truncated_checkpoint_is_a_clear_error(trained, tmp_path):
    with pytest.raises(UsageError, match="does not exist"):
        run_eval(_ecfg("checkpoint=/nonexistent/ckpt.pt"), tmp_path)
    bad = tmp_path / "trunc.pt"
    bad.write_bytes((trained / "checkpoint.pt").read_bytes()[:1000])
    with pytest.raises(UsageError, match="corrupt or truncated"):
        run_eval(_ecfg(f"checkpoint={bad}"), tmp_path)


def test_privileged_diagnostics_need_a_perception_and_a_known_value(trained, tmp_path):
    small = ("debug=smoke", "eval.trials=1", "env.horizon=30", f"run={trained}")
    with pytest.raises(UsageError, match="eval.privileged=positions needs policies trained with"):
        run_eval(_ecfg(*small, "eval.privileged=positions"), tmp_path / "a")
    with pytest.raises(
        UsageError, match="eval.privileged='pixels'; allowed: none, positions, leaf"
    ):
        run_eval(_ecfg(*small, "eval.privileged=pixels"), tmp_path / "b")
    with pytest.raises(UsageError, match="eval.collision_leaf=perceived needs policies trained"):
        run_eval(_ecfg(*small, "eval.collision_leaf=perceived"), tmp_path / "c")
    with pytest.raises(UsageError, match="the tree has one collision leaf"):
        run_eval(_ecfg(*small, "eval.privileged=leaf", "eval.collision_leaf=perceived"), tmp_path)
    assert not any((tmp_path / d).exists() for d in "abc")


def test_a_run_from_before_the_change_is_loaded_or_refused_in_one_line(trained, tmp_path):
    """A stored config without obs.deploy (or with a retired setting at its off value) loads as
    it was; one trained with a setting this version no longer has, or an unknown one, is
    refused with one line naming it."""
    import torch

    from rmpl.checkpoint import load_checkpoint

    small = ("debug=smoke", "eval.trials=1", "env.horizon=30")

    def copy(name, **obs):
        d = tmp_path / name
        shutil.copytree(trained, d, ignore=shutil.ignore_patterns("eval_*.json"))
        state = load_checkpoint(d / "checkpoint.pt")
        state["config"]["obs"].pop("deploy", None)
        state["config"]["obs"].update(obs)
        torch.save(state, d / "checkpoint.pt")
        return d

    ok = run_eval(_ecfg(*small, f"run={copy('old', obstacle_noise=0.0)}"), tmp_path / "e_old")
    assert ok["trials"] == 1 and "deploy" not in ok  # a state run has no deployment
    for name, obs, msg in (
        ("noisy", {"obstacle_noise": 0.05}, "trained with obs.obstacle_noise, which this version"),
        ("future", {"foo": 1}, "obs.foo is not a setting; known:"),
        ("bad", {"obstacle_padding": "mean"}, "obs.obstacle_padding='mean'; allowed: zeros"),
    ):
        d = copy(name, **obs)
        with pytest.raises(UsageError, match=re.escape(msg)) as e:
            run_eval(_ecfg(*small, f"run={d}"), tmp_path / f"e_{name}")
        err = str(e.value)
        assert err.startswith(f"checkpoint={d / 'checkpoint.pt'}: ") and "\n" not in err


def test_no_run_names_the_training_command(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.eval", "experiment=generalize_unseen", f"hydra.run.dir={tmp_path}/e"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2
    assert "python -m rmpl.train experiment=rpl_seen_shapes seed=0..4" in p.stdout + p.stderr


def test_runs_checked_out_with_results_only_are_not_evaluated(tmp_path):
    """A finished run holding results only (its checkpoint.pt deleted) is skipped,
    and when no other run is there the one error line says so."""
    run = tmp_path / "sweeps" / "rpl_seen_shapes" / "seed=0"
    run.mkdir(parents=True)
    (run / "finished").write_text("{}")
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.eval", "experiment=generalize_unseen", f"hydra.run.dir={tmp_path}/e"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2, p.stdout + p.stderr
    err = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and "1 hold results only, no checkpoint.pt" in err[0], err
    assert "Traceback" not in p.stderr


def test_a_test_scene_evaluation_keeps_its_results_in_docs_data(trained, tmp_path, monkeypatch):
    """eval.scenes=test copies the run's result files (never its checkpoint) to docs/data/runs/,
    a floor's eval.json to docs/data/eval/; validation, eval.archive=false and smoke keep none."""
    run = tmp_path / "sweeps" / "rpl_single" / "seed=0"
    shutil.copytree(trained, run, ignore=shutil.ignore_patterns("eval_*.json"))
    monkeypatch.chdir(tmp_path)
    data = tmp_path / "docs" / "data"
    small = ("eval.trials=2", "env.horizon=20")
    run_eval(_ecfg(*small, "run='sweeps/rpl_single/seed=0'"), Path("outputs/eval/v"))
    run_eval(_ecfg(*small, "debug=smoke", "eval.scenes=test", "run='sweeps/rpl_single/seed=0'"),
             Path("outputs/eval/s"))  # fmt: skip
    run_eval(_ecfg(*small, "eval.scenes=test", "eval.archive=false", "policy=zero"),
             Path("outputs/eval/n"))  # fmt: skip
    assert not data.exists()
    cfg = _ecfg(*small, "eval.scenes=test", "run='sweeps/rpl_single/seed=0'")
    assert settings_tag(cfg) == "env.horizon=20,eval.scenes=test,eval.trials=2"  # no archive
    run_eval(cfg, Path("outputs/eval/t"))
    kept = data / "runs" / "rpl_single" / "seed=0"
    names = sorted(str(f.relative_to(kept)) for f in kept.rglob("*") if f.is_file())
    copies = [n for n in names if n.startswith("eval_")]
    assert len(copies) == 2, names  # validation; test (smoke ran the same settings: replaced)
    for n in ("config.yaml", "finished", "episodes.jsonl", "evals.jsonl", *copies):
        assert (kept / n).read_bytes() == (run / n).read_bytes(), n
    assert not any(n.endswith((".pt", ".rrd")) or "replay" in n for n in names), names
    run_eval(_ecfg(*small, "eval.scenes=test", "policy=zero"), Path("outputs/eval/z"))
    z = data / "eval" / "z" / "eval.json"
    assert z.read_text() == Path("outputs/eval/z/eval.json").read_text()
    assert sorted(p.name for p in (data / "eval").iterdir()) == ["z"]


def test_grid_cell_drops_only_the_seed():
    assert (
        grid_cell(Path("sweeps/x/rmp.action_scale=2,seed=3/checkpoint.pt")) == "rmp.action_scale=2"
    )
    assert grid_cell(Path("sweeps/x/seed=0/checkpoint.pt")) == "default"
    assert grid_cell(Path("sweeps/x/obs=state,seed=1,trainer.utd=2/checkpoint.pt")) == (
        "obs=state,trainer.utd=2"
    )


def test_sweep_cells_are_aggregated_separately(trained, tmp_path, monkeypatch):
    # a sweep of two cells: the default (seeds 0, 1) and action_scale=2 (seed 0)
    root = tmp_path / "sweeps" / "rpl_single"
    for name in ("seed=0", "seed=1", "rmp.action_scale=2,seed=0"):
        shutil.copytree(trained, root / name)
    monkeypatch.chdir(tmp_path)
    res = run_eval(_ecfg("debug=smoke", "eval.trials=2", "env.horizon=30"), tmp_path / "e")
    assert res["trials"] == 6
    cells = res["by_cell"]
    assert set(cells) == {"default", "rmp.action_scale=2"}
    assert cells["default"]["runs"] == 2 and cells["default"]["trials"] == 4
    assert cells["rmp.action_scale=2"]["runs"] == 1 and cells["rmp.action_scale=2"]["trials"] == 2
    assert {g["cell"] for g in res["per_checkpoint"]} == set(cells)


def test_a_diagnostic_evaluation_keeps_the_canonical_copy(trained, tmp_path):
    """The copy beside the checkpoint is ``eval_NAME.json`` only for the experiment's own
    evaluation settings; any other setting gets a file of its own."""
    plain = _ecfg(f"run={trained}")
    assert settings_tag(plain) == ""
    assert settings_tag(_ecfg("eval.trials=50", f"run={trained}")) == ""  # the default, typed
    canonical = trained / f"eval_{plain.name}.json"
    canonical.write_text('{"sentinel": 1}')
    leaf = _ecfg("eval.trials=2", "eval.privileged=leaf", "env.horizon=20", f"run={trained}")
    run_eval(leaf, tmp_path / "n")
    assert canonical.read_text() == '{"sentinel": 1}'
    diag = trained / f"eval_{plain.name},env.horizon=20,eval.privileged=leaf,eval.trials=2.json"
    assert json.loads(diag.read_text())["privileged"] == "leaf"
    # another checkpoint of the run (best.pt), even at the experiment's own settings, never
    # replaces the final checkpoint's canonical copy
    other = trained / "other.pt"
    shutil.copy(trained / "checkpoint.pt", other)
    res = run_eval(_ecfg("eval.trials=2", "env.horizon=20", f"checkpoint={other}"), tmp_path / "o")
    assert canonical.read_text() == '{"sentinel": 1}'
    mine = trained / f"eval_{plain.name},env.horizon=20,eval.trials=2,checkpoint=other.json"
    assert json.loads(mine.read_text())["per_trial"] == res["per_trial"]
    other.unlink()
    mine.unlink()


def test_a_privileged_diagnostic_is_tagged_even_when_its_experiment_sets_it(monkeypatch):
    import rmpl.eval as ev

    cfg = _ecfg("eval.privileged=leaf")
    monkeypatch.setattr(ev, "_experiment_defaults", lambda name: cfg)  # the experiment's own
    assert ev.settings_tag(cfg) == "eval.privileged=leaf"
    assert ev.settings_tag(_ecfg()) != ""  # (against the same defaults: it differs there too)


def test_eval_output_directories_name_the_run(tmp_path, monkeypatch):
    from rmpl.config import job_dirname

    monkeypatch.chdir(tmp_path)
    (tmp_path / "sweeps" / "a" / "s0").mkdir(parents=True)
    assert job_dirname("eval.trials=50", "sweeps/a/s0") == "eval.trials=50,run=sweeps+a+s0"
    assert job_dirname("", None, "sweeps/a/s0/best.pt") == "checkpoint=sweeps+a+s0+best.pt"
    assert job_dirname("x=1") == "x=1"
    assert job_dirname("x=1", None, None, "sweeps/a/seed=0") == "x=1,extend_from=sweeps+a+seed=0"
    assert job_dirname("", "/elsewhere/deep/p/q/r") == "run=p+q+r"


def test_cli_evaluates_a_run_whose_path_has_commas_and_equals(trained, tmp_path):
    """rmpl names run directories KEY=VALUE,KEY=VALUE; such a path works as ``run=`` unquoted."""
    run = tmp_path / "train" / "debug=smoke,seed=0"
    shutil.copytree(trained, run, ignore=shutil.ignore_patterns("eval_*.json"))
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.eval", "experiment=rpl_single", f"run={run}",
         "debug=smoke", "eval.trials=1", "env.horizon=20", f"hydra.run.dir={tmp_path}/ev"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert json.loads((tmp_path / "ev" / "eval.json").read_text())["trials"] == 1
    assert list(run.glob("eval_rpl_single,*.json"))


def test_a_long_settings_list_names_the_copy_by_its_digest(trained, tmp_path, monkeypatch):
    import hashlib

    import rmpl.eval as ev

    long_tag = ",".join(f"env.k{i}={i}" for i in range(40))
    monkeypatch.setattr(ev, "settings_tag", lambda cfg: long_tag)
    cfg = _ecfg("debug=smoke", "eval.trials=1", "env.horizon=20", f"run={trained}")
    ev.run_eval(cfg, tmp_path / "l")
    digest = hashlib.sha1(long_tag.encode()).hexdigest()[:12]
    copy = trained / f"eval_{cfg.name},settings={digest}.json"
    assert json.loads(copy.read_text())["settings"] == long_tag


def test_wilson_interval_matches_scipy():
    from scipy.stats import binomtest

    from rmpl.rollout import wilson_interval

    for k, n in ((35, 50), (0, 50), (50, 50), (1, 3), (199, 200)):
        ref = binomtest(k, n).proportion_ci(method="wilson")
        assert wilson_interval(k, n) == pytest.approx((ref.low, ref.high), abs=1e-9)


def test_render_settings_come_from_the_training_run():
    from rmpl.eval import render_settings

    env, notes = render_settings(
        {"image_size": 64, "shadows": False, "horizon": 9}, {"shadows": True}
    )
    assert env == {"image_size": 64, "shadows": True, "horizon": 9}
    assert notes == ["env.shadows=true (the training run's, not false)"]
    # a run from before the setting existed rendered with its default (no shadows)
    env, notes = render_settings({"image_size": 64, "shadows": True}, {"image_size": 64})
    assert env["shadows"] is False and len(notes) == 1
    assert render_settings({"image_size": 64, "shadows": False}, {})[1] == []


def test_an_image_policy_is_evaluated_on_the_images_it_was_trained_on(tmp_path):
    """A run trained with env.shadows=true, evaluated by an experiment without shadows, renders
    with shadows: the same trials as an evaluation that asks for them."""
    import torch

    from rmpl.vision.vae import BetaVAE, save_vae

    torch.manual_seed(0)
    vae = save_vae(tmp_path / "vae.pt", BetaVAE(64, 16).eval(), {})
    common = ("debug=smoke", "env.horizon=12", f"obs.vae_checkpoint={vae}")
    run = tmp_path / "run"
    train(
        compose_cfg(*TRAIN, *common, "trainer.total_steps=30", "trainer.warmup_steps=20",
                    "trainer.demo_steps=0", "env.shadows=true", experiment="rpl_single",
                    obs="vision"),
        run,
    )  # fmt: skip
    ev = ("eval.trials=2", f"run={run}", *common)
    # the paper's recipe and perception (no shadows) for the evaluation's own env
    image = dict(experiment="rpl_single", obs="vision")
    plain = run_eval(compose_cfg(*ev, **image), tmp_path / "plain")
    asked = run_eval(compose_cfg(*ev, "env.shadows=true", **image), tmp_path / "asked")
    strip = lambda r: [(t["outcome"], t["final_dist"]) for t in r["per_trial"]]  # noqa: E731
    assert strip(plain) == strip(asked)
    note = "env.shadows=true (the training run's, not false)"
    assert plain["render_from_run"] == [f"{run / 'checkpoint.pt'}: {note}"]
    assert "render_from_run" not in asked
