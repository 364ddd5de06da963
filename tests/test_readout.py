"""The latent readout (rmpl/perception/readout.py): the fit, the transform, and a run that uses it."""

import json
import re
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf
from smoke import CONF, compose_cfg, tiny_run

from rmpl.errors import UsageError
from rmpl.perception.readout import (
    LatentReadout,
    LatentReadoutTransform,
    fit_readout,
    readout_counts,
)
from rmpl.settings import ObsSettings, Reading

# an image observation with the readout (the paper's z plus the positions read off it)
READOUT = ObsSettings(kind="vision", readout=True)


def _synthetic(n=3000, d=8, noise=0.01, seed=0):
    """Latents, and labels that are a known affine map of them plus noise; obstacle counts
    cycle 1..3 and the slots beyond a row's count are empty."""
    g = torch.Generator().manual_seed(seed)
    z = torch.rand(n, d, generator=g) * 2 - 1
    wg, bg = torch.randn(d, 3, generator=g), torch.randn(3, generator=g)
    wo, bo = torch.randn(3, d, 3, generator=g), torch.randn(3, 3, generator=g)
    goal = z @ wg + bg + noise * torch.randn(n, 3, generator=g)
    obst = torch.einsum("nd,sdk->nsk", z, wo) + bo + noise * torch.randn(n, 3, 3, generator=g)
    count = torch.arange(n) % 3 + 1
    mask = torch.arange(3)[None] < count[:, None]
    groups = torch.arange(n) // 10  # scenes of 10 images
    return z, goal, obst, mask, groups, (wg, bg, wo, bo)


def test_fit_recovers_an_affine_map_and_scores_held_out_scenes():
    z, goal, obst, mask, groups, (wg, bg, wo, bo) = _synthetic()
    ro = fit_readout(z, goal, obst, mask, (1, 2, 3), 2, groups)
    assert ro.num_slots == 2 and ro.latent_dim == 8
    assert torch.allclose(ro.w_goal[:-1].float(), wg, atol=5e-3)
    assert torch.allclose(ro.w_goal[-1].float(), bg, atol=5e-3)
    assert torch.allclose(ro.w_obstacles[1, :-1].float(), wo[1], atol=5e-3)
    # held-out 3-D rms = the noise's (0.01 per axis -> 0.017)
    assert ro.metrics["rms_m/goal"] == pytest.approx(0.01 * 3**0.5, rel=0.15)
    # slot 1 exists in rows with 2 or 3 obstacles only
    assert ro.metrics["n_fit/obstacle1"] == int(mask[:, 1].sum())
    goal_hat, obst_hat = ro(z[:5])
    assert obst_hat.shape == (5, 6)
    assert torch.allclose(obst_hat.view(5, 2, 3)[:, 1].double(), (z[:5] @ wo[1] + bo[1]).double(),
                          atol=0.01)  # fmt: skip


def test_obstacle_slots_are_fitted_on_the_training_counts_only():
    """Rows of other counts carry labels that no map of z explains: a fit restricted to the
    training count is unaffected by them, one over all counts is not."""
    z, goal, obst, mask, groups, (wg, bg, wo, bo) = _synthetic()
    count = mask.sum(1)
    obst = obst.clone()
    obst[count != 1, 0] = torch.randn(int((count != 1).sum()), 3) * 5
    only = fit_readout(z, goal, obst, mask, (1,), 1, groups)
    mixed = fit_readout(z, goal, obst, mask, (1, 2, 3), 1, groups)
    assert torch.allclose(only.w_obstacles[0, :-1].float(), wo[0], atol=1e-2)
    assert only.metrics["rms_m/obstacle0"] < 0.03 < mixed.metrics["rms_m/obstacle0"]
    assert only.metrics["n_fit/obstacle0"] == int((count == 1).sum())
    assert readout_counts(1, None) == (1,) and readout_counts(3, 1) == (1, 2, 3)
    with pytest.raises(ValueError, match="too few"):
        fit_readout(z[:40], goal[:40], obst[:40], mask[:40], (1,), 1, groups[:40])


def test_a_padded_fit_aims_spare_slots_at_present_obstacles():
    """padding=ordered: every slot fits on every image with an obstacle, an empty slot's label
    an ordered copy of a present one. When all slots share one affine map the copies are that
    map too, so the fit recovers it on every slot; with slot-specific maps, on 1-obstacle images
    the padded slot 2 reads near the one obstacle, the 3-obstacle fit's slot 2 far from it."""
    z, goal, obst, mask, groups, (wg, bg, wo, bo) = _synthetic()
    count = mask.sum(1)
    shared = torch.einsum("nd,dk->nk", z, wo[0])[:, None].expand(-1, 3, -1) + bo[0]
    ro = fit_readout(z, goal, shared, mask, (1, 2, 3), 3, groups, padding="ordered")
    for s in range(3):
        assert torch.allclose(ro.w_obstacles[s, :-1].float(), wo[0], atol=1e-4)
        assert ro.metrics[f"n_fit/obstacle{s}"] == len(z)  # every row has an obstacle here
    assert ro.metrics["padding"] == "ordered"
    padded = fit_readout(z, goal, obst, mask, (1, 2, 3), 3, groups, padding="ordered")
    three = fit_readout(z, goal, obst, mask, (3,), 3, groups)
    one = count == 1
    near = lambda r: (r(z[one])[1].view(-1, 3, 3)[:, 2] - obst[one, 0]).norm(dim=-1).mean()  # noqa: E731
    assert near(padded) < 0.7 * near(three)
    with pytest.raises(ValueError, match="padding"):
        fit_readout(z, goal, obst, mask, (1, 2, 3), 3, groups, padding="zeros")


def test_save_load_round_trip(tmp_path):
    z, goal, obst, mask, groups, _ = _synthetic(600)
    ro = fit_readout(z, goal, obst, mask, (1, 2, 3), 3, groups)
    ro.save(tmp_path / "r.pt")
    back = LatentReadout.load(tmp_path / "r.pt")
    assert torch.equal(back.w_obstacles, ro.w_obstacles) and back.metrics == ro.metrics
    torch.save({"x": 1}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="not a latent readout"):
        LatentReadout.load(tmp_path / "bad.pt")
    (tmp_path / "cut.pt").write_bytes((tmp_path / "r.pt").read_bytes()[:100])
    with pytest.raises(ValueError, match="cannot be read"):
        LatentReadout.load(tmp_path / "cut.pt")
    with pytest.raises(ValueError, match="cannot be read"):
        LatentReadout.load(tmp_path / "missing.pt")
    assert back.float().w_goal.dtype == torch.float32


def test_the_observation_carries_the_readout_and_its_offsets_from_the_hand():
    from rmpl.env import TaskConfig
    from rmpl.stack import make_stack
    from rmpl.vision.vae import BetaVAE

    torch.manual_seed(0)
    vae = BetaVAE(64, 16).eval()
    z, goal, obst, mask, groups, _ = _synthetic(600, d=16)
    ro = fit_readout(z, goal, obst, mask, (1,), 1, groups)
    task = TaskConfig(pixels=True, horizon=5)
    kw = dict(rmp={"baseline": True}, obs=READOUT, vae=vae, readout=ro)
    env = make_stack(task, **kw)
    assert env.observation_spec["observation"].shape[-1] == 20 + 16 + 3 + 3 + 3 + 3
    td = env.rollout(3)
    g_hat, o_hat = ro(td["z"])
    x = td["ee_pos"]
    assert torch.allclose(td["goal_hat"], g_hat) and torch.allclose(td["obstacles_hat"], o_hat)
    assert torch.allclose(td["goal_hat_rel"], g_hat - x)
    assert torch.allclose(td["obstacles_hat_rel"], o_hat - x, atol=1e-6)
    # the observation: the proprioception, z and the four readout keys (CatTensors sorts keys)
    keys = sorted(["q", "qd", "ee_pos", "ee_vel", "z", *LatentReadoutTransform.OUT])
    assert torch.equal(td["observation"], torch.cat([td[k] for k in keys], -1))
    assert torch.equal(td["next", "observation"][:-1], td["observation"][1:])
    with pytest.raises(UsageError, match="obs.readout"):
        make_stack(task, rmp={"baseline": True}, readout=ro)
    with pytest.raises(UsageError, match="obs.readout=true needs obs.kind=vision"):
        ObsSettings(kind="state", readout=True)
    with pytest.raises(ValueError, match="obs.readout=True but a readout was not given"):
        make_stack(task, **{**kw, "readout": None})
    # eval.privileged=positions: the same keys from the simulator's positions, z still from the image
    true_env = make_stack(task, reading=Reading(truth=True), **kw)
    assert (
        true_env.observation_spec["observation"].shape == env.observation_spec["observation"].shape
    )
    td = true_env.rollout(2)
    assert torch.equal(td["goal_hat"], td["goal_pos"])
    assert torch.equal(
        td["obstacles_hat"], td["obstacles"][..., 1:4]
    )  # slot 0: [active, x, y, z, ...]
    assert torch.allclose(td["obstacles_hat_rel"], td["obstacles"][..., 1:4] - td["ee_pos"])
    assert isinstance(env.transform[-2], LatentReadoutTransform) and not env.transform[-2].hold
    # obs.deploy.hold: the positions read at the reset, held; the offsets follow the hand
    held = make_stack(task, reading=Reading(hold=True), **kw)
    td = held.rollout(4)
    g0, o0 = ro(td["z"][0])
    assert torch.allclose(td["goal_hat"], g0.expand_as(td["goal_hat"]))
    assert torch.allclose(td["obstacles_hat"], o0.expand_as(td["obstacles_hat"]))
    assert torch.allclose(td["goal_hat_rel"], g0 - td["ee_pos"])
    assert not torch.allclose(td["z"][0], td["z"][-1])  # z moved on; the held readout did not
    td2 = held.rollout(2)  # a new episode reads anew
    assert torch.allclose(td2["goal_hat"][0], ro(td2["z"][0])[0])
    held.close()
    # the same through the privileged critic's branch (it once dropped the hold there)
    priv = ObsSettings(kind="vision", readout=True, critic="privileged")
    env_p = make_stack(task, reading=Reading(hold=True), **{**kw, "obs": priv})
    assert next(t for t in env_p.transform if isinstance(t, LatentReadoutTransform)).hold
    assert "critic_observation" in env_p.observation_spec.keys()
    env_p.close()
    with pytest.raises(ValueError, match="truth=True reads no z"):
        LatentReadoutTransform(ro, truth=True, hold=True)
    with pytest.raises(ValueError, match="needs truth=True"):
        LatentReadoutTransform(ro, truth=False, noise=0.02)
    with pytest.raises(ValueError, match="truth reads none"):
        Reading(truth=True, hold=True)
    # obs.actor_latent=false: the readout's keys in place of z
    no_z_obs = ObsSettings(kind="vision", readout=True, actor_latent=False)
    no_z = make_stack(task, **{**kw, "obs": no_z_obs})
    td = no_z.rollout(2)
    keys = sorted(["q", "qd", "ee_pos", "ee_vel", *LatentReadoutTransform.OUT])
    assert torch.equal(td["observation"], torch.cat([td[k] for k in keys], -1))
    assert no_z.observation_spec["observation"].shape[-1] == 20 + 12
    with pytest.raises(UsageError, match="obs.actor_latent=false needs obs.kind=vision with"):
        ObsSettings(kind="vision", actor_latent=False)


def test_truth_with_noise_moves_each_position_by_one_offset_per_episode():
    """obs.readout_train=truth with obs.readout_noise: a per-episode offset of the given scale on
    the goal and on each present obstacle, constant within an episode, redrawn at each reset."""
    from rmpl.env import TaskConfig
    from rmpl.stack import make_stack
    from rmpl.vision.vae import BetaVAE

    torch.manual_seed(0)
    vae = BetaVAE(64, 16).eval()
    z, goal, obst, mask, groups, _ = _synthetic(600, d=16)
    ro = fit_readout(z, goal, obst, mask, (1,), 1, groups)
    obs = ObsSettings(kind="vision", readout=True, readout_train="truth", readout_noise=0.05)
    assert obs.training() == Reading(truth=True, noise=0.05)
    env = make_stack(TaskConfig(pixels=True, horizon=4), rmp={"baseline": True}, obs=obs,
                     reading=obs.training(), vae=vae, readout=ro, seed=3)  # fmt: skip
    offsets = []
    for _ in range(6):
        td = env.rollout(3, break_when_any_done=False)
        e_goal = td["goal_hat"] - td["goal_pos"]
        e_obst = td["obstacles_hat"] - td["obstacles"][..., 1:4]
        assert torch.allclose(e_goal, e_goal[:1].expand_as(e_goal))  # one offset per episode
        assert torch.allclose(e_obst, e_obst[:1].expand_as(e_obst), atol=1e-6)
        assert torch.allclose(td["goal_hat_rel"], td["goal_hat"] - td["ee_pos"])
        offsets.append(torch.cat([e_goal[0], e_obst[0]]))
    off = torch.stack(offsets)
    assert not torch.allclose(off[0], off[1])  # redrawn at reset
    assert 0.02 < off.std().item() < 0.1  # N(0, 0.05^2) per axis, 36 draws
    # rmpl.eval's per-trial readout error: here the norm of the episode's offset, exactly
    from rmpl.rollout import run_episode, summarize

    def zero(td):
        return td.set("action", torch.zeros(7))

    trials = []
    for scene in (11, 12):
        r = run_episode(env, zero, seed=scene, geometry=False)
        off = env.transform[-2].offset  # drawn at the episode's reset: goal, then the slots
        assert r["readout_goal_error"] == pytest.approx(float(off[0].norm()), rel=1e-4)
        if r["num_obstacles"]:
            assert r["readout_obstacle_error"] == pytest.approx(float(off[1].norm()), rel=1e-4)
            assert r["readout_obstacle_error_start"] == pytest.approx(r["readout_obstacle_error"])
        assert r["readout_goal_error_start"] == pytest.approx(float(off[0].norm()), rel=1e-4)
        trials.append(r)
    summary = summarize(trials)
    for key in ("readout_goal_error", "readout_goal_error_start", "readout_obstacle_error_start"):
        assert summary[f"mean_{key}"] == pytest.approx(np.mean([t[key] for t in trials]))
    # a checkpoint's RNG states carry the offsets' generator: a resumed run draws the same ones
    from rmpl.train import rng_state, set_rng_state

    saved = rng_state(env)
    first = env.reset()["goal_hat"]
    set_rng_state(env, saved)
    assert torch.equal(env.reset()["goal_hat"], first)


@pytest.mark.slow
def _tiny_vae_with_collection(tmp_path) -> tuple[str, ...]:
    """A tiny real collection beside an (untrained) VAE, as rmpl.pretrain lays them out; the
    overrides of a short image run with the readout on it."""
    from rmpl.settings import task_config
    from rmpl.vision.collect import collect_brownian
    from rmpl.vision.dataset import save_dataset
    from rmpl.vision.vae import BetaVAE, save_vae

    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        cfg = compose("config", overrides=["debug=smoke"])
    task = task_config(cfg.env, pixels=True)
    data = collect_brownian(task, rmp=OmegaConf.to_container(cfg.rmp, resolve=True), size=256,
                            episode_length=8, seed=0, progress=False)  # fmt: skip
    save_dataset(data, tmp_path / "vae" / "dataset")
    torch.manual_seed(0)
    save_vae(tmp_path / "vae" / "vae.pt", BetaVAE(64, 16).eval(), {})
    return ("debug=smoke", "env.horizon=12", f"obs.vae_checkpoint={tmp_path / 'vae' / 'vae.pt'}",
            "obs.readout=true")  # fmt: skip


def _image_cfg(*overrides, common=()):
    """rpl_single on images with the paper's recipe (perception=latent) plus ``common``."""
    return compose_cfg(*overrides, *common, experiment="rpl_single", obs="vision")


def with_deploy(run, dst, **deploy):
    """A copy of ``run`` whose stored config deploys as ``deploy`` says (obs.deploy.*), as if it
    had been trained with those settings (they do not change the training)."""
    import shutil

    from rmpl.train import load_checkpoint

    shutil.copytree(run, dst, ignore=shutil.ignore_patterns("eval_*.json"))
    state = load_checkpoint(dst / "checkpoint.pt")
    state["config"]["obs"]["deploy"] = {**state["config"]["obs"].get("deploy", {}), **deploy}
    torch.save(state, dst / "checkpoint.pt")
    return dst


def test_a_run_with_the_readout_trains_and_evaluates(tmp_path):
    """A tiny collection beside an (untrained) VAE, as rmpl.pretrain lays them out; train with
    obs.readout=true, then evaluate: the readout is fitted once on that collection and the
    evaluation reloads it; the run's obs.deploy says how it is deployed; the privileged
    diagnostics and the perceived leaf are tagged evaluations of their own."""
    from rmpl.eval import run_eval
    from rmpl.train import train

    common = _tiny_vae_with_collection(tmp_path)
    run = tmp_path / "run"
    train(_image_cfg(*tiny_run(30), "trainer.warmup_steps=20", "trainer.demo_steps=0",
                     common=common), run)  # fmt: skip
    info = json.loads((run / "vae.json").read_text())["readout"]
    assert info["path"] == str(tmp_path / "vae" / "readout_n1_s1.pt")
    assert info["metrics"]["n_fit/goal"] == 256 and info["metrics"]["rms_m/obstacle0"] > 0

    def ev(*extra, name, at=run):
        return run_eval(_image_cfg("eval.trials=1", f"run={at}", *extra, common=common),
                        tmp_path / name)  # fmt: skip

    res = ev(name="eval")
    assert res["trials"] == 1 and "privileged" not in res
    assert res["deploy"] == {"source": "readout", "hold": False, "depth_margin": 0.0,
                             "cnn": {"scenes": 40, "epochs": 1, "seed": 1, "init": "vae"}}  # fmt: skip
    truth = ev("eval.privileged=positions", name="truth")
    assert truth["privileged"] == "positions" and truth["trials"] == 1
    assert len(list(run.glob("eval_rpl_single,*eval.privileged=positions*.json"))) == 1
    # the run's deployment from its stored config: held, padded, padded and held
    first = ev("eval.trials=2", name="first", at=with_deploy(run, tmp_path / "held", hold=True))
    assert first["deploy"]["hold"] and first["trials"] == 2
    assert all(t["readout_obstacle_error"] is not None for t in first["per_trial"])
    padded = ev(name="pad", at=with_deploy(run, tmp_path / "padded", source="padded"))
    assert padded["deploy"]["source"] == "padded" and padded["perception"] == ["the padded readout"]
    held = ev(name="pad1", at=with_deploy(run, tmp_path / "padded1", source="padded", hold=True))
    # the obstacles are static, so a held reading misses them by its first error at every
    # step; read per step it moves with the arm in the image
    (p1,), (pn,) = held["per_trial"], padded["per_trial"]
    assert p1["scene_seed"] == pn["scene_seed"]
    assert p1["readout_obstacle_error_start"] == pytest.approx(pn["readout_obstacle_error_start"])
    assert p1["readout_obstacle_error"] == pytest.approx(p1["readout_obstacle_error_start"])
    assert pn["readout_obstacle_error"] != pytest.approx(pn["readout_obstacle_error_start"])
    fitted = LatentReadout.load(tmp_path / "vae" / "readout_n1_s1_ordered.pt")  # fitted, cached
    assert fitted.metrics["padding"] == "ordered" and fitted.num_slots == 1
    leaf = ev("eval.collision_leaf=perceived", name="leaf")
    assert leaf["collision_leaf"] == "perceived" and leaf["perceived_radius"] == 0.06
    on_truth = ev("eval.privileged=leaf", name="leaf_truth")
    assert on_truth["privileged"] == "leaf" and "perceived_radius" not in on_truth
    # the classical floor on the same image: a zero residual, the leaf on the run's readout
    floor = ev("eval.collision_leaf=perceived", "policy=oracle", name="floor")
    assert floor["policy"] == "oracle" and floor["per_trial"][0]["readout_goal_error"] is not None
    with pytest.raises(UsageError, match="reads the VAE and perception of a run=DIR"):
        run_eval(_image_cfg("eval.trials=1", "eval.collision_leaf=perceived", "policy=zero",
                            common=common), tmp_path / "bad")  # fmt: skip
    for bad, msg in (
        ("eval.collision_leaf=model", "eval.collision_leaf='model'; allowed: none, perceived"),
        ("eval.privileged=truth", "eval.privileged='truth'; allowed: none, positions, leaf"),
    ):
        with pytest.raises(UsageError, match=re.escape(msg)):
            ev(bad, name="bad")
    # obs.readout_train=truth: the actor's env reads the simulator's positions (plus the
    # per-episode offset), the evaluation env the readout's
    from rmpl.train import Trainer

    (tmp_path / "truth_run").mkdir()
    tr = Trainer(
        _image_cfg(*tiny_run(30), "obs.readout_train=truth", "obs.readout_noise=0.01",
                   common=common),
        tmp_path / "truth_run",
    )  # fmt: skip
    ro_train = next(t for t in tr.env.transform if isinstance(t, LatentReadoutTransform))
    ro_eval = next(t for t in tr.eval_env.transform if isinstance(t, LatentReadoutTransform))
    assert (ro_train.truth, ro_train.noise) == (True, 0.01)
    assert (ro_eval.truth, ro_eval.noise) == (False, 0.0)
    td = tr.env.rollout(2)
    assert (td["goal_hat"] - td["goal_pos"]).abs().max() < 0.1
    # obs.actor_latent=false: trains and evaluates on the readout's positions without z
    no_z = tmp_path / "no_z"
    train(_image_cfg(*tiny_run(30), "obs.actor_latent=false", "trainer.demo_steps=0",
                     "trainer.warmup_steps=20", common=common), no_z)  # fmt: skip
    assert ev(name="eval_no_z", at=no_z)["trials"] == 1
    for bad, msg in (
        ("obs.readout_train=pixels", "obs.readout_train='pixels'; allowed: latent, truth"),
        ("obs.readout_noise=0.01", "obs.readout_noise=0.01 needs obs.readout_train=truth"),
        ("obs.readout_noise=-1", "obs.readout_noise=-1 must be a number >= 0"),
    ):
        with pytest.raises(UsageError, match=re.escape(msg)):
            train(_image_cfg(*tiny_run(30), bad, common=common), tmp_path / "bad")


def test_a_collection_too_small_for_the_readout_is_a_usage_error(tmp_path):
    from rmpl.env import TaskConfig
    from rmpl.perception.readout import resolve_readout
    from rmpl.vision.collect import collect_brownian
    from rmpl.vision.dataset import save_dataset
    from rmpl.vision.vae import BetaVAE, save_vae

    data = collect_brownian(TaskConfig(pixels=True), rmp={"baseline": True}, size=8,
                            episode_length=4, seed=0, progress=False)  # fmt: skip
    save_dataset(data, tmp_path / "dataset")
    vae = BetaVAE(64, 16).eval()
    save_vae(tmp_path / "vae.pt", vae, {})
    with pytest.raises(UsageError, match=r"obs.readout=true: .*dataset: readout goal: .* too few"):
        resolve_readout(str(tmp_path / "vae.pt"), vae, (1,), 1)
    assert not (tmp_path / "readout_n1_s1.pt").exists()  # nothing half-written
    # the error names the setting that asked for the readout (a padded deployment refits one)
    from rmpl.eval import padded_readout

    state, one_slot = {"vae": {"path": str(tmp_path / "vae.pt")}}, SimpleNamespace(num_slots=1)
    with pytest.raises(UsageError, match=r"^obs.deploy.source=padded: .*dataset: readout goal"):
        padded_readout(state, vae, one_slot)
    (tmp_path / "readout_n1_s1_ordered.pt").write_text("not a readout")
    with pytest.raises(UsageError, match=r"^obs.deploy.source=padded: .* cannot be read"):
        padded_readout(state, vae, one_slot)


def test_padding_sources_map_empty_slots_to_present_obstacles():
    """The padded readout's labels (obs.deploy.source=padded): each empty slot a copy of a present
    obstacle, cycling (repeat) or in the slots' order along the segment (ordered)."""
    from rmpl.perception.readout import padded_labels
    from rmpl.perception.slots import ordered_sources, padding_sources

    active = torch.tensor([[1, 0, 0], [1, 1, 0], [1, 1, 1], [0, 0, 0]], dtype=torch.bool)
    assert ordered_sources(active).tolist() == [[0, 0, 0], [0, 0, 1], [0, 1, 2], [0, 1, 2]]
    assert padding_sources(active).tolist() == [[0, 0, 0], [0, 1, 0], [0, 1, 2], [0, 1, 2]]
    pos = torch.arange(36, dtype=torch.float32).view(4, 3, 3)
    got = padded_labels(pos, active, "ordered")
    assert torch.equal(got[1], torch.stack([pos[1, 0], pos[1, 0], pos[1, 1]]))
    assert torch.equal(got[3], pos[3])  # no obstacle: as it is
    with pytest.raises(ValueError, match="readout padding"):
        padded_labels(pos, active, "nearest")


def test_perceived_obstacles_feed_the_collision_leaf(tmp_path):
    """eval.collision_leaf=perceived: the tree's collision leaf reads spheres at the readout's
    positions (``obstacles_perceived``), not the simulator's obstacles; the leaf's logged
    output is the one the tree computes from those spheres."""
    from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES, SHAPES, TaskConfig
    from rmpl.perception.readout import PerceivedObstacles
    from rmpl.stack import make_stack
    from rmpl.vision.vae import BetaVAE

    torch.manual_seed(0)
    vae = BetaVAE(64, 16).eval()
    z, goal, obst, mask, groups, _ = _synthetic(600, d=16)
    ro = fit_readout(z, goal, obst, mask, (1,), 1, groups)
    task = TaskConfig(pixels=True, horizon=5)
    rmp = {"baseline": True, "collision": True}
    kw = dict(obs=READOUT, vae=vae, readout=ro, perceived_radius=0.05)
    env = make_stack(task, rmp=rmp, **kw)
    assert env.transform[0].obstacles_key == "obstacles_perceived"
    td = env.rollout(3)
    per = td["obstacles_perceived"].unflatten(-1, (MAX_OBSTACLES, OBSTACLE_FEATURES))
    assert torch.equal(per[..., 0, 1:4], td["obstacles_hat"])
    assert torch.all(per[..., 0, 0] == 1) and torch.all(per[..., 1:, :] == 0)
    assert torch.all(per[..., 0, 4:7] == 0.05) and torch.all(
        per[..., 0, 7 + SHAPES.index("sphere")] == 1
    )
    tree = env.transform[0].rmpflow
    for i in range(3):
        q, qd, g, a = (td[k][i].double() for k in ("q", "qd", "goal_pos", "action"))
        seen = tree(q, qd, g, a.clamp(-1, 1), td["obstacles_perceived"][i].double())["collision"]
        true = tree(q, qd, g, a.clamp(-1, 1), td["obstacles"][i].double())["collision"]
        assert torch.allclose(td["next", "rmp", "collision"][i].double(), seen, atol=1e-5)
        if i == 0:
            assert not torch.allclose(seen, true, atol=1e-5)  # the readout is not the truth
    # a depth margin reaches the leaf's spheres too: 5 on the camera's ray through the reading
    deep = make_stack(task, rmp=rmp, reading=Reading(depth_margin=0.05), **kw).rollout(1)
    rows = deep["obstacles_perceived"][0].view(-1, OBSTACLE_FEATURES)
    assert rows.shape[0] == 5 and torch.all(rows[:, 0] == 1)
    assert torch.allclose(rows[2, 1:4], deep["obstacles_hat"][0], atol=1e-6)
    with pytest.raises(ValueError, match="perceived obstacles need a readout"):
        make_stack(task, rmp={"baseline": True}, **kw)
    with pytest.raises(ValueError, match="perceived obstacles"):
        PerceivedObstacles(1, 0.0)


def _segment_distance(p, a, b):
    """Distance from points p (k, 3) to the segment [a, b] (the capsule's axis), numerically."""
    t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


def test_a_depth_margin_stretches_each_perceived_sphere_along_the_camera_ray():
    """obs.deploy.depth_margin: each slot's sphere becomes a row of spheres on the line from the camera
    through the perceived position, out to +-L; the distance to the row is the capsule's distance
    to within the docstring's 0.032 radius, and never less; L = 0 is the single sphere."""
    from tensordict import TensorDict

    from rmpl.env.scene import Arena
    from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES, SHAPES
    from rmpl.perception.readout import PerceivedObstacles
    from rmpl.rmp.collision import obstacle_distance

    hat = torch.tensor([[0.5, 0.1, 0.35, 0.4, -0.2, 0.5]])
    one = PerceivedObstacles(2, 0.06)._call(TensorDict({"obstacles_hat": hat}, [1]))
    rows = one["obstacles_perceived"].view(MAX_OBSTACLES, OBSTACLE_FEATURES)
    assert torch.equal(rows[:2, 1:4], hat.view(2, 3)) and torch.all(rows[2] == 0)
    L, r = 0.07, 0.06
    tr = PerceivedObstacles(2, r, depth_margin=L)
    assert tr.per_slot == 2 * 3 + 1  # ceil(2 L / r) = 3 on either side of p_hat
    out = tr._call(TensorDict({"obstacles_hat": hat}, [1]))["obstacles_perceived"].view(-1, 10)
    assert out.shape[0] == 14 and torch.all(out[:, 0] == 1) and torch.all(out[:, 4:7] == r)
    assert torch.all(out[:, 7 + SHAPES.index("sphere")] == 1)
    cam = np.asarray(Arena.FRONT_CAM_POS)
    rng = np.random.default_rng(0)
    for s in range(2):
        c = out[7 * s : 7 * s + 7, 1:4].double().numpy()
        p = hat.view(2, 3)[s].double().numpy()
        u = (p - cam) / np.linalg.norm(p - cam)
        assert np.allclose(np.cross(c - cam, u), 0, atol=1e-6)  # on the camera's ray through p
        assert np.allclose((c - p) @ u, np.linspace(-L, L, 7), atol=1e-6)
        assert np.allclose(c[3], p, atol=1e-7)
        pts = p + rng.uniform(-0.2, 0.2, size=(400, 3))
        d, _ = obstacle_distance(pts, out[7 * s : 7 * s + 7].double().numpy())
        row = d.min(axis=1)
        capsule = _segment_distance(pts, p - L * u, p + L * u) - r
        assert np.all(row >= capsule - 1e-6) and np.all(row <= capsule + 0.032 * r)  # float32
        assert np.abs(row - capsule).max() > 1e-4  # the ripple is real, and inside the bound
    with pytest.raises(ValueError, match="depth margin -0.01"):
        PerceivedObstacles(1, 0.06, depth_margin=-0.01)


def test_clearance_on_the_readout_measures_the_arm_to_spheres_at_its_positions():
    """obs.obstacle_features=clearance with a readout: the actor's observation carries the goal
    read off z, its offset from the hand, and the clearance to spheres of clearance_radius at
    the readout's obstacle positions (not the slots); a larger radius means less clearance."""
    from rmpl.env import TaskConfig
    from rmpl.obs import ClearanceFeatures
    from rmpl.stack import make_stack
    from rmpl.vision.vae import BetaVAE

    torch.manual_seed(0)
    vae = BetaVAE(64, 16).eval()
    z, goal, obst, mask, groups, _ = _synthetic(600, d=16)
    ro = fit_readout(z, goal, obst, mask, (1, 2, 3), 3, groups)
    task = TaskConfig(pixels=True, horizon=5, num_obstacles=2)
    kw = dict(rmp={"baseline": True}, vae=vae, readout=ro)

    def clearance(radius):
        return ObsSettings(kind="vision", readout=True, obstacle_features="clearance",
                           clearance_radius=radius)  # fmt: skip

    env = make_stack(task, obs=clearance(0.05), **kw)
    assert env.observation_spec["observation"].shape[-1] == 20 + 16 + 3 + 3 + 24
    td = env.rollout(3)
    keys = sorted(["q", "qd", "ee_pos", "ee_vel", "z", "goal_hat", "goal_hat_rel",
                   "obstacle_clearance"])  # fmt: skip
    assert torch.equal(td["observation"], torch.cat([td[k] for k in keys], -1))
    clr = ClearanceFeatures()
    seen = td["obstacles_seen"].unflatten(-1, (3, 10))
    assert torch.equal(seen[..., 1:4], td["obstacles_hat"].unflatten(-1, (3, 3)))
    assert torch.all(seen[..., 4:7] == 0.05)
    for i in range(3):
        want = clr.features(td["q"][i].double().numpy(), td["obstacles_seen"][i].double().numpy())
        assert np.allclose(td["obstacle_clearance"][i].numpy(), want, atol=1e-5)
        true = clr.features(td["q"][i].double().numpy(), td["obstacles"][i].double().numpy())
        assert not np.allclose(want, true, atol=1e-3)  # measured to the readout, not the truth
    big = make_stack(task, obs=clearance(0.08), **kw).rollout(1)
    c_small = td["obstacle_clearance"][0].view(-1, 4)[:, 0]
    c_big = big["obstacle_clearance"][0].view(-1, 4)[:, 0]
    near = c_small < 0.45
    assert near.any() and torch.allclose(c_big[near], c_small[near] - 0.03, atol=1e-5)
    with pytest.raises(UsageError, match="obs.clearance_radius=0.0 must be a number > 0"):
        clearance(0.0)
    with pytest.raises(UsageError, match="needs obs.readout=true"):
        ObsSettings(kind="vision", obstacle_features="clearance")


def test_the_depth_margin_is_the_runs_deployment_setting(tmp_path):
    """obs.deploy.depth_margin (the run's, from its stored config) stretches the spheres a
    clearance run's actor measures itself to along the camera's ray: 0 is the sphere itself
    (the same trials as a run stored before the setting existed), a large one changes what the
    actor does."""
    from rmpl.eval import run_eval
    from rmpl.train import train

    common = (*_tiny_vae_with_collection(tmp_path), "obs.obstacle_features=clearance")
    run = tmp_path / "run"
    train(_image_cfg(*tiny_run(30), "trainer.warmup_steps=20", "trainer.demo_steps=0",
                     common=common), run)  # fmt: skip

    def trials(at, name):
        res = run_eval(_image_cfg("eval.trials=2", f"run={at}", common=common), tmp_path / name)
        return res, [(t["final_dist"], t["path_length"]) for t in res["per_trial"]]

    own, own_trials = trials(run, "own")
    assert own["deploy"]["depth_margin"] == 0.0
    # a run from before obs.deploy existed: deployed on the readout of every image, no margin
    from rmpl.train import load_checkpoint

    old = with_deploy(run, tmp_path / "old")
    state = load_checkpoint(old / "checkpoint.pt")
    del state["config"]["obs"]["deploy"]
    torch.save(state, old / "checkpoint.pt")
    before, before_trials = trials(old, "old")
    deploy = lambda r: {k: r["deploy"][k] for k in ("source", "hold", "depth_margin")}  # noqa: E731
    assert before_trials == own_trials and deploy(before) == deploy(own)
    deep, deep_trials = trials(with_deploy(run, tmp_path / "deep", depth_margin=0.3), "deep")
    assert deep["deploy"]["depth_margin"] == 0.3 and deep_trials != own_trials
    bad = with_deploy(run, tmp_path / "bad", depth_margin=-0.05)
    with pytest.raises(UsageError, match=re.escape("obs.deploy.depth_margin=-0.05 must be")):
        trials(bad, "bad")
