"""Moving obstacles (env.obstacle_motion=linear|random_walk): real MuJoCo, real rendering.

The arm is held still (zero joint acceleration on the base env), so whatever changes in the
front-camera image is the obstacle's doing.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from rmpl.env import ConfigError, TaskConfig, make_env, validate

ROOT = Path(__file__).resolve().parent.parent
CONF = str(ROOT / "conf")
DT = TaskConfig().control_dt


def _compose(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=list(overrides))


def _still(env, td, n):
    """n steps with qdd = 0; the obstacle slots' positions (n + 1, 3, 3) and images."""
    pos, pix = [td["obstacles"].view(3, 10)[:, 1:4].numpy().copy()], [td.get("pixels", None)]
    for _ in range(n):
        td["action"] = torch.zeros(7)
        td = env.step(td)["next"]
        pos.append(td["obstacles"].view(3, 10)[:, 1:4].numpy().copy())
        pix.append(td.get("pixels", None))
        assert not bool(td["done"]), "the episode ended (collision?) during a still-arm test"
    return td, np.asarray(pos, np.float64), pix


def _project(physics, points, size):
    """Pixel (row, col) of world points in the ``front`` camera (MuJoCo pinhole, fovy)."""
    cam = physics.model.name2id("front", "camera")
    c, R = physics.data.cam_xpos[cam], physics.data.cam_xmat[cam].reshape(3, 3)
    p = (np.asarray(points) - c) @ R  # camera frame: x right, y up, looking along -z
    f = 0.5 * size / np.tan(np.deg2rad(physics.model.cam_fovy[cam]) / 2)
    return np.stack([size / 2 - f * p[:, 1] / -p[:, 2], size / 2 + f * p[:, 0] / -p[:, 2]], 1)


def _region(physics, task, positions, size, pad=3):
    """Boolean image mask: the bounding box of obstacle 0's projected AABB over ``positions``."""
    he = task.active_obstacles[0][2]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * he
    px = np.concatenate([_project(physics, p + corners, size) for p in positions])
    r0, c0 = np.floor(px.min(0)).astype(int) - pad
    r1, c1 = np.ceil(px.max(0)).astype(int) + pad
    mask = np.zeros((size, size), bool)
    mask[max(r0, 0) : r1 + 1, max(c0, 0) : c1 + 1] = True
    return mask


def _moving(motion: str):
    """Two obstacles (state observations) moving at 5 cm/s with ``motion``."""
    return make_env(
        seed=1, num_obstacles=2, pixels=False, horizon=100, obstacle_motion=motion,
        obstacle_speed=(0.05, 0.05),
    )  # fmt: skip


@pytest.mark.parametrize("motion", ["linear", "random_walk"])
def test_obstacles_move_by_speed_times_dt_in_the_privileged_state(motion):
    env = _moving(motion)
    td = env.reset()
    n_active = len(env.task.active_obstacles)
    _, pos, _ = _still(env, td, 20)
    step = np.linalg.norm(np.diff(pos, axis=0), axis=-1)  # (20, 3 slots)
    np.testing.assert_allclose(step[:, :n_active], 0.05 * DT, rtol=1e-3)
    assert np.all(step[:, n_active:] == 0)  # unused slots stay zero
    # the moved pose is the MuJoCo pose (what collides and what the camera sees)
    for (ob, _, _), p in zip(env.task._active, pos[-1]):
        np.testing.assert_allclose(env.physics.bind(ob.geom).xpos, p, atol=1e-6)
    d = np.diff(pos[:, 0], axis=0)  # obstacle 0's displacement per step
    if motion == "linear":  # a constant velocity up to sign flips of its components (bounces)
        np.testing.assert_allclose(np.abs(d), np.abs(d[:1]).repeat(len(d), 0), atol=1e-6)
    else:  # the heading wanders every step
        assert np.all(np.linalg.norm(np.diff(d, axis=0), axis=1) > 1e-5)
    env.close()


def test_speed_is_drawn_from_the_range_and_constant_within_an_episode():
    env = make_env(
        seed=2, num_obstacles=3, pixels=False, horizon=100, obstacle_motion="linear",
        obstacle_speed=(0.02, 0.08),
    )  # fmt: skip
    speeds = []
    for s in range(4):
        env.set_seed(s)
        td = env.reset()
        n = len(env.task.active_obstacles)
        _, pos, _ = _still(env, td, 5)
        step = np.linalg.norm(np.diff(pos, axis=0), axis=-1)[:, :n] / DT
        assert np.all(np.ptp(step, axis=0) < 1e-4)
        speeds += list(step[0])
    assert min(speeds) >= 0.02 - 1e-4 and max(speeds) <= 0.08 + 1e-4
    assert np.ptp(speeds) > 0.01  # really drawn, not one value
    env.close()


def test_obstacles_bounce_inside_the_workspace_box():
    lo, hi = np.array(TaskConfig.workspace_low), np.array(TaskConfig.workspace_high)
    bounced = 0
    for seed in range(6):
        env = make_env(
            seed=seed, num_obstacles=1, pixels=False, horizon=200, obstacle_motion="linear",
            obstacle_speed=(0.6, 0.6),
        )  # fmt: skip
        td = env.reset()
        he = env.task.active_obstacles[0][2]
        pos = [td["obstacles"][1:4].numpy().astype(np.float64)]
        for _ in range(80):
            td["action"] = torch.zeros(7)
            td = env.step(td)["next"]
            pos.append(td["obstacles"][1:4].numpy().astype(np.float64))
            if bool(td["done"]):  # hit the still arm: fine, the pose so far is what counts
                break
        pos = np.asarray(pos)
        assert np.all(pos >= lo - 1e-6) and np.all(pos <= hi + 1e-6)
        assert np.all(pos[:, 2] - he[2] >= -1e-6)  # above the floor
        np.testing.assert_allclose(np.linalg.norm(np.diff(pos, axis=0), axis=1), 0.6 * DT, 1e-3)
        bounced += int(np.any(np.diff(np.sign(np.diff(pos, axis=0)), axis=0) != 0))  # v flipped
        env.close()
    assert bounced >= 3


def test_a_moving_obstacle_collides_at_its_moved_pose():
    """Aim obstacle 0 at the still hand: contact ends the episode; the static twin never does."""
    out = {}
    for motion in ("none", "linear"):
        env = make_env(
            seed=4, num_obstacles=1, pixels=False, horizon=200, obstacle_motion=motion,
            obstacle_speed=(0.3, 0.3),
        )  # fmt: skip
        td = env.reset()
        _, p, he = env.task.active_obstacles[0]
        ee = td["ee_pos"].numpy().astype(np.float64)
        env.task._obstacle_vel[0] = (ee - p) / np.linalg.norm(ee - p) * 0.3
        steps = None
        for k in range(60):
            td["action"] = torch.zeros(7)
            td = env.step(td)["next"]
            if bool(td["done"]):
                steps = k + 1
                break
        out[motion] = (steps, bool(td["info", "collided"]), np.linalg.norm(ee - p), he)
        env.close()
    assert out["none"][0] is None and not out["none"][1]
    steps, collided, dist, he = out["linear"]
    assert collided and steps is not None
    # it touches the arm no later than when its centre reaches the TCP, and not before it has
    # travelled the gap that the reset left (>= obstacle_clearance from every robot geom)
    assert TaskConfig.obstacle_clearance <= steps * 0.3 * DT <= dist + 0.3 * DT


def test_the_camera_sees_the_motion_only_in_the_obstacles_region():
    size = 64
    imgs, masks = {}, {}
    for motion in ("none", "linear", "random_walk"):
        env = make_env(
            seed=0, num_obstacles=1, image_size=size, horizon=100, obstacle_motion=motion,
            obstacle_speed=(0.2, 0.2),
        )  # fmt: skip
        td = env.reset()
        _, pos, pix = _still(env, td, 10)
        imgs[motion] = (pix[0].numpy().astype(int), pix[-1].numpy().astype(int))
        masks[motion] = _region(env.physics, env.task, pos[:, 0], size)
        env.close()
    a, b = imgs["none"]
    assert np.array_equal(a, b)  # static obstacles, still arm: not one pixel changes
    for motion in ("linear", "random_walk"):
        a, b = imgs[motion]
        changed = np.abs(a - b).sum(-1) > 0
        assert np.array_equal(a, imgs["none"][0])  # the same scene at reset
        assert changed[masks[motion]].sum() >= 10, motion
        assert not changed[~masks[motion]].any(), motion  # nothing else moved


def test_seeded_motion_is_reproducible():
    def run(seed):
        env = make_env(
            seed=seed, num_obstacles=2, image_size=32, horizon=100, obstacle_motion="random_walk",
            obstacle_speed=(0.02, 0.08),
        )  # fmt: skip
        td = env.reset()
        _, pos, pix = _still(env, td, 15)
        env.close()
        return pos, np.stack([p.numpy() for p in pix])

    (p1, i1), (p2, i2), (p3, _) = run(7), run(7), run(8)
    assert np.array_equal(p1, p2) and np.array_equal(i1, i2)
    assert not np.allclose(p1, p3)


def test_static_scene_stream_is_unchanged_by_the_motion_settings():
    """The motion draws do not shift the scenes: same seed, same start, goal and obstacles."""
    scenes = []
    for motion, speed in (("none", (0.0, 0.0)), ("linear", (0.02, 0.08))):
        env = make_env(seed=3, pixels=False, obstacle_motion=motion, obstacle_speed=speed)
        rows = []
        for _ in range(3):
            td = env.reset()
            rows.append(torch.cat([td["goal_pos"], td["obstacles"], td["q"]]).numpy())
        scenes.append(np.stack(rows))
        env.close()
    assert np.array_equal(*scenes)


@pytest.mark.parametrize(
    "motion, speed, word",
    [
        ("linear", (-0.1, 0.1), "env.obstacle_speed"),
        ("linear", (0.08, 0.02), "env.obstacle_speed"),
        ("none", (-0.1, 0.0), "env.obstacle_speed"),
        ("linear", (0.05,), "env.obstacle_speed"),
        ("linear", (0.0, 0.0), "moves nothing"),
        ("teleport", (0.0, 0.1), "env.obstacle_motion='teleport'"),
    ],
)
def test_bad_motion_settings_are_config_errors(motion, speed, word):
    with pytest.raises(ConfigError, match="allowed|must be") as e:
        validate(TaskConfig(obstacle_motion=motion, obstacle_speed=speed))
    assert word in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize(
    "args, word",
    [
        (["env.obstacle_motion=linear", "env.obstacle_speed=[-0.1,0.1]"], "env.obstacle_speed"),
        (["env.obstacle_motion=linear", "env.obstacle_speed=[0.08,0.02]"], "env.obstacle_speed"),
        (["env.obstacle_motion=spin"], "env.obstacle_motion"),
    ],
)
def test_cli_bad_motion_settings_are_one_line_and_exit_2(args, word, tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "rmpl.train", "experiment=rpl_single", "obs=state", "debug=smoke", *args,
         f"hydra.run.dir={tmp_path}/run"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2, p.stdout + p.stderr
    err = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.startswith("error:")]
    assert len(err) == 1 and word in err[0], p.stdout + p.stderr
    assert "Traceback" not in p.stdout + p.stderr


def test_dynamic_experiments_are_their_static_twins_plus_motion():
    for obs in ("vision", "state"):
        static = _compose("experiment=rpl_single", f"obs={obs}")
        dyn = _compose("experiment=rpl_dynamic", f"obs={obs}")
        ev = _compose("experiment=eval_static_on_dynamic", f"obs={obs}")
        assert dyn.name == "rpl_dynamic" and dyn.eval_of is None  # evaluates itself
        assert dyn.env.obstacle_motion == "linear" and list(dyn.env.obstacle_speed) == [0.02, 0.08]
        assert {k for k in static.env if static.env[k] != dyn.env[k]} == {
            "obstacle_motion",
            "obstacle_speed",
        }
        for group in ("algo", "trainer", "rmp", "eval", "obs"):
            assert static[group] == dyn[group], group
        assert ev.eval_of == "rpl_single"  # the static-trained policy ...
        assert ev.env == dyn.env  # ... on rpl_dynamic's moving obstacles and eval scenes
        assert ev.eval == dyn.eval


def test_static_policy_is_evaluated_on_moving_obstacles(tmp_path, monkeypatch):
    """eval_static_on_dynamic finds the finished rpl_single run (as rmpl.eval does from the
    repository root) and rolls it out with obstacle_motion=linear."""
    from rmpl.eval import run_eval
    from rmpl.train import train

    monkeypatch.chdir(tmp_path)
    fast = ["debug=smoke", "trainer.progress=false", "trainer.record_every=0",
            "trainer.record_eval=false", "env.horizon=30"]  # fmt: skip
    run = tmp_path / "sweeps" / "rpl_single" / "obs=state,seed=0"
    train(_compose("experiment=rpl_single", "obs=state", *fast), run)
    cfg = _compose("experiment=eval_static_on_dynamic", "debug=smoke", "env.horizon=30")
    assert cfg.env.obstacle_motion == "linear"
    res = run_eval(cfg, tmp_path / "eval")
    assert res["trials"] == 2 and res["per_checkpoint"][0]["checkpoint"] == str(
        Path("sweeps/rpl_single/obs=state,seed=0/checkpoint.pt")
    )
    tag = "env.horizon=30,eval.trials=2"  # the copy names what differs from the experiment's
    assert (run / f"eval_eval_static_on_dynamic,{tag}.json").exists()


@pytest.mark.parametrize("motion", ["none", "linear"])
def test_obstacle_velocities_are_the_observed_displacement_per_step(motion):
    env = _moving(motion)
    td = env.reset()
    n = len(env.task.active_obstacles)
    for _ in range(5):
        pos0 = td["obstacles"].view(3, 10)[:, 1:4].clone()
        td["action"] = torch.zeros(7)
        td = env.step(td)["next"]
        vel = td["obstacles_vel"].view(3, 3)
        moved = (td["obstacles"].view(3, 10)[:, 1:4] - pos0) / DT
        torch.testing.assert_close(vel, moved, atol=2e-5, rtol=1e-4)  # v of the last step
        assert torch.all(vel[n:] == 0)
        if motion == "none":
            assert torch.all(vel == 0)
        else:
            torch.testing.assert_close(
                vel[:n].norm(dim=-1), torch.full((n,), 0.05), atol=1e-5, rtol=1e-4
            )
    env.close()


def test_the_dynamic_experiment_observes_velocities_and_pads_them_with_their_obstacle():
    from dataclasses import replace

    from rmpl.obs import RepeatObstaclePadding
    from rmpl.settings import ObsSettings
    from rmpl.stack import make_stack

    task = TaskConfig(num_obstacles=1, pixels=False, obstacle_motion="linear",
                      obstacle_speed=(0.05, 0.05))  # fmt: skip
    kw = dict(rmp={"baseline": True}, seed=2)
    plain = make_stack(task, **kw)
    vel = ObsSettings(kind="state", relative=True, obstacle_velocity=True)
    with_v = make_stack(task, obs=vel, **kw)
    both = make_stack(task, obs=replace(vel, obstacle_padding="repeat"), **kw)
    dims = [e.observation_spec["observation"].shape[-1] for e in (plain, with_v, both)]
    assert dims[1] == dims[2] == dims[0] + 9
    td = both.reset()
    td["action"] = torch.zeros(7)
    td = both.step(td)["next"]
    v = td["obstacles_vel_padded"].view(3, 3)
    assert v[0].norm() > 0.04 and torch.equal(v[1], v[0]) and torch.equal(v[2], v[0])
    cat = [t for t in both.transform if type(t).__name__ == "CatTensors"][0]
    assert "obstacles_vel_padded" in cat.in_keys and "obstacles_vel" not in cat.in_keys
    # a 2-obstacle row: slot 2 shows obstacle 0, velocities included
    ob = torch.zeros(3, 10)
    ob[:2, 0] = 1
    vel = torch.tensor([[1.0, 0, 0], [0, 2.0, 0], [0, 0, 0]])
    out = RepeatObstaclePadding(velocities=True)._call(
        __import__("tensordict").TensorDict(
            {"obstacles": ob.flatten(), "obstacles_vel": vel.flatten()}, []
        )
    )
    assert torch.equal(out["obstacles_vel_padded"].view(3, 3)[2], vel[0])
