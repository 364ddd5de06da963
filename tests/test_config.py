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
    assert cfg.name == name
    assert cfg.obs.kind == ("state" if name.endswith("_state") else "vision")
    assert 0 <= cfg.env.num_obstacles <= 3
    smoke = _compose(f"experiment={name}", "debug=smoke")
    assert smoke.trainer.total_steps < cfg.trainer.total_steps
    assert smoke.trainer.demo_cap <= 200 and smoke.trainer.bc_cap <= 20


def test_paper_experiment_has_the_papers_hyperparameters():
    """Appendix A.2 table + Sec. 4: what rpl_single_paper must keep."""
    c = _compose("experiment=rpl_single_paper")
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
    assert c.rmp.ctrl_cost == 0.05 and c.rmp.baseline is True
    assert c.obs.kind == "vision" and c.env.num_obstacles == 1


@pytest.mark.parametrize("suffix", ["", "_state"])
def test_vl_differs_from_rpl_only_in_the_baseline_and_the_ramp(suffix):
    rpl, vl = _compose(f"experiment=rpl_single{suffix}"), _compose(f"experiment=vl_single{suffix}")
    assert rpl.rmp.baseline and not vl.rmp.baseline
    for group in ("env", "obs"):
        assert rpl[group] == vl[group], group
    # each method with its better setting of the ramp (docs/learning.md): on for RPL, off for VL
    diff = {(g, k) for g in ("algo", "trainer") for k in rpl[g] if rpl[g][k] != vl[g].get(k)}
    assert diff == {("algo", "q_weight_ramp"), ("trainer", "critic_warmup_updates")}
    assert rpl.algo.q_weight_ramp > 0 and vl.algo.q_weight_ramp == 0


def test_position_head_experiment_changes_only_the_vae():
    """rpl_single_head = rpl_single with a different VAE (shadows, position head, 10-step
    collection episodes): the same policy, task and training; its VAE key differs."""
    from rmpl.config import to_container
    from rmpl.settings import task_config
    from rmpl.vision.cache import cache_dir, vae_settings

    base, head = _compose("experiment=rpl_single"), _compose("experiment=rpl_single_head")
    for group in ("obs", "rmp", "algo", "trainer", "eval"):
        assert base[group] == head[group], group
    env_diff = {k for k in base.env if base.env[k] != head.env[k]}
    vis_diff = {k for k in base.vision if base.vision[k] != head.vision.get(k)}
    assert env_diff == {"shadows"} and vis_diff == {"label_weight", "episode_length"}
    sb = vae_settings(task_config(to_container(base.env), pixels=True), to_container(base.vision))
    sh = vae_settings(task_config(to_container(head.env), pixels=True), to_container(head.vision))
    assert sh["shadows"] and sh["label_weight"] == 100.0 and sh["episode_length"] == 10
    assert cache_dir(sb) != cache_dir(sh)


def test_rpl_single_readout_is_rpl_single_head_with_the_readout_and_the_privileged_critic():
    head, ro = _compose("experiment=rpl_single_head"), _compose("experiment=rpl_single_readout")
    for group in ("env", "vision", "rmp", "algo", "trainer", "eval"):
        assert head[group] == ro[group], group
    assert {k for k in head.obs if head.obs[k] != ro.obs[k]} == {"critic", "readout"}
    assert ro.obs.critic == "privileged" and ro.obs.readout is True


def test_rpl_single_readout_truth_trains_on_noisy_true_positions():
    ro, tr = (
        _compose("experiment=rpl_single_readout"),
        _compose("experiment=rpl_single_readout_truth"),
    )
    for group in ("env", "vision", "rmp", "algo", "trainer", "eval"):
        assert ro[group] == tr[group], group
    assert {k for k in ro.obs if ro.obs[k] != tr.obs[k]} == {"readout_train", "readout_noise"}
    assert tr.obs.readout_train == "truth" and tr.obs.readout_noise == 0.02
    assert ro.obs.readout_train == "latent" and ro.obs.readout_noise == 0.0


def test_seen_shapes_readout_truth_is_experiment_a_recipe_on_the_seen_shapes():
    """Experiment C with the session-10 recipe: rpl_single_readout_truth but for the shapes;
    its evaluation twin changes only the shapes (to the unseen cylinder) and names its runs."""
    a = _compose("experiment=rpl_single_readout_truth")
    c = _compose("experiment=rpl_seen_shapes_readout_truth")
    u = _compose("experiment=generalize_unseen_readout_truth")
    for group in ("vision", "obs", "rmp", "algo", "trainer", "eval"):
        assert a[group] == c[group] == u[group], group
    assert {k for k in a.env if a.env[k] != c.env[k]} == {"obstacle_shapes"}
    assert {k for k in c.env if c.env[k] != u.env[k]} == {"obstacle_shapes"}
    assert sorted(c.env.obstacle_shapes) == ["cuboid", "sphere"]
    assert list(u.env.obstacle_shapes) == ["cylinder"]
    assert u.eval_of == "rpl_seen_shapes_readout_truth"


def test_multi_readout_truth_is_experiment_a_recipe_on_three_obstacles():
    """Experiment B with the session-10 recipe: rpl_single_readout_truth but for the obstacle
    count and B's budget; its evaluation twin only adds the counts 1-3 and names its runs."""
    a = _compose("experiment=rpl_single_readout_truth")
    b = _compose("experiment=rpl_multi_readout_truth")
    g = _compose("experiment=generalize_counts_readout_truth")
    for group in ("vision", "obs", "rmp", "algo"):
        assert a[group] == b[group] == g[group], group
    assert {k for k in a.env if a.env[k] != b.env[k]} == {"num_obstacles"}
    assert b.env == g.env and b.env.num_obstacles == 3
    assert b.trainer == _compose("experiment=rpl_multi").trainer
    assert {k for k in b.eval if b.eval[k] != g.eval[k]} == {"obstacle_counts"}
    assert list(g.eval.obstacle_counts) == [1, 2, 3]
    assert g.eval_of == "rpl_multi_readout_truth"


def test_the_clearance_image_policy_has_its_own_evaluation():
    """generalize_counts_readout_clearance: rpl_multi_readout_truth_clearance's runs on 1-3
    obstacles on the padded readout; nothing else differs from its training experiment."""
    b = _compose("experiment=rpl_multi_readout_truth_clearance")
    g = _compose("experiment=generalize_counts_readout_clearance")
    for group in ("env", "vision", "obs", "rmp", "algo", "trainer"):
        assert b[group] == g[group], group
    assert b.obs.obstacle_features == "clearance" and b.obs.readout
    assert {k for k in b.eval if b.eval[k] != g.eval[k]} == {"obstacle_counts", "readout"}
    assert list(g.eval.obstacle_counts) == [1, 2, 3] and g.eval.readout == "padded"
    assert g.eval_of == "rpl_multi_readout_truth_clearance"


def test_c_with_clearance_changes_only_the_actors_obstacle_input():
    """rpl_seen_shapes_readout_truth_clearance is C's session-10 recipe with the clearance
    features; its evaluation twin changes only the shapes (to the unseen cylinder)."""
    c = _compose("experiment=rpl_seen_shapes_readout_truth")
    k = _compose("experiment=rpl_seen_shapes_readout_truth_clearance")
    u = _compose("experiment=generalize_unseen_readout_clearance")
    for group in ("env", "vision", "rmp", "algo", "trainer", "eval"):
        assert c[group] == k[group], group
    assert {key for key in c.obs if c.obs[key] != k.obs[key]} == {"obstacle_features"}
    assert k.obs.obstacle_features == "clearance" and k.obs == u.obs
    assert {key for key in k.env if k.env[key] != u.env[key]} == {"obstacle_shapes"}
    assert list(u.env.obstacle_shapes) == ["cylinder"]
    assert u.eval_of == "rpl_seen_shapes_readout_truth_clearance"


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
        (
            ["experiment=rpl_single_state", "env.num_obstacles=5", "debug=smoke"],
            "env.num_obstacles",
        ),
        (["experiment=rpl_single_state", "algo.batch_size=0", "debug=smoke"], "algo.batch_size"),
        (["experiment=rpl_single_state", "algo.replay_size=-3", "debug=smoke"], "algo.replay_size"),
        (
            ["experiment=rpl_single_state", "algo.update_every=0", "debug=smoke"],
            "algo.update_every",
        ),
        (
            ["experiment=rpl_single_state", "algo.matmul_precision=fp16", "debug=smoke"],
            "algo.matmul_precision",
        ),
        (
            ["experiment=rpl_single_state", "env.obstacle_shapes=[cone]", "debug=smoke"],
            "env.obstacle_shapes",
        ),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(args, word, tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.train", *args, f"hydra.run.dir={tmp_path}/run"],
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
        ("rmpl.eval", ["experiment=rpl_single_state", "policy=magic"], "policy=magic"),
        ("rmpl.eval", ["experiment=rpl_single_state", "eval.trials=0"], "eval.trials"),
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


def test_multi_clearance_state_changes_only_the_actor_input_of_b_state():
    """rpl_multi_clearance_state is rpl_multi_state with the actor on the clearance features and
    the critic on the state the baseline's actor and critic read (nothing else changes)."""
    b = _compose("experiment=rpl_multi_state")
    c = _compose("experiment=rpl_multi_clearance_state")
    for group in ("env", "vision", "rmp", "algo", "trainer", "eval"):
        assert b[group] == c[group], group
    assert {k for k in b.obs if b.obs[k] != c.obs[k]} == {"obstacle_features", "critic"}
    assert c.obs.obstacle_features == "clearance" and c.obs.critic == "privileged"
    assert c.obs.obstacle_padding == b.obs.obstacle_padding == "repeat"


def test_multi_readout_truth_clearance_changes_only_the_actor_input_of_b_images():
    b = _compose("experiment=rpl_multi_readout_truth")
    c = _compose("experiment=rpl_multi_readout_truth_clearance")
    for group in ("env", "vision", "rmp", "algo", "trainer", "eval"):
        assert b[group] == c[group], group
    assert {k for k in b.obs if b.obs[k] != c.obs[k]} == {"obstacle_features"}
    assert c.obs.obstacle_features == "clearance" and c.obs.clearance_radius == 0.06
