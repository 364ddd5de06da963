"""rmpl.perception.set_cnn: the network, its fit, the held first reading, and obs.deploy.source=set_cnn."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from smoke import compose_cfg, tiny_run
from tensordict import TensorDict

from rmpl.errors import UsageError
from rmpl.perception.readout import LatentReadoutTransform
from rmpl.perception.set_cnn import SetPerception, fit_perception


def _net(slots=3, size=64, seed=0):
    torch.manual_seed(seed)
    mean = torch.tensor([0.5, 0.0, 0.3]).expand(1 + slots, 3)
    return SetPerception(size, slots, mean, torch.full((1 + slots, 3), 0.2)).eval()


def _images(n, size=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (n, size, size, 3), generator=g, dtype=torch.uint8)


def test_the_network_reads_images_into_a_goal_and_slots_and_round_trips(tmp_path):
    net = _net()
    goal, obst = net(_images(2))
    assert goal.shape == (2, 3) and obst.shape == (2, 9) and net.num_slots == 3
    g1, o1 = net(_images(2)[1])  # an unbatched image reads as row 1 of the batch
    assert g1.shape == (3,) and torch.allclose(o1, obst[1], atol=1e-5)
    net.save(tmp_path / "p.pt", {"note": 1})
    back = SetPerception.load(tmp_path / "p.pt")
    assert torch.equal(back(_images(2))[1], obst)
    with pytest.raises(ValueError, match="cannot be read"):
        SetPerception.load(tmp_path / "missing.pt")
    torch.save({"format": "something else"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="is not a set perception"):
        SetPerception.load(tmp_path / "other.pt")


def test_the_fit_places_a_rendered_sphere_and_reports_held_out_errors():
    """On a rendered scene with known labels, the fitted CNN places the sphere far better on
    held-out images than the labels' spread (what predicting their mean would miss by)."""
    from rmpl.vision.toy_scene import render_sphere_dataset

    d = render_sphere_dataset(800, image_size=32, seed=0, checker=False)
    data = {k: d[k] for k in ("pixels", "goal_pos", "obstacles_pos", "obstacle_mask")}
    net, m = fit_perception(data, slots=1, epochs=30, lr=3e-3, batch_size=64, progress=False)
    spread = 100 * float(d["obstacles_pos"][:, 0].std(0).norm())  # cm
    assert m["held_images"] == 160 and m["train_images"] == 640  # 20% of the scenes held out
    assert m["by_count"]["1"]["miss_rms_cm"] < 0.5 * spread
    # one slot, one obstacle: the phantom of the slot is the miss of the obstacle
    assert m["by_count"]["1"]["phantom_rms_cm"] == pytest.approx(m["by_count"]["1"]["miss_rms_cm"])
    assert m["goal_rms_cm"] < 100 * float(d["goal_pos"].std(0).norm())
    goal, obst = net(d["pixels"][:4])
    assert goal.shape == (4, 3) and obst.shape == (4, 3)


def test_the_fit_can_start_from_a_vae_encoder():
    """init_trunk loads a beta-VAE encoder's weights into the conv stack: with a zero learning
    rate its parameters are still the encoder's after the fit (batch-norm statistics move with
    the data); without it they are fresh."""
    from rmpl.vision.toy_scene import render_sphere_dataset
    from rmpl.vision.vae import BetaVAE

    d = render_sphere_dataset(100, image_size=32, seed=0, checker=False)
    data = {k: d[k] for k in ("pixels", "goal_pos", "obstacles_pos", "obstacle_mask")}
    torch.manual_seed(3)
    vae = BetaVAE(32, 4)
    enc = dict(vae.encoder.named_parameters())
    kw = dict(slots=1, epochs=1, lr=0.0, batch_size=32, progress=False)
    net, _ = fit_perception(data, init_trunk=vae.encoder.state_dict(), **kw)
    got = dict(net.trunk.named_parameters())
    assert got.keys() == enc.keys() and all(torch.equal(got[k], enc[k]) for k in enc)
    fresh, _ = fit_perception(data, **kw)
    convs = [k for k, p in enc.items() if p.dim() > 1]  # batch-norm starts at 1 and 0 either way
    assert convs and not any(
        torch.equal(dict(fresh.trunk.named_parameters())[k], enc[k]) for k in convs
    )


def test_the_weights_digest_tells_encoders_apart_by_value_name_and_shape():
    from rmpl.perception.set_cnn import weights_digest

    st = {"a.weight": torch.arange(6.0).reshape(2, 3), "a.bias": torch.zeros(2)}
    d = weights_digest(st)
    assert weights_digest({k: v.clone() for k, v in reversed(st.items())}) == d
    changed = dict(st, **{"a.bias": torch.tensor([0.0, 1e-6])})
    assert weights_digest(changed) != d
    assert weights_digest({"b.weight": st["a.weight"], "a.bias": st["a.bias"]}) != d
    assert weights_digest(dict(st, **{"a.weight": st["a.weight"].reshape(3, 2)})) != d


def test_the_transform_reads_the_image_and_holds_the_first_reading():
    net = _net(slots=2)
    a, b = _images(1, seed=1)[0], _images(1, seed=2)[0]
    x = torch.tensor([0.4, 0.1, 0.5])

    def td(img):
        return TensorDict({"pixels": img, "ee_pos": x}, [])

    held = LatentReadoutTransform(net, hold=True)
    assert held.in_keys[0] == "pixels"
    first = held._reset(td(a), td(a))
    later = held._call(td(b))
    want_goal, want_obst = net(a)
    assert torch.equal(first["obstacles_hat"], want_obst)
    assert torch.equal(later["obstacles_hat"], want_obst)  # held: not b's reading
    assert torch.allclose(later["goal_hat_rel"], want_goal - x)
    free = LatentReadoutTransform(net)
    assert torch.equal(free._call(td(b))["obstacles_hat"], net(b)[1])
    assert not torch.equal(net(b)[1], want_obst)


def test_the_start_miss_is_the_set_error_of_the_slots():
    """readout_obstacle_miss_start: each present obstacle to its nearest slot, whatever the
    slots' order; the slot-wise error of the same reading is not."""
    from rmpl.env.task import MAX_OBSTACLES, OBSTACLE_FEATURES
    from rmpl.rollout import readout_errors, readout_miss, readout_offsets

    ob = torch.zeros(MAX_OBSTACLES, OBSTACLE_FEATURES)
    ob[0, :4] = torch.tensor([1.0, 0.5, 0.0, 0.3])
    ob[1, :4] = torch.tensor([1.0, 0.4, 0.2, 0.3])
    hat = torch.tensor([[0.41, 0.2, 0.3], [9.0, 9.0, 9.0], [0.5, 0.03, 0.3]])

    def td(h):
        return TensorDict({"obstacles": ob.flatten(), "obstacles_hat": h.flatten(),
                           "goal_hat": torch.zeros(3), "goal_pos": torch.zeros(3)}, [])  # fmt: skip

    assert readout_miss(td(hat)) == pytest.approx((0.03 + 0.01) / 2)
    # the vectors from each obstacle to its nearest slot: slot 2 for obstacle 0, slot 0 for 1
    assert readout_offsets(td(hat)) == pytest.approx(np.array([[0.0, 0.03, 0.0], [0.01, 0.0, 0.0]]))
    assert readout_miss(td(hat[[2, 0, 1]])) == pytest.approx(0.02)
    assert readout_errors(td(hat))[1] > 1.0  # slot 0 is read as the second obstacle
    ob[:, 0] = 0
    assert readout_miss(td(hat)) is None and readout_offsets(td(hat)) is None


def test_a_collection_of_one_image_per_scene_with_given_counts():
    from omegaconf import OmegaConf

    from rmpl.settings import task_config
    from rmpl.vision.collect import collect_brownian
    from rmpl.vision.train_vae import scene_ids

    cfg = compose_cfg("debug=smoke")
    task = task_config(OmegaConf.to_container(cfg.env, resolve=True), pixels=True)
    rmp = OmegaConf.to_container(cfg.rmp, resolve=True)
    data = collect_brownian(task, rmp=rmp, size=8, episode_length=1, seed=3, counts=[2],
                            progress=False)  # fmt: skip
    assert data["num_obstacles"].tolist() == [2] * 8
    assert len(set(scene_ids(data["goal_pos"]).tolist())) == 8  # a new scene per image
    with pytest.raises(ValueError, match="obstacle counts"):
        collect_brownian(task, rmp=rmp, size=2, episode_length=1, seed=3, counts=[4])


def test_eval_reads_the_set_perception_the_run_deploys(tmp_path, monkeypatch):
    """A clearance run trained with obs.deploy.source=set_cnn is evaluated on the set CNN with no
    evaluation flag: the perception is collected and fitted once into outputs/perception (smoke
    budgets, from the training run's env), then reused; the perceived leaf reads it too; the CNN
    settings come from the run's obs.deploy.cnn, and bad ones are one-line usage errors."""
    from test_readout import _image_cfg, _tiny_vae_with_collection, with_deploy

    from rmpl.eval import run_eval
    from rmpl.train import train

    monkeypatch.chdir(tmp_path)  # the cache lives under ./outputs/perception
    common = (*_tiny_vae_with_collection(tmp_path), "obs.obstacle_features=clearance")
    run = tmp_path / "run"
    train(_image_cfg(*tiny_run(30), "trainer.warmup_steps=20", "trainer.demo_steps=0",
                     "env.obstacle_shapes=[cuboid,sphere]", "obs.deploy.source=set_cnn",
                     "obs.deploy.hold=true", "obs.deploy.cnn.init=fresh", common=common), run)  # fmt: skip

    def ev(at=run, *extra, name):
        return run_eval(_image_cfg("eval.trials=2", f"run='{at}'", *extra, common=common),
                        tmp_path / name)  # fmt: skip

    res = ev(name="cnn")
    assert res["deploy"]["source"] == "set_cnn" and res["deploy"]["hold"] and res["trials"] == 2
    assert all(t["readout_obstacle_miss_start"] > 0 for t in res["per_trial"])
    (note,) = res["perception"]
    where = Path(note.removeprefix("the set CNN "))
    assert (tmp_path / where / "model.pt").exists()
    metrics = json.loads((tmp_path / where / "metrics.json").read_text())
    assert metrics["settings"]["scenes"] == 40 and metrics["settings"]["counts"] == [1]
    # the training run's shapes (as for C: the cylinder stays unseen), not the evaluation's three
    assert metrics["settings"]["obstacle_shapes"] == ["cuboid", "sphere"]
    assert metrics["collect_s"] > 0 and metrics["train_s"] > 0  # the results' compute line
    stamp = (tmp_path / where / "model.pt").stat().st_mtime_ns
    # a final number keeps the models' metrics in docs/data (a VAE outside outputs/ is left out)
    final = tmp_path / "sweeps" / "rpl_single" / "seed=0"
    shutil.copytree(run, final, ignore=shutil.ignore_patterns("eval_*.json"))
    ev(final, "eval.scenes=test", "eval.archive=true", name="final")  # smoke keeps none
    kept = tmp_path / "docs" / "data"
    named = json.loads((kept / "runs" / "rpl_single" / "seed=0" / "pretrained.json").read_text())
    assert named == {"perception": Path(*where.parts[1:]).as_posix()}
    assert (kept / "pretrain" / named["perception"] / "metrics.json").read_text() == (
        tmp_path / where / "metrics.json"
    ).read_text()
    again = ev(name="again")
    assert (tmp_path / where / "model.pt").stat().st_mtime_ns == stamp  # reused, not refitted
    assert [t["final_dist"] for t in again["per_trial"]] == [
        t["final_dist"] for t in res["per_trial"]
    ]
    leaf = ev(run, "eval.collision_leaf=perceived", name="leaf")
    assert leaf["collision_leaf"] == "perceived" and leaf["deploy"]["source"] == "set_cnn"
    # privileged positions: the simulator's positions; the CNN is not even loaded
    truth = ev(run, "eval.privileged=positions", name="truth")
    assert truth["privileged"] == "positions" and "perception" not in truth
    # started from the run's VAE encoder (obs.deploy.cnn.init=vae, the default): a perception
    # of its own on the same collection
    vae_run = with_deploy(run, tmp_path / "vae_run", cnn={"scenes": 40, "epochs": 1, "seed": 1,
                                                         "init": "vae"})  # fmt: skip
    vae_init = ev(vae_run, name="vae")
    where_vae = Path(vae_init["perception"][0].removeprefix("the set CNN "))
    assert where_vae != where
    m_vae = json.loads((tmp_path / where_vae / "metrics.json").read_text())
    vae_dir = json.loads((run / "vae.json").read_text())["path"]
    assert m_vae["settings"]["init"] == Path(vae_dir).parent.name
    assert m_vae["collection"] == metrics["collection"] and "init" not in metrics["settings"]
    assert "init_digest" not in metrics and len(m_vae["init_digest"]) == 16
    # the VAE pretrained again under the same name: its old CNN is not reused but fitted again
    from rmpl.vision.vae import load_vae, save_vae

    vae, meta = load_vae(vae_dir)
    with torch.no_grad():
        next(vae.encoder.parameters()).add_(0.01)
    save_vae(vae_dir, vae, meta)
    stamp_vae = (tmp_path / where_vae / "model.pt").stat().st_mtime_ns
    assert ev(vae_run, name="vae2")["perception"] == vae_init["perception"]
    m_vae2 = json.loads((tmp_path / where_vae / "metrics.json").read_text())
    assert m_vae2["init_digest"] != m_vae["init_digest"]
    assert (tmp_path / where_vae / "model.pt").stat().st_mtime_ns != stamp_vae
    stamp_vae = (tmp_path / where_vae / "model.pt").stat().st_mtime_ns
    ev(vae_run, name="vae3")
    assert (tmp_path / where_vae / "model.pt").stat().st_mtime_ns == stamp_vae  # now it matches
    for cnn, msg in (({"scenes": 5}, "obs.deploy.cnn.scenes=5 must be an integer >= 10"),
                     ({"epochs": 0}, "obs.deploy.cnn.epochs=0 must be an integer >= 1"),
                     ({"init": "imagenet"}, "obs.deploy.cnn.init='imagenet'; allowed: fresh, vae")):  # fmt: skip
        bad = with_deploy(run, tmp_path / f"bad_{next(iter(cnn))}", cnn={**metrics_cnn(), **cnn})
        with pytest.raises(UsageError, match=re.escape(msg)):
            ev(bad, name="bad")


def metrics_cnn() -> dict:
    return {"scenes": 40, "epochs": 1, "seed": 1, "init": "fresh"}
