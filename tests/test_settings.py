"""Typed settings (rmpl.settings): decoded once from the config, each bad value one line."""

import re
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from rmpl.config import register_resolvers
from rmpl.errors import UsageError
from rmpl.settings import (
    CnnSettings,
    DeploySettings,
    EvalSettings,
    ObsSettings,
    Reading,
    RmpSettings,
    RunSettings,
    VisionSettings,
    task_config,
)

CONF = str(Path(__file__).resolve().parent.parent / "conf")
EXPERIMENTS = sorted(p.stem for p in Path(CONF, "experiment").glob("*.yaml"))


def _compose(*overrides):
    register_resolvers()
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.mark.parametrize("obs", ["vision", "state"])
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_decodes_into_valid_settings(name, obs):
    cfg = _compose(f"experiment={name}", f"obs={obs}")
    o = ObsSettings.from_cfg(cfg)
    assert o.kind == obs
    RunSettings.from_cfg(cfg), RmpSettings.from_cfg(cfg), VisionSettings.from_cfg(cfg)
    assert EvalSettings.from_cfg(cfg).first_scene == 5_000_000  # the validation scenes
    task_config(cfg.env, pixels=obs == "vision")
    if obs == "state":  # the image-only settings are ignored; the rest of the perception applies
        assert not o.readout and o.deploy == DeploySettings() and o.actor_latent
        assert o.training() == o.deployed() == Reading()


def test_a_state_observation_keeps_the_perceptions_critic_and_obstacle_features():
    """rpl_multi obs=state: clearance features and the privileged critic, with state (the old
    rpl_multi_clearance_state); its image-only settings do not apply."""
    cfg = _compose("experiment=rpl_multi", "obs=state", "perception=set_cnn")
    assert cfg.obs.readout is True  # the perception file says so, for images
    o = ObsSettings.from_cfg(cfg)
    assert (o.kind, o.obstacle_features, o.critic) == ("state", "clearance", "privileged")
    assert not o.readout and o.readout_train == "latent" and o.deploy.source == "readout"


def test_the_deployment_comes_with_the_perception_and_defaults_to_the_readout():
    cnn = _compose("experiment=rpl_seen_shapes", "perception=set_cnn")
    d = ObsSettings.from_cfg(cnn).deploy
    assert (d.source, d.hold) == ("set_cnn", False) and d.cnn == CnnSettings()
    o = ObsSettings.from_cfg(cnn)
    assert o.deployed() == Reading() and o.deployed(moving=True) == Reading()
    held = ObsSettings.from_cfg(_compose("experiment=rpl_seen_shapes", "obs.deploy.hold=true"))
    assert held.deployed() == Reading(hold=True) and held.deployed(moving=True) == Reading()
    assert o.training() == Reading(truth=True, noise=0.02)
    clear = ObsSettings.from_cfg(_compose("experiment=rpl_single", "perception=readout_clearance"))
    assert clear.deployed() == Reading(depth_margin=0.05)
    # a run stored before obs.deploy existed: the readout of every image, no margin
    old = {k: v for k, v in OmegaConf.to_container(cnn.obs).items() if k != "deploy"}
    assert ObsSettings.from_dict(old).deploy == DeploySettings()
    assert ObsSettings.from_dict({**old, "obstacle_noise": 0.0}).deploy.source == "readout"
    with pytest.raises(UsageError, match="trained with obs.obstacle_noise, which this version"):
        ObsSettings.from_dict({**old, "obstacle_noise": 0.05})


@pytest.mark.parametrize(
    "build, msg",
    [
        (lambda: RunSettings(seed=-1), "seed=-1 must be a non-negative integer"),
        (lambda: RunSettings(seed=1.5), "seed=1.5 must be a non-negative integer"),
        (lambda: RunSettings(seed=True), "seed=True must be a non-negative integer"),
        (lambda: RunSettings(threads=0), "threads=0 must be a positive integer"),
        (lambda: RunSettings(device="gpu"), "device='gpu'; allowed: cpu, cuda, cuda:N"),
        (lambda: ObsSettings(kind="lidar"), "obs.kind='lidar'; allowed: state, vision"),
        (lambda: ObsSettings(readout_noise=0.02), "obs.readout_noise=0.02 needs obs.readout_train"),
        (lambda: ObsSettings(deploy=DeploySettings(source="set_cnn")), "needs obs.readout=true"),
        (lambda: ObsSettings.from_dict({"kind": "vision", "readuot": True}), "obs.readuot is not a setting"),
        (lambda: DeploySettings(source="lidar"), "obs.deploy.source='lidar'; allowed: readout, padded, set_cnn"),
        (lambda: DeploySettings(hold="yes"), "obs.deploy.hold='yes' must be true or false"),
        (lambda: DeploySettings(depth_margin=-0.1), "obs.deploy.depth_margin=-0.1 must be a number >= 0"),
        (lambda: DeploySettings.from_dict({"cnn": {"seed": -1}}), "obs.deploy.cnn.seed=-1 must be an integer >= 0"),
        (lambda: RmpSettings.from_dict({"actionscale": 2}), "rmp.actionscale is not a setting"),
        (lambda: RmpSettings(action_scale=0), "rmp.action_scale=0 must be > 0"),
        (lambda: VisionSettings(latent_dim=0), "vision.latent_dim=0 must be a positive integer"),
        (lambda: VisionSettings.from_dict({"epoch": 3}), "vision.epoch is not a setting"),
        (lambda: EvalSettings(trials=0), "eval.trials=0 must be a positive integer"),
        (lambda: EvalSettings(policy="magic"), "policy=magic; allowed: learned"),
        (lambda: EvalSettings(scenes="train"), "eval.scenes='train'; allowed: validation, test"),
        (lambda: EvalSettings(scenes="test", trials=101), "eval.trials=101: the test scenes are 100"),
        (lambda: EvalSettings(obstacle_counts=(1, 4)), "eval.obstacle_counts=[1, 4] must be"),
        (lambda: EvalSettings(privileged="truth"), "eval.privileged='truth'; allowed: none, positions, leaf"),
        (lambda: EvalSettings(collision_leaf="readout"), "eval.collision_leaf='readout'; allowed: none, perceived"),
        (lambda: EvalSettings(collision_leaf="perceived", perceived_radius=0), "eval.perceived_radius=0 must be"),
        (lambda: EvalSettings(collision_leaf="perceived", policy="random"), "needs policy=learned, zero or oracle"),
        (lambda: EvalSettings(privileged="positions", policy="zero"), "needs policy=learned (policy=zero"),
        (lambda: EvalSettings(privileged="leaf", policy="oracle"), "policy=oracle has the collision leaf"),
    ],
)  # fmt: skip
def test_bad_settings_are_one_line_naming_the_setting(build, msg):
    with pytest.raises(UsageError, match=re.escape(msg)) as e:
        build()
    assert "\n" not in str(e.value)


def test_the_scenes_of_an_evaluation():
    assert EvalSettings().first_scene == 5_000_000
    assert EvalSettings(scenes="test", trials=100).first_scene == 9_000_000
    assert EvalSettings(seed=1_000_000).first_scene == 1_000_000
    cfg = _compose("experiment=generalize_counts", "eval.scenes=test", "eval.trials=100")
    ev = EvalSettings.from_cfg(cfg)
    assert ev.first_scene == 9_000_000 and ev.obstacle_counts == (1, 2, 3)


def test_the_tree_settings_are_the_builders_only_defaults():
    """make_rmpflow reads RmpSettings (a dict such as {"baseline": True} means its defaults),
    and overrides on top change only what they name."""
    from rmpl.stack import make_rmpflow

    a, b = make_rmpflow({"baseline": True}), make_rmpflow(RmpSettings())
    for leaf in ("attractor", "reactive", "joint_limits"):
        assert vars(getattr(a, leaf)) == vars(getattr(b, leaf)), leaf
    assert a.collision is None and make_rmpflow(RmpSettings(), collision=True).collision
    assert make_rmpflow(action_scale=1.0).reactive.action_scale == 1.0
    assert RmpSettings.from_cfg(_compose("experiment=rpl_single")).action_scale == 1.0


def test_the_vae_cache_key_is_the_one_of_the_vision_config():
    """The typed settings hash to the same cache directories as the config did (no VAE cached
    before the change is pretrained again)."""
    from rmpl.vision.cache import cache_dir, dataset_dir, vae_settings

    for overrides, key in (
        ([], "vae_64px_z16_cb84f13acee5"),
        (["perception=latent"], "vae_64px_z16_4d5a1a6d9af4"),
        (["debug=smoke"], "vae_64px_z16_8586b368dc81"),
    ):
        cfg = _compose("experiment=rpl_single", *overrides)
        st = vae_settings(task_config(cfg.env, pixels=True), VisionSettings.from_cfg(cfg))
        assert cache_dir(st).name == key
        assert dataset_dir(st).name.startswith("data_64px_")
    # num_threads is how fast, not what: not in the key
    cfg = _compose("experiment=rpl_single", "vision.num_threads=1")
    st = vae_settings(task_config(cfg.env, pixels=True), VisionSettings.from_cfg(cfg))
    assert cache_dir(st).name == "vae_64px_z16_cb84f13acee5"
