"""The classical RMPflow oracle: analytic collision-avoidance leaf (rmpl/rmp/collision.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import torch

from rmpl import robot
from rmpl.rmp.collision import CollisionLeaf, CollisionRMP, ControlPoints, obstacle_distance

SHAPES = ("cuboid", "sphere", "cylinder")
# a scene where the zero-residual baseline collides and the oracle reaches and holds the goal
ORACLE_SEED = 1_000_000 + 2


def _obstacle(shape, c, he):
    row = np.zeros(10)
    row[0], row[1:4], row[4:7] = 1.0, c, he
    row[7 + SHAPES.index(shape)] = 1.0
    return row


def _surface_samples(shape, c, he, rng, n=200_000):
    """Dense samples on the obstacle's surface (brute force reference)."""
    if shape == "sphere":
        u = rng.normal(size=(n, 3))
        return c + he[0] * u / np.linalg.norm(u, axis=1, keepdims=True)
    if shape == "cuboid":
        p = rng.uniform(-1, 1, (n, 3))
        ax = rng.integers(0, 3, n)
        p[np.arange(n), ax] = np.sign(rng.uniform(-1, 1, n))
        return c + p * he
    # cylinder: side and the two caps, uniform in area
    R, H = he[0], he[2]
    side = rng.random(n) < (2 * np.pi * R * 2 * H) / (2 * np.pi * R * 2 * H + 2 * np.pi * R**2)
    th = rng.uniform(0, 2 * np.pi, n)
    rad = np.where(side, R, R * np.sqrt(rng.random(n)))
    z = np.where(side, rng.uniform(-H, H, n), H * np.sign(rng.uniform(-1, 1, n)))
    return c + np.stack((rad * np.cos(th), rad * np.sin(th), z), axis=1)


def _inside(shape, p, c, he):
    d = p - c
    if shape == "sphere":
        return np.linalg.norm(d, axis=-1) < he[0]
    if shape == "cuboid":
        return np.all(np.abs(d) < he, axis=-1)
    return (np.linalg.norm(d[..., :2], axis=-1) < he[0]) & (np.abs(d[..., 2]) < he[2])


@pytest.mark.parametrize("shape", SHAPES)
def test_distances_and_normals_match_brute_force_and_finite_differences(shape):
    rng = np.random.default_rng(SHAPES.index(shape))
    c = np.array([0.5, -0.1, 0.3])
    he = {"sphere": [0.05] * 3, "cuboid": [0.03, 0.05, 0.04], "cylinder": [0.04, 0.04, 0.07]}
    he = np.array(he[shape])
    obs = _obstacle(shape, c, he)[None]
    surf = _surface_samples(shape, c, he, rng)
    # points outside (near and far) and inside
    p = c + rng.uniform(-0.15, 0.15, (300, 3))
    d, n = obstacle_distance(p, obs)
    d, n = d[:, 0], n[:, 0]
    brute = np.array([np.linalg.norm(surf - x, axis=1).min() for x in p])
    inside = _inside(shape, p, c, he)
    assert inside.any() and (~inside).any()
    assert np.all((d < 0) == inside)
    np.testing.assert_allclose(np.abs(d), brute, atol=3e-3)
    # the normal is the gradient of the signed distance (central differences), unit length
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    eps = 1e-6
    grad = np.stack(
        [
            (
                obstacle_distance(p + eps * e, obs)[0][:, 0]
                - obstacle_distance(p - eps * e, obs)[0][:, 0]
            )
            / (2 * eps)
            for e in np.eye(3)
        ],
        axis=1,
    )
    np.testing.assert_allclose(grad, n, atol=1e-5)
    # outside, the nearest surface point is p - d n
    out = ~inside
    foot = p[out] - d[out, None] * n[out]
    assert np.abs(obstacle_distance(foot, obs)[0][:, 0]).max() < 1e-9


def test_control_point_jacobians_and_curvature_match_finite_differences():
    cp = ControlPoints()
    rng = np.random.default_rng(0)
    lim = robot.joint_limits()
    eps = 1e-6
    for _ in range(5):
        q = rng.uniform(lim.q_min, lim.q_max)
        qd = rng.uniform(-1.5, 1.5, 7)
        p, J, jdqd = cp.numpy(q, qd)
        np.testing.assert_allclose(p, cp.positions(q), atol=1e-14)
        Jfd = np.stack(
            [
                (cp.positions(q + eps * e) - cp.positions(q - eps * e)) / (2 * eps)
                for e in np.eye(7)
            ],
            axis=-1,
        )
        np.testing.assert_allclose(J, Jfd, atol=1e-8)
        # J_dot q_dot = d/dt J(q + t q_dot) q_dot
        Jp, Jm = cp.numpy(q + eps * qd, qd)[1], cp.numpy(q - eps * qd, qd)[1]
        np.testing.assert_allclose(jdqd, (Jp - Jm) @ qd / (2 * eps), atol=1e-7)


def test_control_spheres_cover_the_collision_meshes():
    """At the home posture every vertex of the arm's collision meshes on links 3-7, the hand and
    fingers lies inside the union of the control spheres (within 1 cm)."""
    m = mujoco.MjModel.from_xml_path(str(robot.panda_mjcf_path()))
    d = mujoco.MjData(m)
    d.qpos[:7] = robot.Q_HOME
    mujoco.mj_forward(m, d)
    bodies = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"panda_link{i}") for i in range(3, 8)}
    pts = []
    for g in range(m.ngeom):
        if m.geom_bodyid[g] not in bodies:
            continue
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            mid = m.geom_dataid[g]
            v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
        else:
            v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            v = v * m.geom_size[g]
        pts.append(d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T)
    pts = np.vstack(pts)
    cp = ControlPoints()
    c = cp.positions(robot.Q_HOME)
    gap = (np.linalg.norm(pts[:, None] - c[None], axis=2) - cp.radius).min(1)
    assert gap.max() < 0.01, gap.max()


def test_collision_rmp_metric_is_a_velocity_gated_barrier():
    rmp = CollisionRMP()
    x = np.array([0.001, 0.01, 0.05, 0.09, 0.2])
    a, m = rmp(x, np.zeros_like(x))
    assert np.all(np.diff(m) < 0) and m[-1] == 0.0 and np.all(a > 0)
    _, m_in = rmp(x, -0.3 * np.ones_like(x))
    _, m_out = rmp(x, 0.3 * np.ones_like(x))
    assert np.all(m_in[:-1] > m[:-1]) and np.all(m_out[:-1] < 1e-2 * m[:-1])
    with pytest.raises(ValueError):
        CollisionRMP(radius=0.0)


def test_leaf_pushes_away_from_a_close_obstacle():

    leaf = CollisionLeaf()
    q, qd = robot.Q_HOME.copy(), np.zeros(7)
    p = leaf.points.positions(q)
    tip = p[-1]
    # three obstacles, the first 3 cm below the finger tip sphere
    obs = np.stack(
        [
            _obstacle("cuboid", tip - [0, 0, 0.022 + 0.03 + 0.03], [0.03] * 3),
            _obstacle("sphere", tip + [0.2, 0.2, 0], [0.05] * 3),
            _obstacle("cylinder", tip + [-0.2, 0.2, 0], [0.04, 0.04, 0.06]),
        ]
    )
    M, f = leaf(q, qd, obs)
    qdd = np.linalg.solve(M + 1e-6 * np.eye(7), f)
    p2 = leaf.points.positions(q + 0.5 * 0.05**2 * qdd)
    assert p2[-1, 2] > tip[2]  # the fingertip moves up, away from the box


def test_rmpflow_with_collision_leaf_unbatched_equals_batched():
    from rmpl.stack import make_rmpflow

    rmp = make_rmpflow(baseline=True, action_scale=1.0, collision=True)
    rng = np.random.default_rng(1)
    q = torch.tensor(robot.Q_HOME + rng.uniform(-0.2, 0.2, (3, 7)), dtype=torch.float64)
    qd = torch.tensor(rng.uniform(-0.5, 0.5, (3, 7)))
    goal = torch.tensor([[0.5, 0.0, 0.4]] * 3, dtype=torch.float64)
    x = rmp(q, qd, goal, torch.zeros(3, 7), torch.zeros(3, 30))["ee_pos"].numpy()
    obs = torch.zeros(3, 3, 10, dtype=torch.float64)
    obs[:, 0, 0], obs[:, 0, 1:4], obs[:, 0, 4:7], obs[:, 0, 8] = 1.0, torch.tensor(x), 0.04, 1.0
    obs[:, 0, 1:4] -= torch.tensor([0.0, 0.0, 0.09])
    out = rmp(q, qd, goal, torch.zeros(3, 7, dtype=torch.float64), obs.reshape(3, 30))
    assert out["collision"].abs().max() > 0
    for i in range(3):
        o1 = rmp(q[i], qd[i], goal[i], torch.zeros(7, dtype=torch.float64), obs[i].reshape(30))
        for k in o1:
            torch.testing.assert_close(o1[k], out[k][i], atol=1e-6, rtol=1e-6)
    # off by default: no collision output, outputs unchanged
    plain = make_rmpflow(baseline=True, action_scale=1.0)
    assert "collision" not in plain(q, qd, goal, torch.zeros(3, 7, dtype=torch.float64))


def _zero(td):
    td["action"] = torch.zeros(7)
    return td


def test_oracle_avoids_where_the_baseline_collides_in_the_project_env():
    from rmpl.env import TaskConfig
    from rmpl.rollout import run_episode
    from rmpl.stack import make_stack

    torch.set_num_threads(1)
    cfg = TaskConfig(num_obstacles=1, obstacle_shapes=SHAPES, pixels=False)
    res = {}
    for coll in (False, True):
        env = make_stack(
            cfg,
            rmp={"baseline": True, "action_scale": 1.0, "collision": coll},
            seed=0,
        )
        if coll:
            td = env.reset()
            assert ("rmp", "collision") in td.keys(True)
        res[coll] = run_episode(env, _zero, ORACLE_SEED)
        env.close()
    assert res[False]["collided"]
    assert not res[True]["collided"] and res[True]["outcome"] == "success"
