"""RMP algebra and the RMPflow tree against identities (weighted least squares, invariances),
plus robustness (no NaN) and the joint-limit guarantee in closed loop."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rmpl import robot
from rmpl.rmp import (
    GoalAttractor,
    JointLimitRMP,
    PandaKinematics,
    ReactiveRMP,
    RMPflow,
    pullback,
    pullback_diag,
    resolve,
)

LIM = robot.joint_limits()


def _spd(gen, *shape, dtype=torch.float64):
    A = torch.randn(*shape, shape[-1], generator=gen, dtype=dtype)
    return A @ A.transpose(-1, -2) + 0.1 * torch.eye(shape[-1], dtype=dtype)


def _random_leaves(gen, B=16, n=7, dims=(3, 7, 2, 1)):
    """Canonical leaves (J, Jdqd, a, M) with random SPD metrics."""
    leaves = []
    for m in dims:
        J = torch.randn(B, m, n, generator=gen, dtype=torch.float64)
        jd = torch.randn(B, m, generator=gen, dtype=torch.float64)
        a = torch.randn(B, m, generator=gen, dtype=torch.float64)
        leaves.append((J, jd, a, _spd(gen, B, m)))
    return leaves


def _tree_qdd(leaves, order=None):
    f_root, M_root = 0, 0
    for i in order if order is not None else range(len(leaves)):
        J, jd, a, M = leaves[i]
        f, Mr = pullback(J, (M @ a.unsqueeze(-1)).squeeze(-1), M, jd)
        f_root, M_root = f_root + f, M_root + Mr
    return resolve(f_root, M_root)


def _lstsq_qdd(leaves):
    """argmin_u sum_i ||sqrt(M_i) (J_i u + Jdqd_i - a_i)||^2 with sqrt(M) = L^T, M = L L^T."""
    A, b = [], []
    for J, jd, a, M in leaves:
        R = torch.linalg.cholesky(M).transpose(-1, -2)
        A.append(R @ J)
        b.append((R @ (a - jd).unsqueeze(-1)).squeeze(-1))
    A, b = torch.cat(A, dim=-2), torch.cat(b, dim=-1)
    return torch.linalg.lstsq(A, b.unsqueeze(-1), driver="gelsd").solution.squeeze(-1)


# --------------------------------------------------------------------------- algebra
def test_resolve_is_weighted_least_squares():
    gen = torch.Generator().manual_seed(0)
    leaves = _random_leaves(gen)
    qdd, ref = _tree_qdd(leaves), _lstsq_qdd(leaves)
    assert torch.allclose(qdd, ref, rtol=0, atol=1e-10 * (1 + ref.abs().max()))


def test_pullback_of_identity_metric_gives_JtJ():
    gen = torch.Generator().manual_seed(1)
    J = torch.randn(5, 3, 7, generator=gen, dtype=torch.float64)
    f = torch.randn(5, 3, generator=gen, dtype=torch.float64)
    jd = torch.randn(5, 3, generator=gen, dtype=torch.float64)
    I3 = torch.eye(3, dtype=torch.float64).expand(5, 3, 3)
    f_root, M_root = pullback(J, f, I3, jd)
    for k in range(5):
        np.testing.assert_allclose(M_root[k].numpy(), J[k].numpy().T @ J[k].numpy(), atol=1e-13)
        np.testing.assert_allclose(
            f_root[k].numpy(), J[k].numpy().T @ (f[k] - jd[k]).numpy(), atol=1e-13
        )


def test_pullback_diag_is_a_sum_of_rank_one_terms():
    gen = torch.Generator().manual_seed(2)
    J = torch.randn(4, 6, 7, generator=gen, dtype=torch.float64)
    m = torch.rand(4, 6, generator=gen, dtype=torch.float64)
    f = torch.randn(4, 6, generator=gen, dtype=torch.float64)
    f_root, M_root = pullback_diag(J, f, m)
    for b in range(4):
        Jn, mn = J[b].numpy(), m[b].numpy()
        ref = sum(mn[k] * np.outer(Jn[k], Jn[k]) for k in range(6))
        np.testing.assert_allclose(M_root[b].numpy(), ref, atol=1e-13)
        np.testing.assert_allclose(f_root[b].numpy(), Jn.T @ f[b].numpy(), atol=1e-13)


@pytest.mark.parametrize("c", [1e-8, 1e-3, 7.0, 1e6])
def test_scaling_all_metrics_by_a_constant_leaves_qdd_unchanged(c):
    gen = torch.Generator().manual_seed(3)
    leaves = _random_leaves(gen)
    scaled = [(J, jd, a, c * M) for J, jd, a, M in leaves]
    ref = _tree_qdd(leaves)
    assert torch.allclose(_tree_qdd(scaled), ref, rtol=1e-9, atol=1e-9)


def test_leaf_order_does_not_matter():
    gen = torch.Generator().manual_seed(4)
    leaves = _random_leaves(gen)
    ref = _tree_qdd(leaves)
    for order in ([3, 2, 1, 0], [1, 3, 0, 2]):
        assert torch.allclose(_tree_qdd(leaves, order), ref, rtol=0, atol=1e-12)


def test_resolve_never_returns_nan_or_inf():
    gen = torch.Generator().manual_seed(5)
    f = torch.randn(6, 7, generator=gen, dtype=torch.float64)
    J = torch.randn(6, 3, 7, generator=gen, dtype=torch.float64)
    M = torch.stack(
        [
            torch.zeros(7, 7, dtype=torch.float64),  # no information at all
            J[1].T @ J[1],  # rank 3
            torch.full((7, 7), float("nan"), dtype=torch.float64),
            torch.diag(torch.tensor([1e300, 1, 1, 1, 1, 1, 1e-300], dtype=torch.float64)),
            -torch.eye(7, dtype=torch.float64),  # not PSD
            torch.eye(7, dtype=torch.float64),
        ]
    )
    for dt in (torch.float32, torch.float64):
        qdd = resolve(f.to(dt), M.to(dt))
        assert torch.isfinite(qdd).all()
        torch.testing.assert_close(qdd[5], f[5].to(dt))  # a healthy element is untouched
    # rank-deficient: still the least-squares solution in the range of M
    qdd = resolve(J[1].T @ f[1, :3], J[1].T @ J[1])
    torch.testing.assert_close(J[1] @ qdd, f[1, :3], rtol=0, atol=1e-6)


def test_resolve_unbatched_and_float32():
    gen = torch.Generator().manual_seed(6)
    leaves = _random_leaves(gen, B=1)
    ref = _lstsq_qdd(leaves)[0]
    f_root, M_root = 0, 0
    for J, jd, a, M in leaves:
        f, Mr = pullback(J[0], (M[0] @ a[0]), M[0], jd[0])
        f_root, M_root = f_root + f, M_root + Mr
    torch.testing.assert_close(resolve(f_root, M_root), ref, rtol=0, atol=1e-10)
    q32 = resolve(f_root.float(), M_root.float())
    assert q32.dtype == torch.float32
    torch.testing.assert_close(q32.double(), ref, rtol=1e-3, atol=1e-3)


# --------------------------------------------------------------------------- leaves
def test_paper_attractor_is_the_papers_gds():
    att = GoalAttractor(gain=1.0, damping=0.1)  # the paper's grad Phi = d, B = w I
    x, xd, g = np.array([0.4, 0.1, 0.3]), np.array([0.2, -0.1, 0.0]), np.array([0.5, 0.0, 0.5])
    a, M = att(x, xd, g)
    np.testing.assert_allclose(a, -(x - g) - 0.1 * xd)
    np.testing.assert_allclose(M, np.eye(3))
    assert GoalAttractor().gain == 4.0 and GoalAttractor().damping == 4.0
    with pytest.raises(ValueError, match="kind"):
        GoalAttractor(kind="magnet")


def test_near_goal_boost_scales_the_paper_metric_and_vanishes_far_away():
    att = GoalAttractor(near_boost=10.0, near_length=0.1)
    g = np.array([0.5, 0.0, 0.5])
    for d, w in ((0.0, 11.0), (0.1, 1 + 10 * np.exp(-0.5)), (2.0, 1.0)):
        a, M = att(g + np.array([d, 0.0, 0.0]), np.zeros(3), g)
        np.testing.assert_allclose(M, w * np.eye(3), atol=1e-12)
        np.testing.assert_allclose(a, [-4.0 * d, 0, 0])  # the acceleration is the paper's
    xs = torch.tensor([[0.5, 0.0, 0.5], [0.7, 0.1, 0.5]], dtype=torch.float64)
    _, Mb = att(xs, torch.zeros(2, 3, dtype=torch.float64), torch.from_numpy(g))
    assert Mb.shape == (2, 3, 3) and Mb[0, 0, 0] == 11.0
    with pytest.raises(ValueError, match="near_boost"):
        GoalAttractor(near_boost=-1.0)


def test_soft_attractor_saturates_and_is_finite_at_the_goal():
    att = GoalAttractor(kind="soft")
    g = torch.tensor([0.5, 0.0, 0.5], dtype=torch.float64)
    a, M = att(g.clone(), torch.zeros(3, dtype=torch.float64), g)  # d = 0
    assert torch.isfinite(a).all() and torch.isfinite(M).all() and a.abs().max() == 0
    far = g + torch.tensor([3.0, 0.0, 0.0], dtype=torch.float64)
    a, M = att(far, torch.zeros(3, dtype=torch.float64), g)
    assert abs(a.norm().item() - att.gain * 3.0 / (3.0 + att.accel_eps)) < 1e-12  # ~k_p, not 3 k_p
    for x in (g, g + 0.05, far):
        _, M = att(x, torch.zeros(3, dtype=torch.float64), g)
        assert torch.linalg.eigvalsh(M).min() > 0  # SPD everywhere


def test_reactive_rmp_clips_the_action():
    r = ReactiveRMP(action_scale=3.0, damping=0.5)
    a, m = r(np.zeros(7), np.array([2.0, -5.0, 0.5, 0, 0, 0, 0]))
    np.testing.assert_allclose(a, [-3.0, 3.0, -1.5, 0, 0, 0, 0])
    assert m == 1.0


def test_joint_limit_metric_is_a_velocity_gated_barrier():
    jl = JointLimitRMP()
    x = np.array([0.0, 0.01, 0.05, 0.2, 0.45, 0.6, 2.0])
    _, m_in = jl(x, -0.3 * np.ones(7))  # moving towards the limit
    _, m_out = jl(x, +0.3 * np.ones(7))  # moving away
    assert np.all(np.diff(m_in[:5]) < 0)  # grows towards the limit
    assert m_in[0] >= 100 * m_in[3]
    assert np.all(m_out[:5] < 0.1 * m_in[:5])  # gated off when leaving
    assert m_in[-1] == 0 and m_out[-1] == 0  # no influence far away
    a, _ = jl(x, np.zeros(7))
    assert np.all(a[x < jl.buffer] > 0) and np.all(a[x >= jl.buffer] == 0)  # pushes out at rest
    with pytest.raises(ValueError, match="decel"):
        JointLimitRMP(decel=0.0)
    with pytest.raises(ValueError, match="scale"):
        JointLimitRMP(scale=-1.0)


# --------------------------------------------------------------------------- the tree
def _tree_states(n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(LIM.q_min, LIM.q_max, (n, 7))
    qd = rng.normal(0, 1.0, (n, 7))
    goal = rng.uniform([0.2, -0.5, 0.1], [0.7, 0.5, 0.7], (n, 3))
    a = rng.uniform(-1.2, 1.2, (n, 7))
    return q, qd, goal, a


@pytest.mark.parametrize("kind", ["paper", "soft", "paper_boost"])
def test_rmpflow_equals_weighted_least_squares_over_its_leaves(kind):
    boost = 10.0 if kind == "paper_boost" else 0.0
    kind = kind.removesuffix("_boost")
    att = GoalAttractor(kind=kind, scale=2.0, near_boost=boost, near_length=0.5)
    rmp = RMPflow(attractor=att, reactive=ReactiveRMP(scale=0.7))
    kin = PandaKinematics()
    q, qd, goal, a = _tree_states(8, seed=1)
    q[0] = LIM.q_min + 0.02  # inside every lower joint-limit zone
    out = rmp(*(torch.from_numpy(v) for v in (q, qd, goal, a)))
    eye = np.eye(7)
    for i in range(8):
        x, J, jd = kin.numpy(q[i], qd[i])
        a_r = -3.0 * np.clip(a[i], -1, 1) - 0.5 * qd[i]
        a_b, M_b = rmp.attractor(x, J @ qd[i], goal[i])
        if kind == "paper":
            np.testing.assert_allclose(a_b, -4.0 * (x - goal[i]) - 4.0 * (J @ qd[i]))
        a_lo, m_lo = rmp.joint_limits(q[i] - LIM.q_min, qd[i])
        a_hi, m_hi = rmp.joint_limits(LIM.q_max - q[i], -qd[i])
        leaves = [
            (eye, np.zeros(7), a_r, 0.7 * eye),
            (J, jd, a_b, M_b),
            (eye, np.zeros(7), a_lo, np.diag(m_lo)),
            (-eye, np.zeros(7), a_hi, np.diag(m_hi)),
        ]
        A, b = [], []
        for Jl, jdl, al, Ml in leaves:
            w, V = np.linalg.eigh(Ml)
            R = (V * np.sqrt(np.clip(w, 0, None))) @ V.T  # symmetric sqrt(M)
            A.append(R @ Jl)
            b.append(R @ (al - jdl))
        ref = np.linalg.lstsq(np.concatenate(A), np.concatenate(b), rcond=None)[0]
        scale = 1 + np.abs(ref).max()
        np.testing.assert_allclose(out["qdd"][i].numpy(), ref, atol=1e-10 * scale)
        np.testing.assert_allclose(
            rmp.numpy(q[i], qd[i], goal[i], a[i])["qdd"], ref, atol=1e-10 * scale
        )
        # the baseline alone: the minimum-norm joint acceleration with J qdd = a_b - J_dot q_dot
        qb = out["baseline"][i].numpy()
        np.testing.assert_allclose(J @ qb, a_b - jd, atol=1e-7 * scale)
        np.testing.assert_allclose(qb, np.linalg.pinv(J) @ (a_b - jd), atol=1e-7 * scale)
        np.testing.assert_allclose(out["reactive"][i].numpy(), a_r, atol=1e-12)
        np.testing.assert_allclose(out["baseline_task"][i].numpy(), a_b, atol=1e-12)
        np.testing.assert_allclose(out["ee_pos"][i].numpy(), x, atol=1e-12)


def test_scaling_every_leaf_metric_leaves_the_tree_unchanged():
    q, qd, goal, a = (torch.from_numpy(v) for v in _tree_states(32, seed=2))
    ref = RMPflow()(q, qd, goal, a)["qdd"]
    for c in (1e-3, 50.0):
        rmp = RMPflow(
            attractor=GoalAttractor(scale=c),
            reactive=ReactiveRMP(scale=c),
            joint_limits=JointLimitRMP(scale=10.0 * c),
        )
        torch.testing.assert_close(rmp(q, qd, goal, a)["qdd"], ref, rtol=1e-9, atol=1e-9)


def test_vanilla_learning_drops_the_baseline():
    q, qd, goal, a = (torch.from_numpy(v) for v in _tree_states(16, seed=3))
    vl = RMPflow(baseline=False)
    out = vl(q, qd, goal, a)
    assert out["baseline"].abs().max() == 0 and out["baseline_task"].abs().max() == 0
    # reactive + joint limits only: diagonal tree, qdd_j = (s_r a_r + f_l) / (s_r + m_l)
    a_r = -3.0 * a.clamp(-1, 1) - 0.5 * qd
    a_lo, m_lo = vl.joint_limits(q - torch.from_numpy(LIM.q_min), qd)
    a_hi, m_hi = vl.joint_limits(torch.from_numpy(LIM.q_max) - q, -qd)
    ref = (a_r + m_lo * a_lo - m_hi * a_hi) / (1.0 + m_lo + m_hi)
    torch.testing.assert_close(out["qdd"], ref, rtol=1e-12, atol=1e-12)
    for i in range(4):
        np.testing.assert_allclose(
            vl.numpy(*(v[i].numpy() for v in (q, qd, goal, a)))["qdd"], ref[i], atol=1e-12
        )


@pytest.mark.parametrize("baseline", [True, False])
def test_batched_equals_one_at_a_time_and_fast_path(baseline):
    rmp = RMPflow(baseline=baseline)
    q, qd, goal, a = (torch.from_numpy(v) for v in _tree_states(10, seed=4))
    out = rmp(q, qd, goal, a)
    for i in range(10):
        single = rmp(q[i], qd[i], goal[i], a[i])  # unbatched -> NumPy/Pinocchio fast path
        for k, v in single.items():
            assert v.shape == out[k][i].shape and v.dtype == torch.float64
            torch.testing.assert_close(v, out[k][i], rtol=1e-11, atol=1e-11)


def test_fast_path_skip_of_an_inactive_joint_limit_leaf_is_exact():
    rmp = RMPflow()
    q = np.array(robot.Q_HOME)
    qd = np.full(7, 0.2)
    x2, xd2 = np.stack((q - LIM.q_min, LIM.q_max - q)), np.stack((qd, -qd))
    assert rmp.joint_limits.inactive(x2, xd2)
    _, m = rmp.joint_limits(x2, xd2)
    assert np.all(m == 0)
    assert not rmp.joint_limits.inactive(x2, 20 * xd2)  # fast enough to need braking
    assert not rmp.joint_limits.inactive(np.stack((np.full(7, 0.4), x2[1])), xd2)  # within radius
    for qi, qdi in ((q, qd), (q, 20 * qd), (LIM.q_min + 0.3, qd)):
        args = (qi, qdi, np.array([0.5, 0.1, 0.4]), np.full(7, 0.3))
        fast = rmp.numpy(*args)
        ref = rmp(*(torch.from_numpy(np.asarray(v, dtype=np.float64))[None] for v in args))
        for k, v in fast.items():
            np.testing.assert_allclose(v, ref[k][0].numpy(), rtol=1e-11, atol=1e-11)


def test_float32_within_tolerance_of_float64():
    rmp = RMPflow()
    q, qd, goal, a = (torch.from_numpy(v) for v in _tree_states(256, seed=5))
    ref = rmp(q, qd, goal, a)
    out = rmp(q.float(), qd.float(), goal.float(), a.float())
    single = rmp(q[0].float(), qd[0].float(), goal[0].float(), a[0].float())
    assert single["qdd"].dtype == torch.float32
    for k in ref:
        assert out[k].dtype == torch.float32
        err = (out[k].double() - ref[k]).abs() / (1 + ref[k].abs())
        assert err.max() < 1e-3, k
        torch.testing.assert_close(single[k].double(), ref[k][0], rtol=1e-5, atol=1e-5)


def test_no_nan_over_1e5_states_including_degenerate_ones():
    torch.set_num_threads(1)
    n = 100_000
    rng = np.random.default_rng(6)
    q = rng.uniform(LIM.q_min - 0.05, LIM.q_max + 0.05, (n, 7))
    qd = rng.normal(0, 3.0, (n, 7))
    goal = rng.uniform(-1, 1, (n, 3))
    a = rng.uniform(-3, 3, (n, 7))
    q[:1000] = 0.0  # singular (arm straight up)
    q[1000:2000] = LIM.q_min  # at the lower limits
    q[2000:3000] = LIM.q_max
    qd[3000:4000] = 0.0
    kin = PandaKinematics()
    x = kin.torch(torch.from_numpy(q[4000:6000]), torch.zeros(2000, 7, dtype=torch.float64))[0]
    goal[4000:6000] = x.numpy()  # zero goal distance
    qd[5000:6000] = 0.0
    a[6000:7000] = 0.0
    for kind in ("paper", "soft"):
        rmp = RMPflow(attractor=GoalAttractor(kind=kind))
        for dt in (torch.float32, torch.float64):
            out = rmp(*(torch.from_numpy(v).to(dt) for v in (q, qd, goal, a)))
            for k, v in out.items():
                assert torch.isfinite(v).all(), (kind, dt, k)
        for i in (0, 1000, 2000, 4000, 5000, 6000):  # the fast path on the degenerate ones
            for v in rmp.numpy(q[i], qd[i], goal[i], a[i]).values():
                assert np.all(np.isfinite(v))
    # at zero distance and rest the baseline asks for nothing
    out = RMPflow()(
        *(torch.from_numpy(v[5000:5010]) for v in (q, qd, goal)),
        torch.zeros(10, 7, dtype=torch.float64),
    )
    assert out["baseline_task"].abs().max() < 1e-12


# --------------------------------------------------------------------------- closed loop
def _double_integrator(rmp, q, qd, goal, policy, steps, dt=0.05, qdd_max=None, clip_qd=False):
    """ZOH double integrator: qdd held for dt. Returns the smallest distance to a limit."""
    qmin, qmax = torch.from_numpy(LIM.q_min), torch.from_numpy(LIM.q_max)
    vmax = torch.from_numpy(LIM.qd_max)
    worst = torch.full((q.shape[0],), float("inf"), dtype=q.dtype)
    for k in range(steps):
        qdd = rmp(q, qd, goal, policy(k))["qdd"]
        if qdd_max is not None:
            qdd = qdd.clamp(-qdd_max, qdd_max)
        qd_new = qd + qdd * dt
        if clip_qd:
            qd_new = torch.maximum(torch.minimum(qd_new, vmax), -vmax)
        q = q + 0.5 * (qd + qd_new) * dt
        qd = qd_new
        worst = torch.minimum(worst, torch.minimum(q - qmin, qmax - q).min(-1).values)
    return worst


def _maximal_residuals(scenario, towards_far, signs, hold):
    rows, cols = torch.arange(signs.shape[1])[:, None], torch.arange(7)

    def policy(k):
        if scenario == "far":  # full scale into the far limit, then back into the near one
            return towards_far if k < 150 else -towards_far
        return signs[(k // hold) * hold, rows, cols]  # random bang-bang, held `hold` steps

    return policy


@pytest.mark.parametrize("baseline", [True, False])
@pytest.mark.parametrize("env_limits", [False, True])
def test_joint_limits_are_never_crossed_under_maximal_residuals(baseline, env_limits):
    """Joints start at rest anywhere inside their limits (a third within 1% of a limit); the
    policy plays random bang-bang residuals held 1 to 40 steps, or drives every joint at full
    scale into the far limit and back. Goals are often unreachable. ``env_limits`` adds the
    env's clipping (|qdd| <= 10, |qd| <= URDF limits)."""
    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(7 + baseline + 2 * env_limits)
    B = 192
    rmp = RMPflow(baseline=baseline)
    qmin, qmax = torch.from_numpy(LIM.q_min), torch.from_numpy(LIM.q_max)
    clip = dict(qdd_max=10.0, clip_qd=True) if env_limits else {}
    for scenario in ("random", "far"):
        u = torch.rand(B, 7, generator=gen, dtype=torch.float64)
        near = torch.rand(B, 7, generator=gen, dtype=torch.float64) * 0.01
        lower = torch.rand(B, 7, generator=gen) < 0.5
        u[: B // 3] = torch.where(lower, near, 1 - near)[: B // 3]
        if scenario == "far":
            u = torch.where(lower, near, 1 - near)
        q = qmin + u * (qmax - qmin)
        goal = torch.rand(B, 3, generator=gen, dtype=torch.float64) * 3 - 1.5
        hold = torch.randint(1, 41, (B, 1), generator=gen)
        signs = torch.sign(torch.randn(300, B, 7, generator=gen, dtype=torch.float64))
        towards_far = torch.where(lower, -1.0, 1.0).double()  # a < 0 -> qdd > 0

        policy = _maximal_residuals(scenario, towards_far, signs, hold)
        worst = _double_integrator(rmp, q, torch.zeros_like(q), goal, policy, 300, **clip)
        assert worst.min() > 0, (scenario, worst.min().item())


def test_baseline_alone_reaches_goals_in_a_double_integrator():
    """Zero residual, goals 0.3-0.7 m away in the env's workspace box: every goal is reached
    (< 5 cm) within 10 s and held, at 20 Hz ZOH."""
    rng = np.random.default_rng(8)
    kin = PandaKinematics()
    q0, goals = [], []
    while len(goals) < 24:
        q = np.clip(robot.Q_HOME + rng.uniform(-0.15, 0.15, 7), LIM.q_min + 0.1, LIM.q_max - 0.1)
        g = rng.uniform([0.30, -0.40, 0.15], [0.65, 0.40, 0.60])
        if 0.3 <= np.linalg.norm(g - kin.numpy(q, np.zeros(7))[0]) <= 0.7:
            q0.append(q)
            goals.append(g)
    q, goal = torch.tensor(np.array(q0)), torch.tensor(np.array(goals))
    qd = torch.zeros_like(q)
    rmp = RMPflow()
    zero = torch.zeros_like(q)
    for k in range(400):
        qd_new = qd + rmp(q, qd, goal, zero)["qdd"] * 0.05
        q, qd = q + 0.5 * (qd + qd_new) * 0.05, qd_new
        if k == 199:
            d200 = (kin.torch(q, qd)[0] - goal).norm(dim=-1)
    d = (kin.torch(q, qd)[0] - goal).norm(dim=-1)
    assert d200.max() < 0.05 and d.max() < 0.01
