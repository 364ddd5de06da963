"""Episode recordings (Rerun), the replay CLI and episode videos, on real episodes.

Recordings are read back with Rerun's own reader (``rerun.chunk.RrdReader`` via
:func:`rmpl.viz.read_rrd`) and compared with what the env produced.
"""

import copy
import json
import os
import subprocess
import sys
import warnings

import mujoco
import numpy as np
import pytest
import torch
from torchrl.envs.utils import step_mdp

from rmpl.env import TaskConfig
from rmpl.rollout import EpisodeStats, base_env_of
from rmpl.stack import make_stack
from rmpl.video import EpisodeVideo, mp4_backend, write_video
from rmpl.viz import EpisodeRecorder, read_rrd, sidecar_path

HORIZON = 30
LINKS = [f"panda_link{i}" for i in range(8)]


def make_test_env(seed: int = 0):
    cfg = TaskConfig(num_obstacles=1, horizon=HORIZON, image_size=64, pixels=True)
    return make_stack(cfg, rmp={"baseline": True}, seed=seed)


def residual(t: int) -> torch.Tensor:
    """A fixed, non-trivial residual sequence (the same in every run)."""
    return (0.6 * torch.sin(torch.arange(7, dtype=torch.float32) + 0.3 * t)).clamp(-1, 1)


def run(env, seed: int, hooks=(), on_td=None):
    """One episode on scene ``seed``; returns (EpisodeStats result, [td after each step])."""
    base = base_env_of(env)
    env.set_seed(seed)
    td = env.reset()
    stats = EpisodeStats(base, need_geometry=False)
    stats.start(td)
    for h in hooks:
        h.start(td)
    tds = []
    t = 0
    while True:
        td["action"] = residual(t)
        td = env.step(td)
        stats.step(td)
        for h in hooks:
            h.step(td)
        if on_td is not None:
            on_td(td)
        tds.append(td.clone())
        t += 1
        if bool(td["next", "done"]):
            break
        td = step_mdp(td)
    return stats.result(), tds


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    env = make_test_env()
    base = base_env_of(env)
    out = tmp_path_factory.mktemp("run") / "recordings" / "ep000.rrd"
    rec = EpisodeRecorder(out, env, meta={"seed": 1}, flush_every=7)  # several partial flushes
    xpos, xquat = (
        [],
        [],
    )  # MuJoCo's link poses after every step, to compare with the logged transforms
    ids = [base.physics.model.name2id(f"panda/{ln}", "body") for ln in LINKS]

    def grab(td):
        xpos.append(base.physics.data.xpos[ids].copy())
        xquat.append(base.physics.data.xquat[ids].copy())  # w, x, y, z

    result, tds = run(env, 1, hooks=[rec], on_td=grab)
    rec.finish(result)
    data = read_rrd(out)
    yield dict(
        env=env,
        base=base,
        path=out,
        result=result,
        tds=tds,
        xpos=xpos,
        data=data,
        rec=rec,
        xquat=xquat,
    )
    env.close()


def rows(data, entity, component):
    return data["/" + entity][component]


def test_entities_exist(recorded):
    d = recorded["data"]
    base = recorded["base"]
    for ln in LINKS:
        assert f"/world/robot/{ln}" in d
    meshes = [e for e in d if e.startswith("/world/robot/") and "Mesh3D:vertex_positions" in d[e]]
    boxes = [e for e in d if e.startswith("/world/robot/") and "Boxes3D:half_sizes" in d[e]]
    assert len(meshes) == 9  # link0..7 + the hand, fused into panda_link7 by MuJoCo
    assert all(e.startswith("/world/robot/panda_link7/") for e in boxes) and boxes  # fingers
    for ent in (
        "world/goal", "world/goal/radius", "world/ee", "world/ee/path", "camera/rgb",
        "reward/collide", "reward/goal", "reward/dist", "reward/ctrl", "reward/return",
        "rmp/qdd", "rmp/reactive", "rmp/baseline", "rmp/joint_limit", "rmp/baseline_task",
        "world/rmp/qdd", "world/rmp/reactive", "world/rmp/baseline", "world/rmp/joint_limit",
        "outcome", "events", "action/residual",
    ):  # fmt: skip
        assert "/" + ent in d, ent
    (shape, pos, he) = base.task.active_obstacles[0]
    ent = f"world/obstacles/0_{shape}"
    comp = {"cuboid": "Boxes3D", "sphere": "Ellipsoids3D", "cylinder": "Cylinders3D"}[shape]
    assert any(c.startswith(comp) for c in d["/" + ent])
    np.testing.assert_allclose(rows(d, ent, "Transform3D:translation")[0][1][0], pos, atol=1e-6)
    if shape != "cylinder":
        np.testing.assert_allclose(rows(d, ent, f"{comp}:half_sizes")[0][1][0], he, atol=1e-6)
    goal = rows(d, "world/goal", "Points3D:positions")[0][1][0]
    np.testing.assert_allclose(goal, base.task.goal_pos, atol=1e-6)
    radius = rows(d, "world/goal/radius", "Ellipsoids3D:half_sizes")[0][1][0]
    np.testing.assert_allclose(radius, [base.task.cfg.goal_radius] * 3, atol=1e-7)
    text = rows(d, "outcome", "TextDocument:text")[0][1][0]
    assert recorded["result"]["outcome"] in text


def test_logged_steps_equal_episode_length(recorded):
    d, n = recorded["data"], recorded["result"]["length"]
    assert n == len(recorded["tds"]) > 5
    reward_steps = [t for t, _ in rows(d, "reward/total", "Scalars:scalars")]
    assert reward_steps == list(range(1, n + 1))
    ee_steps = [t for t, _ in rows(d, "world/ee", "Points3D:positions")]
    assert ee_steps == list(range(0, n + 1))
    leaf_steps = [t for t, _ in rows(d, "world/rmp/qdd", "Arrows3D:vectors")]
    assert leaf_steps == list(range(0, n))
    side = json.loads(sidecar_path(recorded["path"]).read_text())
    assert side["steps"] == n and side["result"]["outcome"] == recorded["result"]["outcome"]
    assert side["meta"] == {"seed": 1}


def test_logged_state_equals_env(recorded):
    d, tds = recorded["data"], recorded["tds"]
    env_ee = [tds[0]["ee_pos"].numpy()] + [td["next", "ee_pos"].numpy() for td in tds]
    logged_ee = [np.asarray(v[0], np.float32) for _, v in rows(d, "world/ee", "Points3D:positions")]
    np.testing.assert_array_equal(np.stack(logged_ee), np.stack(env_ee))
    # link frames: Pinocchio FK of the logged q == MuJoCo's body poses after each step
    for i, ln in enumerate(LINKS):
        tr = rows(d, f"world/robot/{ln}", "Transform3D:translation")
        logged = np.array([v[0] for _, v in tr[1:]])
        np.testing.assert_allclose(logged, np.array(recorded["xpos"])[:, i], atol=2e-6)
        qs = rows(d, f"world/robot/{ln}", "Transform3D:quaternion")
        logged = np.array([v[0] for _, v in qs[1:]])  # x, y, z, w
        mj = np.array(recorded["xquat"])[:, i][:, [1, 2, 3, 0]]
        dots = np.abs(np.sum(logged * mj, axis=1))  # |<q1, q2>| = 1 for the same rotation
        np.testing.assert_allclose(dots, 1.0, atol=1e-6)
    # the camera image at each step is the observation
    imgs = rows(d, "camera/rgb", "Image:buffer")
    for k in (1, len(tds) // 2, len(tds)):
        img = np.asarray(imgs[k][1][0], np.uint8).reshape(64, 64, 3)
        np.testing.assert_array_equal(img, tds[k - 1]["next", "pixels"].numpy())
    # reward terms and return
    for name, key in (("dist", "r_dist"), ("goal", "r_goal"), ("collide", "r_collide")):
        got = [v[0] for _, v in rows(d, f"reward/{name}", "Scalars:scalars")]
        np.testing.assert_allclose(got, [float(td["next", "info", key]) for td in tds], rtol=1e-6)
    ret = [v[0] for _, v in rows(d, "reward/return", "Scalars:scalars")]
    assert ret[-1] == pytest.approx(recorded["result"]["return"], abs=1e-5)
    got = [v[0] for _, v in rows(d, "reward/ctrl", "Scalars:scalars")]
    np.testing.assert_allclose(got, [float(td["next", "r_ctrl"]) for td in tds], rtol=1e-6)


def test_rmp_arrows_are_task_space_accelerations(recorded):
    """Arrow / scale == J(q) qdd_leaf, checked against central differences of MuJoCo's FK."""
    d, tds, base = recorded["data"], recorded["tds"], recorded["base"]
    scale = recorded["rec"].arrow_scale
    model = base.physics.model.ptr
    data = mujoco.MjData(model)
    qadr, site = base.task._qadr, base.task._ee_id
    h = 1e-6

    def fk(q):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        return data.site_xpos[site].copy()

    arrows = rows(d, "world/rmp/reactive", "Arrows3D:vectors")
    origins = rows(d, "world/rmp/reactive", "Arrows3D:origins")
    checked = 0
    for k in (0, len(tds) // 2, len(tds) - 1):
        q = tds[k]["q"].numpy().astype(np.float64)
        for leaf in ("reactive", "qdd", "baseline"):
            v = tds[k]["next", "rmp", leaf].numpy().astype(np.float64)
            fd = (fk(q + h * v) - fk(q - h * v)) / (2 * h)
            got = np.asarray(rows(d, f"world/rmp/{leaf}", "Arrows3D:vectors")[k][1][0]) / scale
            np.testing.assert_allclose(got, fd, atol=1e-4 * max(1.0, np.abs(fd).max()))
            checked += np.linalg.norm(fd) > 1e-3
        np.testing.assert_allclose(origins[k][1][0], tds[k]["ee_pos"].numpy(), atol=1e-7)
    assert checked > 0 and len(arrows) == len(tds)
    joint = [v for _, v in rows(d, "rmp/qdd", "Scalars:scalars")]
    np.testing.assert_allclose(joint, [td["next", "rmp", "qdd"].numpy() for td in tds], rtol=1e-6)


def test_recording_does_not_change_trajectory(tmp_path):
    env = make_test_env()
    _, plain = run(env, 4)
    rec = EpisodeRecorder(tmp_path / "a.rrd", env)
    vid = EpisodeVideo(env, size=(48, 64), path=tmp_path / "a.gif")
    _, recorded = run(env, 4, hooks=[rec, vid])
    rec.finish({})
    vid.finish()
    env.close()
    assert len(plain) == len(recorded)
    for a, b in zip(plain, recorded):
        for key in ("q", "qd", "ee_pos", "pixels", "obstacles"):
            assert torch.equal(a["next", key], b["next", key]), key
        assert torch.equal(a["next", "reward"], b["next", "reward"])
    assert len(vid.frames) == len(recorded) + 1


def test_vae_reconstruction_leaves_the_vae_alone(tmp_path):
    from rmpl.vision.vae import BetaVAE

    torch.manual_seed(0)
    vae = BetaVAE(image_size=64, latent_dim=6)  # training mode, as a VAE being trained would be
    stats = copy.deepcopy(vae.state_dict())
    env = make_test_env()
    rec = EpisodeRecorder(tmp_path / "v.rrd", env, vae=vae)
    _, tds = run(env, 2, hooks=[rec])
    rec.finish({"outcome": "failure"})
    env.close()
    assert vae.training
    for k, v in vae.state_dict().items():
        assert torch.equal(v, stats[k]), k  # BatchNorm running statistics untouched
    d = read_rrd(tmp_path / "v.rrd")
    rec_imgs = rows(d, "camera/reconstruction", "Image:buffer")
    bars = rows(d, "camera/latent", "BarChart:values")
    assert len(rec_imgs) == len(bars) == len(tds) + 1
    ev = copy.deepcopy(vae).eval()
    with torch.no_grad():
        pix = tds[-1]["next", "pixels"].unsqueeze(0)
        mu = ev.encode(pix)[0]
        want = ev.decode(mu)[0].permute(1, 2, 0).mul(255).round().byte().numpy()
    got = np.asarray(rec_imgs[-1][1][0], np.uint8).reshape(64, 64, 3)
    assert np.abs(got.astype(int) - want.astype(int)).max() <= 1


# ---------------------------------------------------------------------- replay CLI
def replay(*args, env=None):
    e = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    e.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "rmpl.replay", *map(str, args)],
        capture_output=True, text=True, env=e, timeout=120,
    )  # fmt: skip


def test_replay_lists_and_prints_command_headless(recorded):
    run_dir = recorded["path"].parent.parent
    p = replay(run_dir)
    assert p.returncode == 0, p.stderr
    line = next(ln for ln in p.stdout.splitlines() if "ep000.rrd" in ln)
    assert recorded["result"]["outcome"] in line.split()
    assert str(recorded["result"]["length"]) in line.split()
    p = replay(run_dir, "--latest")
    assert p.returncode == 0, p.stderr
    cmd = p.stdout.strip().splitlines()[-1].split()
    assert os.path.basename(cmd[0]) in ("rerun", sys.executable.split("/")[-1])
    assert cmd[-1] == str(recorded["path"].resolve())
    p = replay(recorded["path"], "--open", "0")  # a single .rrd file
    assert p.returncode == 0 and cmd[-1] in p.stdout


def test_replay_bad_paths_exit_2(tmp_path, recorded):
    for args in (
        [tmp_path / "missing"],
        [tmp_path],  # no recordings below
        [sidecar_path(recorded["path"])],  # not an .rrd
        [recorded["path"].parent, "--open", "7"],
    ):
        p = replay(*args)
        assert p.returncode == 2, (args, p.stdout, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1 and p.stderr.startswith("rmpl.replay:")


# ---------------------------------------------------------------------- videos
def test_write_video_gif_round_trip(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (24, 32, 3), dtype=np.uint8) for _ in range(5)]
    out = write_video(frames, tmp_path / "v.gif", fps=10)
    with Image.open(out) as im:
        assert im.n_frames == 5 and im.size == (32, 24)
        assert im.info["duration"] == 100
    with pytest.raises(ValueError):
        write_video([frames[0], frames[0][:10]], tmp_path / "bad.gif")


def test_write_video_mp4_or_fallback(tmp_path):
    frames = [np.full((16, 16, 3), i * 40, np.uint8) for i in range(4)]
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        out = write_video(frames, tmp_path / "v.mp4")
    if mp4_backend() is None:
        assert out.suffix == ".gif" and any("imageio-ffmpeg" in str(x.message) for x in w)
    else:
        assert out.suffix == ".mp4"
    assert out.stat().st_size > 0


def test_episode_video_renders_side_camera(tmp_path):
    env = make_test_env()
    vid = EpisodeVideo(env, camera="side", size=(60, 80), path=tmp_path / "ep.gif")
    _, tds = run(env, 3, hooks=[vid])
    out = vid.finish()
    env.close()
    assert len(vid.frames) == len(tds) + 1
    assert all(f.shape == (60, 80, 3) and f.dtype == np.uint8 for f in vid.frames)
    assert not np.array_equal(vid.frames[0], vid.frames[-1])  # the arm moved
    assert vid.fps == pytest.approx(20.0)
    assert out is not None and out.exists()
