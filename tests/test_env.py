"""The reach-avoid env: real MuJoCo, real rendering, real Pinocchio."""

import os

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rmpl import robot
from rmpl.env import OBSTACLE_FEATURES, ConfigError, TaskConfig, make_env, validate


@pytest.fixture(scope="module")
def env():
    e = make_env(seed=0, num_obstacles=1, horizon=50)
    yield e
    e.close()


def test_mujoco_and_pinocchio_agree_on_ee_and_jacobian(env):
    env.reset()
    phys = env.physics
    task = env.task
    pm = robot.pinocchio_model()
    pd = pm.createData()
    fid = robot.ee_frame_id()
    lim = robot.joint_limits()
    rng = np.random.default_rng(0)
    jacp = np.zeros((3, phys.model.nv))
    for _ in range(100):
        q = rng.uniform(lim.q_min, lim.q_max)
        phys.data.qpos[task._qadr] = q
        mujoco.mj_forward(phys.model.ptr, phys.data.ptr)
        x_mj = phys.data.site_xpos[task._ee_id].copy()
        mujoco.mj_jacSite(phys.model.ptr, phys.data.ptr, jacp, None, task._ee_id)
        J_pin = pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        pin.framesForwardKinematics(pm, pd, q)
        np.testing.assert_allclose(x_mj, pd.oMf[fid].translation, atol=1e-6)
        np.testing.assert_allclose(jacp[:, task._dadr], J_pin, atol=1e-6)


def test_check_env_specs(env):
    check_env_specs(env, seed=3)


def test_reward_terms_recomputed_from_state(env):
    cfg = env.cfg
    td = env.reset()
    for _ in range(30):
        td["action"] = torch.zeros(7)
        td = env.step(td)
        nxt = td["next"]
        d = float(torch.linalg.norm(nxt["ee_pos"].double() - nxt["goal_pos"].double()))
        info = nxt["info"]
        assert float(info["r_dist"]) == pytest.approx(
            cfg.dist_slope * d + cfg.dist_offset, abs=1e-5
        )
        assert float(info["r_goal"]) == (cfg.reward_goal if d < cfg.goal_radius else 0.0)
        assert float(info["r_collide"]) == (cfg.reward_collide if bool(info["collided"]) else 0.0)
        total = float(info["r_collide"] + info["r_goal"] + info["r_dist"])
        assert float(nxt["reward"]) == pytest.approx(total, abs=1e-5)
        if bool(nxt["done"]):
            break
        td = nxt


def test_forced_collision_terminates_with_penalty(env):
    td = env.reset()
    ob = env.task._active[0][0]
    ee = env.physics.data.site_xpos[env.task._ee_id].copy()
    env.physics.bind(ob.body).pos = ee  # drop the obstacle onto the hand
    td["action"] = torch.zeros(7)
    td = env.step(td)
    nxt = td["next"]
    assert bool(nxt["terminated"]) and bool(nxt["done"]) and not bool(nxt["truncated"])
    assert float(nxt["info", "r_collide"]) == -10.0
    assert env.body_name(int(nxt["info", "collision_body"])).startswith("panda/")


@pytest.mark.parametrize("n", [1, 2, 3])
def test_obstacles_block_the_path_and_clear_the_robot(n):
    e = make_env(
        seed=n, num_obstacles=n, obstacle_shapes=["cuboid", "sphere", "cylinder"], pixels=False
    )
    cfg = e.cfg
    for _ in range(15):
        e.reset()
        t = e.task
        s, g = t.start_pos, t.goal_pos
        u = (g - s) / np.linalg.norm(g - s)
        assert len(t.active_obstacles) == n
        for _, p, he in t.active_obstacles:
            along = (p - s) @ u
            assert 0.0 < along < np.linalg.norm(g - s)
            lateral = np.linalg.norm((p - s) - along * u)
            assert lateral <= cfg.lateral_noise + 1e-9
            # the goal sits outside every obstacle, with room for the goal radius
            assert np.linalg.norm(np.maximum(np.abs(g - p) - he, 0)) >= cfg.goal_radius
        assert t.clearance(e.physics) >= cfg.obstacle_clearance
        boxes = [(p, he) for _, p, he in t.active_obstacles]
        for i in range(n):
            for j in range(i + 1, n):
                assert not np.all(np.abs(boxes[i][0] - boxes[j][0]) < boxes[i][1] + boxes[j][1])
    e.close()


def test_same_seed_same_first_observation_and_image():
    a = make_env(seed=7, num_obstacles=2)
    b = make_env(seed=7, num_obstacles=2)
    ta, tb = a.reset(), b.reset()
    for k in ("q", "goal_pos", "obstacles", "pixels"):
        assert torch.equal(ta[k], tb[k]), k
    c = make_env(seed=8, num_obstacles=2)
    assert not torch.equal(c.reset()["goal_pos"], ta["goal_pos"])
    for e in (a, b, c):
        e.close()


def _project(phys, cam: str, p: np.ndarray, size: int) -> tuple[int, int]:
    cid = mujoco.mj_name2id(phys.model.ptr, mujoco.mjtObj.mjOBJ_CAMERA, cam)
    pos = phys.data.cam_xpos[cid]
    R = phys.data.cam_xmat[cid].reshape(3, 3)  # columns: camera x (right), y (up), z (back)
    v = R.T @ (p - pos)
    f = 0.5 * size / np.tan(np.deg2rad(phys.model.cam_fovy[cid]) / 2)
    col = size / 2 + f * v[0] / -v[2]
    row = size / 2 - f * v[1] / -v[2]
    return int(round(row)), int(round(col))


def test_camera_sees_goal_and_obstacle():
    e = make_env(seed=2, num_obstacles=1, image_size=128, obstacle_shapes=["cuboid"])
    for _ in range(5):
        td = e.reset()
        img = td["pixels"].numpy().astype(int)
        r, c = _project(e.physics, "front", e.task.goal_pos, 128)
        patch = img[max(r - 2, 0) : r + 3, max(c - 2, 0) : c + 3].reshape(-1, 3)
        red = (patch[:, 0] > 150) & (patch[:, 1] < 90) & (patch[:, 2] < 90)
        if not red.any():  # the goal may hide behind the obstacle or the arm: then skip the scene
            continue
        _, p, _ = e.task.active_obstacles[0]
        r, c = _project(e.physics, "front", p, 128)
        px = img[r, c]
        assert px[2] > px[0] + 30, f"obstacle pixel {px} is not the cuboid's blue/white texture"
        break
    else:
        pytest.fail("the goal was not visible in any of 5 scenes")
    e.close()


def test_shadows_darken_the_floor_where_the_light_projects_the_obstacle():
    """``env.shadows``: the sun (direction ``d``) projects an obstacle centre ``p`` onto the floor at
    ``p - p_z d / d_z``; that floor pixel darkens when the obstacle is there, and only with shadows
    (unless the arm's shadow already covers it)."""
    import mujoco as mj

    darkening = {}
    for shadows in (False, True):
        e = make_env(seed=3, num_obstacles=1, image_size=128, shadows=shadows)
        lid = mj.mj_name2id(e.physics.model.ptr, mj.mjtObj.mjOBJ_LIGHT, "arena/sun")
        d = e.physics.model.light_dir[lid]
        drops = []
        for _ in range(6):
            e.reset()
            ob, p, _ = e.task._active[0]
            r, c = _project(e.physics, "front", p - p[2] * d / d[2], 128)
            with_obstacle = e.task.render_front(e.physics).astype(int)
            ob.park(e.physics)
            e.physics.forward()
            floor = e.task.render_front(e.physics).astype(int)
            if not (0 <= r < 128 and 0 <= c < 128):
                continue
            a, b = with_obstacle[r, c], floor[r, c]
            if max(a.max() - a.min(), b.max() - b.min()) > 20:  # not grey floor: covered here
                continue
            drops.append(int(b.sum() - a.sum()))
        e.close()
        assert len(drops) >= 2, "the shadow point was covered in almost every scene"
        darkening[shadows] = drops
    assert all(v == 0 for v in darkening[False]), darkening
    # a point already in the arm's shadow does not darken further; most points are in the open
    assert sum(v > 60 for v in darkening[True]) >= 3 and min(darkening[True]) >= 0, darkening


def test_min_obstacles_draws_a_count_per_episode():
    """env.min_obstacles=1 with num_obstacles=3: every count 1..3 occurs, each scene is valid
    (true obstacles, observation slots active for exactly the present ones); without it the
    count is fixed and the scene stream is the one fixed-count runs always had."""
    e = make_env(seed=0, num_obstacles=3, min_obstacles=1, pixels=False)
    counts = []
    for _ in range(30):
        td = e.reset()
        n = len(e.task.active_obstacles)
        active = td["obstacles"].view(-1, OBSTACLE_FEATURES)[:, 0] > 0.5
        assert int(active.sum()) == n and bool(active[:n].all())
        counts.append(n)
    assert set(counts) == {1, 2, 3}
    e.close()
    a, b = (
        make_env(seed=0, num_obstacles=2, pixels=False),
        make_env(seed=0, num_obstacles=2, min_obstacles=2, pixels=False),
    )
    for _ in range(3):
        assert torch.equal(a.reset()["obstacles"], b.reset()["obstacles"])
    a.close()
    b.close()


def test_limits_enforced_under_extreme_commands():
    e = make_env(seed=4, num_obstacles=0, pixels=False, horizon=100)
    lim = robot.joint_limits()
    td = e.reset()
    rng = np.random.default_rng(0)
    for _ in range(100):
        td["action"] = torch.as_tensor(rng.choice([-10.0, 10.0], 7), dtype=torch.float32)
        td = e.step(td)
        q = td["next", "q"].numpy()
        qd = td["next", "qd"].numpy()
        # the reference obeys the limit exactly; bang-bang +-qdd_max is tracked within 5%
        assert np.all(np.abs(e.task._ref_qd[1:]) <= lim.qd_max + 1e-9)  # [0] is the measured state
        assert np.all(np.abs(qd) <= lim.qd_max * 1.05), qd
        assert np.all(q >= lim.q_min - 0.05) and np.all(q <= lim.q_max + 0.05)
        assert np.all(np.abs(e.physics.data.ctrl) <= lim.tau_max + 1e-9)
        if bool(td["next", "done"]):
            td = e.reset()
        else:
            td = td["next"]
    e.close()


@pytest.mark.parametrize(
    "kw, word",
    [
        ({"num_obstacles": 4}, "env.num_obstacles"),
        ({"num_obstacles": 2, "min_obstacles": 3}, "env.min_obstacles"),
        ({"min_obstacles": 1.5}, "env.min_obstacles"),
        ({"obstacle_shapes": ("cone",)}, "env.obstacle_shapes"),
        ({"image_size": 0}, "env.image_size"),
        ({"goal_radius": -0.1}, "env.goal_radius"),
        ({"workspace_high": (1.2, 0.4, 0.6)}, "env.workspace"),
    ],
)
def test_bad_settings_name_the_setting(kw, word):
    from dataclasses import replace

    with pytest.raises(ConfigError, match=word):
        validate(replace(TaskConfig(), **kw))


def test_commanded_acceleration_is_tracked():
    """qd after 0.5 s of a constant qdd matches the integral (the controller really tracks)."""
    e = make_env(seed=5, num_obstacles=0, pixels=False, horizon=100, start_noise=0.0)
    td = e.reset()
    qdd = torch.tensor([1.0, -0.5, 0.8, 1.0, -1.0, 0.6, 1.5])
    qd0 = td["qd"].clone()
    for _ in range(10):
        td["action"] = qdd
        td = e.step(td)["next"]
    np.testing.assert_allclose(td["qd"].numpy(), (qd0 + 0.5 * qdd).numpy(), atol=0.03)
    e.close()


def _build_panda_mjcf(cache: str) -> str:
    os.environ["RMPL_CACHE"] = cache
    from dm_control import mjcf

    from rmpl.robot import panda_mjcf_path

    return mjcf.from_path(str(panda_mjcf_path())).model


def test_parallel_jobs_build_the_robot_cache_without_racing(tmp_path):
    """Joblib sweeps start several processes on an empty cache at once (found in a 2-job run)."""
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(3) as pool:
        models = pool.map(_build_panda_mjcf, [str(tmp_path)] * 6)
    assert models == ["panda"] * 6
    assert sorted(p.name for p in tmp_path.iterdir()) == ["panda.xml", "panda_fixed_fingers.urdf"]
