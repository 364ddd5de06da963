"""Config composition, the seed-range syntax and bad-input errors of the entry points."""

import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from rmpl.config import UsageError, expand_ranges, register_resolvers

CONF = str(Path(__file__).resolve().parent.parent / "conf")
EXPERIMENTS = sorted(p.stem for p in Path(CONF, "experiment").glob("*.yaml"))
ROOT = Path(__file__).resolve().parent.parent


def _compose(*overrides):
    register_resolvers()
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes(name):
    cfg = _compose(f"experiment={name}")
    assert cfg.name == name and cfg.obs.kind == "vision"
    assert _compose(f"experiment={name}", "obs=state").obs.kind == "state"
    assert 0 <= cfg.env.num_obstacles <= 3
    smoke = _compose(f"experiment={name}", "debug=smoke")
    assert smoke.trainer.total_steps < cfg.trainer.total_steps
    assert smoke.trainer.demo_cap <= 200 and smoke.trainer.bc_cap <= 20


def test_paper_recipe_has_the_papers_hyperparameters():
    """Appendix A.2 table + Sec. 4: what recipe=paper must keep (the latent in the actor)."""
    c = _compose("experiment=rpl_single", "recipe=paper")
    assert c.algo.policy_noise == 0.2
    assert c.env.horizon == 400
    assert (c.algo.sigma_init, c.algo.sigma_end) == (0.5, 0.3)
    assert c.algo.replay_size == 300000
    assert c.algo.batch_size == 64
    assert c.algo.lr == 1e-3 and c.algo.lr_critic == 1e-3
    assert list(c.algo.actor_hidden) == [100, 100] and list(c.algo.critic_hidden) == [500, 500]
    assert c.algo.prioritized is True and c.algo.bc_weight == 0.0 and c.algo.n_step == 1
    assert c.trainer.demo_steps == 0
    assert (c.env.reward_collide, c.env.reward_goal, c.env.dist_slope, c.env.dist_offset) == (
        -10.0,
        5.0,
        -1.6,
        0.75,
    )
    assert c.rmp.ctrl_cost == 0.05 and c.rmp.baseline is True and c.rmp.action_scale == 3.0
    assert c.obs.kind == "vision" and c.env.num_obstacles == 1
    assert c.obs.readout is False and c.obs.critic == "same"  # perception=latent


def test_reward_recipe_has_no_teacher_and_differs_from_paper_in_named_keys():
    """recipe=reward: reward alone (no demonstrations, BC, DAgger, labels) with the recommended
    recipe's non-teacher changes; everything else is the paper's."""
    from rmpl.config import flatten, to_container

    paper = flatten(to_container(_compose("experiment=rpl_single", "recipe=paper")))
    reward = flatten(to_container(_compose("experiment=rpl_single", "recipe=reward")))
    assert reward["trainer.demo_steps"] == 0 and reward["algo.bc_weight"] == 0.0
    assert reward["trainer.label_online"] is False and reward["trainer.dagger_rounds"] == 0
    assert reward["obs.readout"] is False  # perception=latent
    diff = {k for k in paper if paper[k] != reward.get(k)}
    assert diff == {
        "env.dist_offset", "rmp.action_scale", "rmp.baseline_near_boost", "algo.n_step",
        "algo.sigma_init", "algo.sigma_end", "algo.sigma_anneal_steps",
    }  # fmt: skip


def test_vl_differs_from_rpl_only_in_the_baseline():
    for obs in ("vision", "state"):
        rpl = _compose("experiment=rpl_single", f"obs={obs}")
        vl = _compose("experiment=vl_single", f"obs={obs}")
        assert rpl.rmp.baseline and not vl.rmp.baseline
        for group in ("env", "obs", "algo", "trainer", "vision", "eval"):
            assert rpl[group] == vl[group], group
        assert {k for k in rpl.rmp if rpl.rmp[k] != vl.rmp[k]} == {"baseline"}


def test_the_readout_perception_changes_the_vae_and_the_actors_input():
    """perception=readout against the paper's latent: a VAE of its own (shadows, position head,
    10-step collection episodes) and the readout with the privileged critic."""
    from rmpl.settings import VisionSettings, task_config
    from rmpl.vision.cache import cache_dir, vae_settings

    base = _compose("experiment=rpl_single", "perception=latent")
    head = _compose("experiment=rpl_single", "perception=readout")
    for group in ("rmp", "algo", "trainer", "eval"):
        assert base[group] == head[group], group
    env_diff = {k for k in base.env if base.env[k] != head.env[k]}
    vis_diff = {k for k in base.vision if base.vision[k] != head.vision.get(k)}
    assert env_diff == {"shadows"} and vis_diff == {"label_weight", "episode_length"}
    sb = vae_settings(task_config(base.env, pixels=True), VisionSettings.from_cfg(base))
    sh = vae_settings(task_config(head.env, pixels=True), VisionSettings.from_cfg(head))
    assert sh["shadows"] and sh["label_weight"] == 100.0 and sh["episode_length"] == 10
    assert cache_dir(sb) != cache_dir(sh)
    assert head.obs.critic == "privileged" and head.obs.readout is True


def test_generalization_experiments_evaluate_their_training_runs():
    c = _compose("experiment=generalize_unseen")
    assert c.eval_of == "rpl_seen_shapes" and list(c.env.obstacle_shapes) == ["cylinder"]
    t = _compose("experiment=rpl_seen_shapes")
    assert sorted(t.env.obstacle_shapes) == ["cuboid", "sphere"]
    g = _compose("experiment=generalize_counts")
    assert g.eval_of == "rpl_multi" and list(g.eval.obstacle_counts) == [1, 2, 3]


def test_seed_range_expands_to_a_multirun():
    assert expand_ranges(["experiment=rpl_single", "seed=0..4"]) == [
        "-m",
        "experiment=rpl_single",
        "seed=range(0,5)",
    ]
    assert expand_ranges(["experiment=rpl_single,vl_single", "seed=0..4"])[0] == "-m"
    assert expand_ranges(["experiment=rpl_single", "seed=3"]) == ["experiment=rpl_single", "seed=3"]
    assert expand_ranges(["-m", "seed=1..2"]) == ["-m", "seed=range(1,3)"]


@pytest.mark.parametrize("bad", ["seed=4..0", "seed=a..b", "seed=1..x"])
def test_malformed_seed_ranges_are_refused(bad):
    with pytest.raises(UsageError, match="seed="):
        expand_ranges([bad])


@pytest.mark.parametrize(
    "args, word",
    [
        (["experiment=nope"], "experiment=nope"),
        (["experiment=rpl_single", "seed=4..0"], "seed=4..0"),
        (["env.num_obstacles=5"], "env.num_obstacles"),
        (["algo.batch_size=0"], "algo.batch_size"),
        (["algo.replay_size=-3"], "algo.replay_size"),
        (["algo.update_every=0"], "algo.update_every"),
        (["algo.matmul_precision=fp16"], "algo.matmul_precision"),
        (["algo.actor_hidden=[100,0]"], "algo.actor_hidden=(100, 0) must be a list of positive integers"),
        (["+algo.n_steps=3"], "algo.n_steps is not a setting; known:"),
        (["trainer.demonstrator=expert"], "trainer.demonstrator='expert'; allowed: oracle, heuristic"),
        (["trainer.progress=maybe"], "trainer.progress='maybe' must be true or false"),
        (["trainer.eval_every=0"], "trainer.eval_every=0 must be a positive integer"),
        (["env.obstacle_shapes=[cone]"], "env.obstacle_shapes"),
        (["seed=-1"], "seed=-1 must be a non-negative integer"),
        (["seed=1.5"], "seed=1.5 must be a non-negative integer"),
        (["threads=0"], "threads=0 must be a positive integer"),
        (["trainer.totl_steps=5"], "trainer.totl_steps is not a setting; did you mean trainer.total_steps?"),
        (["obs=lidar"], "obs=lidar is unknown; known: state, vision"),
        (["eval.readout=truth"], "eval.readout is no longer a setting: the deployed perception is"),
        (["obs=vision", "obs.deploy.cnn.seed=-1"], "obs.deploy.cnn.seed=-1 must be an integer >= 0"),
        (["seed=0..100000"], "seed=0..100000: 100001 jobs, more than the limit of 1000; to launch them, add sweep_limit=100001"),
        (["seed=0,1", "threads=0"], "threads=0"),  # a sweep checks every job before any runs
    ],
)  # fmt: skip
def test_cli_bad_input_is_one_line_and_exit_2(args, word, tmp_path):
    common = ["experiment=rpl_single", "obs=state", "debug=smoke", f"hydra.run.dir={tmp_path}/run",
              f"hydra.sweep.dir={tmp_path}/sweep"]  # fmt: skip
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.train", *common, *args],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2, p.stdout + p.stderr
    err = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and word in err[0], p.stdout + p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize(
    "module, args, word",
    [
        ("rmpl.pretrain", ["env.image_size=48"], "env.image_size=48"),
        ("rmpl.eval", ["experiment=rpl_single", "policy=magic"], "policy=magic"),
        ("rmpl.eval", ["experiment=rpl_single", "eval.trials=0"], "eval.trials"),
        (
            "rmpl.eval",
            ["experiment=rpl_single", "eval.scenes=test", "eval.trials=101"],
            "eval.trials=101",
        ),
    ],
)
def test_other_entry_points_bad_input(module, args, word, tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", module, *args, f"hydra.run.dir={tmp_path}/run"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2, p.stdout + p.stderr
    err = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and word in err[0], p.stdout + p.stderr


def test_path_values_with_commas_and_equals_are_quoted():
    from rmpl.config import quote_paths

    run = "run=outputs/train/x/debug=smoke,seed=1"
    assert quote_paths([run, "seed=0..4"]) == [
        "run='outputs/train/x/debug=smoke,seed=1'",
        "seed=0..4",
    ]
    assert quote_paths(["run=sweeps/a/s0", "eval.trials=3,4"]) == [
        "run=sweeps/a/s0",
        "eval.trials=3,4",
    ]
    assert quote_paths(["checkpoint='a=b/c.pt'"]) == ["checkpoint='a=b/c.pt'"]  # quoted already
    assert quote_paths(["checkpoint=it's=1/c.pt"]) == ['checkpoint="it\'s=1/c.pt"']
    # not a sweep: one job, no -m
    assert "-m" not in expand_ranges(quote_paths([run]))


def test_a_large_sweep_needs_an_explicit_limit():
    from rmpl.config import check_sweep_size, count_jobs, take_sweep_limit

    argv = expand_ranges(["experiment=rpl_single,vl_single", "seed=0..999", "rmp.action_scale=1,2"])
    assert count_jobs(argv) == 4000 and count_jobs(["seed=3"]) == 1
    with pytest.raises(UsageError, match="4000 jobs, more than the limit of 1000"):
        check_sweep_size(argv, 1000)
    rest, limit = take_sweep_limit(["seed=0..3999", "sweep_limit=4000"])
    assert rest == ["seed=0..3999"] and limit == 4000  # not a setting of the runs
    check_sweep_size(expand_ranges(rest), limit)
    with pytest.raises(UsageError, match="sweep_limit=many must be a positive integer"):
        take_sweep_limit(["sweep_limit=many"])


def test_settings_that_cannot_change_a_result_stay_out_of_the_run_directory(tmp_path):
    """threads and vision.num_threads (how fast, not what) are not in the directory name."""
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.eval", "experiment=rpl_single", "policy=zero",
         "eval.trials=1", "env.horizon=5", "threads=2", "vision.num_threads=1",
         "trainer.progress=false"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    (d,) = (tmp_path / "outputs" / "eval" / "rpl_single").iterdir()
    assert d.name == "env.horizon=5,eval.trials=1,policy=zero"
