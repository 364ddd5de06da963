"""The oracle-as-residual demonstrator: an identity of the affine tree, and a real scene."""

import numpy as np
import pytest
import torch

from rmpl import robot
from rmpl.demo import OracleResidual
from rmpl.env import TaskConfig
from rmpl.rollout import run_episode
from rmpl.stack import make_stack

RMP = {"baseline": True, "action_scale": 1.0}


def test_residual_reproduces_the_oracle_when_unclipped():
    demo = OracleResidual(dict(RMP, action_scale=50.0))  # large authority: no clipping
    rng = np.random.default_rng(0)
    ob = np.zeros((3, 10))
    ob[0, :7] = [1.0, 0.45, -0.12, 0.33, 0.04, 0.04, 0.04]  # near the path, clear of the arm
    ob[0, 7] = 1.0
    for _ in range(5):
        q = robot.Q_HOME + rng.uniform(-0.02, 0.02, 7)
        qd = rng.normal(scale=0.05, size=7)
        goal = np.array([0.4, -0.3, 0.25])
        a = demo.residual(q, qd, goal, ob.reshape(-1))
        assert np.abs(a).max() < 1.0
        mine = demo.learner.numpy(q, qd, goal, a)["qdd"]
        target = demo.oracle.numpy(q, qd, goal, np.zeros(7), ob.reshape(-1))["qdd"]
        np.testing.assert_allclose(mine, target, atol=1e-6)


@pytest.mark.parametrize(
    "rmp",
    [RMP, dict(RMP, action_scale=3.0, baseline_near_boost=10.0), dict(RMP, baseline=False)],
    ids=["rpl", "paper_scale_boost", "vl"],
)
def test_closed_form_residual_equals_the_finite_difference_one(rmp):
    """a* = clip(M_reg (qdd(0) - qdd_o) / (action_scale m_r)) against K from qdd(e_i) - qdd(0),
    over random postures (some at a joint limit, where that leaf's metric is large), velocities,
    goals and obstacles; some of them clip."""
    demo = OracleResidual(rmp)
    lim = robot.joint_limits()
    lo, hi = np.asarray(lim.q_min), np.asarray(lim.q_max)
    rng = np.random.default_rng(1)
    clipped = 0
    for i in range(40):
        q = robot.Q_HOME + rng.uniform(-0.6, 0.6, 7)
        if i % 4 == 0:  # one joint just inside its limit, moving towards it
            j = rng.integers(7)
            q[j], qd_j = hi[j] - 0.02, 0.5
        q = np.clip(q, lo + 1e-3, hi - 1e-3)
        qd = rng.normal(scale=0.3, size=7)
        if i % 4 == 0:
            qd[j] = qd_j
        goal = rng.uniform([0.3, -0.4, 0.15], [0.65, 0.4, 0.6])
        out = demo.learner.numpy(q, qd, goal, np.zeros(7))
        base = out["qdd"]
        ob = np.zeros((3, 10))  # every other one 10-20 cm from the hand: the collision leaf acts
        centre = out["ee_pos"] + rng.uniform(-0.2, 0.2, 3) if i % 2 else rng.uniform(0.3, 0.6, 3)
        ob[0, :8] = [1.0, *centre, 0.05, 0.05, 0.05, 1.0]  # an active 10 cm cube
        target = demo.oracle.numpy(q, qd, goal, np.zeros(7), ob.reshape(-1))["qdd"]
        a = demo.residual(q, qd, goal, ob.reshape(-1))
        np.testing.assert_allclose(a, demo.residual_fd(q, qd, goal, target, base), atol=1e-7)
        clipped += np.abs(a).max() == 1.0
    assert 0 < clipped < 40


def test_demonstrator_avoids_where_the_baseline_collides():
    task = TaskConfig(
        num_obstacles=1, obstacle_shapes=("cuboid", "sphere", "cylinder"), pixels=False
    )
    env = make_stack(task, rmp=RMP, seed=0)

    def zero(td):
        td["action"] = torch.zeros(7)
        return td

    base = run_episode(env, zero, 1_000_002, geometry=False)
    demo = run_episode(env, OracleResidual(RMP), 1_000_002, geometry=False)
    assert base["collided"]
    assert not demo["collided"] and demo["outcome"] == "success"
    env.close()


def test_vanilla_learning_demonstrator_reaches_the_goal_without_a_baseline():
    """VL's tree has no goal attractor: the teacher (which always has one) drives the residual."""
    vl = {"baseline": False, "action_scale": 1.0}
    task = TaskConfig(
        num_obstacles=1, obstacle_shapes=("cuboid", "sphere", "cylinder"), pixels=False
    )
    env = make_stack(task, rmp=vl, seed=0)
    demo = OracleResidual(vl)
    assert demo.oracle.baseline and not demo.learner.baseline
    r = run_episode(env, demo, 1_000_002, geometry=False)
    assert not r["collided"] and r["outcome"] == "success"
    env.close()
