"""The leaf RMPs of the paper's tree and the :class:`RMPflow` module that combines them.

Tree (paper Fig. "RMP tree"; ``docs/rmpflow.md``)::

    root  C-space q in R^7
     |- l1 reactive     task space q (identity map)           R_r = (f_r, M_r)
     |- l2 baseline     task space x = p_ee(q) (Pinocchio FK)  R_b = (f_b, M_b)
     '- l3 joint limits 14 1-D task spaces x = q_i - l_i, u_i - q_i   R_l = (f_l, M_l)

Every leaf is written in canonical form ``(a, M)`` (``f = M a``) with element-wise NumPy/torch
operations only, so one definition serves the batched torch path and the batch-1 NumPy path.

Baseline goal attractor, ``kind="paper"`` (paper Sec. 4.2; a GDS with ``G = I``, ``B = w I``,
``grad Phi = k d``)::

    d = x - x_g,  d_dot = x_dot = J q_dot
    a_b = -k d - w d_dot,        M_b = scale_b (1 + g_b exp(-|d|^2 / (2 l_g^2))) I,   f_b = M_b a_b

The paper has ``g_b = 0`` (``M_b = I``). ``g_b > 0`` (``near_boost``, length ``l_g =
near_length``) raises the baseline's weight near the goal, as the target RMPs of Cheng et al.
(2018) do: a residual bias ``a`` then shifts the equilibrium by about
``scale_r action_scale |a| / (k scale_b (1 + g_b))`` instead of ``... / (k scale_b)``
(docs/method.md; the research log at commit 8aa7a3b: imitation errors of 0.2 left the arm 5-10 cm off the goal with ``g_b = 0``).

``kind="soft"`` (the RMP2 / Isaac Lula target RMP, Li et al. 2021)::

    a_b = -k_p d / (|d| + eps) - k_d x_dot
    alpha = (1 - alpha_min) exp(-|d|^2 / (2 l_a^2)) + alpha_min
    beta  = boost exp(-|d|^2 / (2 l_b^2)) + 1 - exp(-|d|^2 / (2 l_b^2))
    M_b   = beta scale_b (alpha I + (1 - alpha) rho d_hat d_hat^T),    d_hat = d / max(|d|, eps/10)

Reactive RMP in joint space (paper Sec. 4.3, the policy's action ``a = d_q``)::

    a_r = -action_scale clip(a, -1, 1) - w_r q_dot,     M_r = scale_r I

Joint-limit RMP (after Ratliff et al. 2018 / Cheng et al. 2018; the velocity-gated barrier
metric of the RMP2 joint-limit RMP, made aware of the braking distance). Per joint and side the
1-D task space is the distance to the limit, ``x = q - q_min`` (J = +1) or ``x = q_max - q``
(J = -1), ``x_dot = J q_dot``, ``J_dot q_dot = 0``. With the approach speed
``v = max(-x_dot, 0)``::

    s(x, x_dot) = max(x - v^2 / (2 decel), 0)         distance left after braking at ``decel``
    gate(x_dot) = 1 - sigmoid(x_dot / v_gate)          ~1 moving towards the limit, ~0 leaving
    h(s)        = max(1 - s / radius, 0)               no influence beyond ``radius``
    m(x, x_dot) = scale_l gate(x_dot) h(s)^2 / (s / l_m + eps_m)
    a(x, x_dot) = omega^2 max(buffer - x, 0) - 2 omega x_dot + brake v^2 / (2 max(x, eps_b))

The metric grows like ``1/s`` as the joint approaches the limit (earlier the faster it moves),
so there the joint's acceleration becomes the leaf's own ``a``: a critically damped spring back
to ``buffer`` (``omega dt = 0.5`` at 20 Hz keeps it stable under the env's zero-order hold)
plus the braking term ``brake * v^2 / (2 x)``, ``brake`` times the constant deceleration that
stops the joint exactly at the limit (held over a ZOH step, a deceleration ``>= c v^2 / (2 x)``
keeps the joint at ``>= x (1 - 1/c)`` from the limit for the whole step).
``tests/test_rmp_algebra.py`` checks in closed loop (20 Hz ZOH double integrator, with and
without the env's |qdd| <= 10 and URDF velocity clipping) that joints started at rest inside
their limits never cross them under maximal random residuals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy.linalg.lapack import dposv as _dposv


def _eye(like, n: int):
    if isinstance(like, torch.Tensor):
        return torch.eye(n, dtype=like.dtype, device=like.device)
    return _NP_EYE[n]


_NP_EYE = {n: np.eye(n) for n in (3, 7)}


def _sigmoid_neg(z, c: float = 1.0, k: float = 1.0):
    """``c (1 - sigmoid(k z)) = c sigmoid(-k z)``; torch's is exact in float32 in the tails."""
    if isinstance(z, torch.Tensor):
        return c * torch.sigmoid(z * -k)
    c = 0.5 * c
    return c - c * np.tanh(z * (0.5 * k))


def _exp(z):
    return torch.exp(z) if isinstance(z, torch.Tensor) else np.exp(z)


def _max(z, lo: float):
    return torch.clamp(z, min=lo) if isinstance(z, torch.Tensor) else np.maximum(z, lo)


def _clip1(z):
    return (
        torch.clamp(z, -1.0, 1.0)
        if isinstance(z, torch.Tensor)
        else np.minimum(np.maximum(z, -1.0), 1.0)
    )


def _positive(obj, *names: str) -> None:
    for n in names:
        if not getattr(obj, n) > 0:
            raise ValueError(f"{type(obj).__name__}.{n}={getattr(obj, n)} must be > 0")


# (gain, damping) defaults per kind: paper k = 4, w = 2 sqrt(k); soft k_p = 2 m/s^2 and
# k_d = 2 sqrt(k_p / eps) (critically damped where the soft pull is linear, |d| << eps = 0.1 m).
_ATTRACTOR_DEFAULTS = {"paper": (4.0, 4.0), "soft": (2.0, 9.0)}


@dataclass(frozen=True)
class GoalAttractor:
    """Baseline goal attractor in end-effector space (3-D). See module docstring.

    Defaults, ``kind="paper"``: ``k = 4 s^-2``, ``w = 4 s^-1`` (``w = 2 sqrt(k)``: critically
    damped in task space), ``scale = 1`` (``M_b = I`` as in the paper). The paper's own values
    (``grad Phi = d``, i.e. ``k = 1``, and "w close to zero") also reach, at half the speed: in
    the project env with zero residual, median 8.8 s to the 5 cm goal radius vs 4.0 s
    (``docs/rmpflow.md``). ``kind="soft"``:
    ``k_p = 2 m/s^2``, ``k_d = 9 s^-1`` (critically damped in the linear zone ``|d| << eps``).
    """

    kind: str = "paper"
    gain: float | None = None  # k (paper, default 4 s^-2) or k_p (soft, default 2 m/s^2)
    damping: float | None = None  # w (paper, default 4 s^-1) or k_d (soft, default 9 s^-1)
    scale: float = 1.0  # scale_b
    # soft attractor only
    accel_eps: float = 0.1  # eps (m): |d| below which the pull becomes linear (k_p/eps)
    metric_length: float = 0.1  # l_a (m)
    min_alpha: float = 0.1  # alpha_min
    rho: float = 0.5  # weight of the d_hat d_hat^T direction far from the goal
    boost: float = 2.0  # metric boost at the goal
    boost_length: float = 0.03  # l_b (m)
    # paper attractor only: metric boost near the goal (0: the paper's M_b = I)
    near_boost: float = 0.0  # g_b
    near_length: float = 0.1  # l_g (m)

    def __post_init__(self):
        if self.kind not in ("paper", "soft"):
            raise ValueError(f"GoalAttractor.kind={self.kind!r}; allowed: 'paper', 'soft'")
        _positive(self, "accel_eps", "metric_length", "boost_length", "near_length")
        if self.near_boost < 0:
            raise ValueError(f"GoalAttractor.near_boost={self.near_boost}; must be >= 0")
        gain, damping = _ATTRACTOR_DEFAULTS[self.kind]
        if self.gain is None:
            object.__setattr__(self, "gain", gain)
        if self.damping is None:
            object.__setattr__(self, "damping", damping)

    def __call__(self, x, xd, goal):
        """Canonical RMP ``(a (..., 3), M (..., 3, 3))`` at EE position/velocity ``x, xd``."""
        d = x - goal
        eye = _eye(d, 3)
        if self.kind == "paper":
            a = (-self.gain) * d - self.damping * xd
            if self.near_boost > 0:
                n2 = (d * d).sum(-1)[..., None, None]
                w = 1 + self.near_boost * _exp(-0.5 * n2 / self.near_length**2)
                return a, self.scale * w * eye
            M = self.scale * eye
            if d.ndim > 1:
                M = (
                    M.expand(*d.shape[:-1], 3, 3)
                    if isinstance(M, torch.Tensor)
                    else np.broadcast_to(M, d.shape + (3,))
                )
            return a, M
        n = ((d * d).sum(-1))[..., None] ** 0.5
        a = -self.gain * d / (n + self.accel_eps) - self.damping * xd
        dh = d / _max(n, self.accel_eps / 10)
        S = dh[..., :, None] * dh[..., None, :]
        n2 = (n * n)[..., None]
        alpha = (1 - self.min_alpha) * _exp(-0.5 * n2 / self.metric_length**2) + self.min_alpha
        g = _exp(-0.5 * n2 / self.boost_length**2)
        beta = self.boost * g + (1 - g)
        M = beta * self.scale * (alpha * eye + (1 - alpha) * self.rho * S)
        return a, M


@dataclass(frozen=True)
class ReactiveRMP:
    """Joint-space RMP driven by the policy's residual ``a`` in [-1, 1]^7.

    ``action_scale = 3 rad/s^2`` (full residual = 3 rad/s^2 per joint), ``damping = w_r = 0.5
    s^-1`` (damps the null space of the baseline; with ``a = 0`` it is the only joint-space
    damping), ``scale = scale_r = 1`` (``M_r = I`` as in the paper).
    """

    action_scale: float = 3.0
    damping: float = 0.5
    scale: float = 1.0

    def __call__(self, qd, action):
        """Canonical RMP ``(a_r (..., 7), m_r)`` with the scalar metric ``M_r = m_r I``."""
        return (-self.action_scale) * _clip1(action) - self.damping * qd, self.scale


@dataclass(frozen=True)
class JointLimitRMP:
    """Per-joint, per-side 1-D barrier RMP on the distance to a joint limit (module docstring).

    Defaults: ``scale = 10`` (``scale_l``), ``metric_length = 0.1 rad`` (``l_m``),
    ``metric_eps = 0.01`` (``eps_m``; metric 1000 at the limit), ``radius = 0.5 rad``,
    ``velocity_gate = 0.1 rad/s``, ``omega = 10 s^-1``, ``buffer = 0.1 rad``, ``brake = 2``,
    ``brake_eps = 0.01 rad`` (``eps_b``), ``decel = 5 rad/s^2`` (half the env's |qdd| clip, so
    the braking that the metric schedules is feasible). ``scale = 0`` switches the leaf off.
    """

    scale: float = 10.0
    metric_length: float = 0.1
    metric_eps: float = 0.01
    radius: float = 0.5
    velocity_gate: float = 0.1
    omega: float = 10.0
    buffer: float = 0.10
    brake: float = 2.0
    brake_eps: float = 0.01
    decel: float = 5.0

    def __post_init__(self):
        _positive(
            self, "metric_length", "metric_eps", "radius", "velocity_gate", "brake_eps", "decel"
        )
        if self.scale < 0:
            raise ValueError(
                f"JointLimitRMP.scale={self.scale} must be >= 0 (0 switches the leaf off)"
            )

    def __call__(self, x, xd):
        """Canonical 1-D RMPs ``(a, m)``, element-wise over ``x, xd`` (any shape)."""
        v = _max(-xd, 0.0)  # approach speed
        v2 = v * v
        sc = _max(x - v2 * (0.5 / self.decel), 0.0)  # distance left after braking at `decel`
        h = _max(1.0 - sc * (1.0 / self.radius), 0.0)
        # m = scale (1 - sigmoid(xd / v_gate)) h^2 / (s / l_m + eps_m)
        gate = _sigmoid_neg(xd, self.scale * self.metric_length, 1.0 / self.velocity_gate)
        m = gate * (h * h) / (sc + self.metric_eps * self.metric_length)
        a = (
            _max(self.buffer - x, 0.0) * self.omega**2
            - (2.0 * self.omega) * xd
            + (0.5 * self.brake) * v2 / _max(x, self.brake_eps)
        )
        return a, m

    def inactive(self, x: np.ndarray, xd: np.ndarray) -> bool:
        """True if every metric is exactly 0 (``s >= radius`` everywhere): a cheap NumPy test."""
        v = max(-float(xd.min()), 0.0)
        return float(x.min()) - v * v * (0.5 / self.decel) >= self.radius


LEAVES = ("reactive", "baseline", "joint_limit")
# RMPflow's outputs and their sizes: root acceleration, each leaf's joint-space acceleration
# alone, the baseline's task-space acceleration, end-effector position and velocity.
OUTPUT_SIZES = {
    "qdd": 7,
    "reactive": 7,
    "baseline": 7,
    "baseline_task": 3,
    "joint_limit": 7,
    "ee_pos": 3,
    "ee_vel": 3,
}
# the optional collision leaf's output: (M_c + 1e-6 I)^{-1} f_c, the leaf alone (regularised)
COLLISION_OUTPUT_SIZES = {"collision": 7}
_TINY = 1e-30
# metric regulariser of the joint-limit leaf's "alone" acceleration f_l / (m_l + 1e-6): a leaf
# whose metric is far below 1e-6 (no influence) reports ~0 instead of an ill-defined ratio
_M_ALONE = 1e-6


class RMPflow(torch.nn.Module):
    """The paper's RMP tree: reactive (l1) + baseline goal attractor (l2) + joint limits (l3).

    ``forward(q, qd, goal, a)`` with ``q, qd, a`` of shape ``(..., 7)`` and ``goal`` ``(..., 3)``
    returns a dict of ``(..., k)`` tensors, ``k`` from :data:`OUTPUT_SIZES`:

    ``qdd``            the resolved root acceleration (the env's action)::

                           M = scale_r I + J^T M_b J + diag(m_lo + m_hi)
                           f = scale_r a_r + J^T M_b (a_b - J_dot q_dot) + m_lo a_lo - m_hi a_hi
                           qdd = resolve(f, M)            (rmpl.rmp.algebra.resolve)

    ``reactive``       ``a_r``: the joint acceleration of the reactive leaf alone
    ``baseline``       ``J^T (J J^T + lambda I)^{-1} (a_b - J_dot q_dot)``, ``lambda = 1e-10
                       m^2``: the minimum-norm joint acceleration realising the baseline alone
                       (the same for any full-rank ``M_b``)
    ``baseline_task``  ``a_b``: the baseline's task-space (end-effector) acceleration
    ``joint_limit``    ``(m_lo a_lo - m_hi a_hi) / (m_lo + m_hi + 1e-6)``: the joint-limit leaf
                       alone (regularised: ~0 where the leaf has no weight)
    ``ee_pos``, ``ee_vel``  ``x`` and ``x_dot = J q_dot``

    ``baseline=False`` is the paper's Vanilla Learning: the baseline leaf is left out of the tree
    (``baseline`` and ``baseline_task`` are then zero).

    An unbatched call (``q.ndim == 1``) runs :meth:`numpy`, the batch-1 fast path (NumPy +
    Pinocchio in float64, the same equations); a batched call runs the vectorised torch path
    (float32 or float64, torch FK). Both return tensors of ``q``'s dtype and device.
    """

    def __init__(
        self,
        baseline: bool = True,
        attractor: GoalAttractor | None = None,
        reactive: ReactiveRMP | None = None,
        joint_limits: JointLimitRMP | None = None,
        q_min=None,
        q_max=None,
        kinematics=None,
        jitter: float | None = None,
        collision=None,
    ):
        super().__init__()
        from rmpl import robot
        from rmpl.rmp.kinematics import PandaKinematics

        self.baseline = bool(baseline)
        self.attractor = GoalAttractor() if attractor is None else attractor
        self.reactive = ReactiveRMP() if reactive is None else reactive
        self.joint_limits = JointLimitRMP() if joint_limits is None else joint_limits
        lim = robot.joint_limits()
        self.q_min = np.array(lim.q_min if q_min is None else q_min, dtype=np.float64)
        self.q_max = np.array(lim.q_max if q_max is None else q_max, dtype=np.float64)
        if self.q_min.shape != (7,) or self.q_max.shape != (7,) or np.any(self.q_min >= self.q_max):
            raise ValueError("RMPflow: q_min/q_max must be 7 values each with q_min < q_max")
        self.kinematics = PandaKinematics() if kinematics is None else kinematics
        self.jitter = jitter
        self._lim2 = np.stack((self.q_min, -self.q_max))
        # optional collision leaf (rmpl.rmp.collision.CollisionLeaf): needs the obstacle state
        self.collision = collision
        self.output_sizes = dict(OUTPUT_SIZES)
        if collision is not None:
            self.output_sizes.update(COLLISION_OUTPUT_SIZES)
        ends = np.cumsum(tuple(self.output_sizes.values()))
        self._slices = [slice(e - n, e) for e, n in zip(ends, self.output_sizes.values())]

    def extra_repr(self) -> str:
        return (
            f"baseline={self.baseline}, {self.attractor}, {self.reactive}, {self.joint_limits}"
            + ("" if self.collision is None else f", {self.collision}")
        )

    # ------------------------------------------------------------------ torch (batched)
    def forward(self, q, qd, goal, a, obstacles=None) -> dict[str, torch.Tensor]:
        if q.ndim == 1:
            return self._forward_unbatched(q, qd, goal, a, obstacles)
        from rmpl.rmp.algebra import resolve

        dt, dev = q.dtype, q.device
        q_min = torch.as_tensor(self.q_min, dtype=dt, device=dev)
        q_max = torch.as_tensor(self.q_max, dtype=dt, device=dev)
        x, J, jdqd = self.kinematics.torch(q, qd)
        xd = (J @ qd.unsqueeze(-1)).squeeze(-1)
        a_r, s_r = self.reactive(qd, a)
        a_lo, m_lo = self.joint_limits(q - q_min, qd)
        a_hi, m_hi = self.joint_limits(q_max - q, -qd)
        m_l = m_lo + m_hi
        f_l = m_lo * a_lo - m_hi * a_hi
        M = torch.diag_embed(m_l + s_r)
        f = s_r * a_r + f_l
        qdd_b, a_b = torch.zeros_like(q), torch.zeros_like(x)
        if self.baseline:
            a_b, M_b = self.attractor(x, xd, goal)
            Jt = J.transpose(-1, -2)
            JtM = Jt @ M_b
            rhs = a_b - jdqd
            M = M + JtM @ J
            f = f + (JtM @ rhs.unsqueeze(-1)).squeeze(-1)
            A = J @ Jt + torch.as_tensor(_LAM_EYE3, dtype=dt, device=dev)
            qdd_b = (Jt @ torch.linalg.solve(A, rhs.unsqueeze(-1))).squeeze(-1)
        extra = {}
        if self.collision is not None:
            # NumPy per batch element (the collision leaf has no torch path)
            Mc, fc = self._collision_batch(q, qd, obstacles)
            M, f = M + Mc, f + fc
            extra["collision"] = torch.linalg.solve(
                Mc + _M_ALONE * torch.eye(7, dtype=dt, device=dev), fc.unsqueeze(-1)
            ).squeeze(-1)
        return {
            "qdd": resolve(f, M, jitter=self.jitter),
            "reactive": a_r,
            "baseline": qdd_b,
            "baseline_task": a_b,
            "joint_limit": f_l / (m_l + _M_ALONE),
            "ee_pos": x,
            "ee_vel": xd,
            **extra,
        }

    def _collision_batch(self, q, qd, obstacles):
        if obstacles is None:
            raise ValueError("RMPflow with a collision leaf needs the obstacle state")
        shape = q.shape[:-1]
        qn = q.detach().reshape(-1, 7).to("cpu", torch.float64).numpy()
        qdn = qd.detach().reshape(-1, 7).to("cpu", torch.float64).numpy()
        on = obstacles.detach().reshape(qn.shape[0], -1).to("cpu", torch.float64).numpy()
        Mc, fc = np.zeros((len(qn), 7, 7)), np.zeros((len(qn), 7))
        for i in range(len(qn)):
            r = self.collision(qn[i], qdn[i], on[i])
            if r is not None:
                Mc[i], fc[i] = r
        as_t = lambda z: torch.as_tensor(z, dtype=q.dtype, device=q.device)  # noqa: E731
        return as_t(Mc).reshape(*shape, 7, 7), as_t(fc).reshape(*shape, 7)

    def _forward_unbatched(self, q, qd, goal, a, obstacles=None) -> dict[str, torch.Tensor]:
        np_dtype = _NP_DTYPES.get(q.dtype)
        parts = (q, qd, goal, a)
        if self.collision is not None:
            if obstacles is None:
                raise ValueError("RMPflow with a collision leaf needs the obstacle state")
            parts = parts + (obstacles.reshape(-1),)
        if np_dtype is None or q.device.type != "cpu" or q.requires_grad:
            v = torch.cat(parts).detach().to("cpu", torch.float64).numpy()
        else:
            v = np.concatenate(tuple(t.numpy() for t in parts), dtype=np.float64)
        out = self.numpy(v[:7], v[7:14], v[14:17], v[17:24], v[24:] if len(v) > 24 else None)
        flat = np.concatenate(tuple(out.values()), dtype=np_dtype or np.float64)
        if np_dtype is None or q.device.type != "cpu":
            flat = torch.from_numpy(flat).to(q.device, q.dtype)
            return {k: flat[sl] for k, sl in zip(out, self._slices)}
        return {k: torch.from_numpy(flat[sl]) for k, sl in zip(out, self._slices)}

    # ------------------------------------------------------------------ NumPy (batch 1)
    def numpy(
        self, q, qd, goal, a, obstacles=None, *, metric: bool = False
    ) -> dict[str, np.ndarray]:
        """One state (float64 NumPy, Pinocchio kinematics); the equations of :meth:`forward`.

        With a collision leaf, ``obstacles`` is the env's obstacle state (``(3, 10)`` or flat)
        and the leaf's ``(M_c, f_c)`` (:mod:`rmpl.rmp.collision`) is added to the root.
        ``metric=True`` adds ``"metric"``: the regularised root metric ``M + jitter s I`` that
        was solved, so that ``qdd = metric^{-1} f`` (``None`` when that solve failed and the
        fallback below ran)."""
        x, J, jdqd = self.kinematics.numpy(q, qd)
        xd = J @ qd
        a_r, s_r = self.reactive(qd, a)
        # both sides of every joint limit as one (2, 7) task space: x = (q - q_min, q_max - q)
        x2, xd2 = _SIDES * q - self._lim2, _SIDES * qd
        if self.joint_limits.inactive(x2, xd2):  # every metric exactly 0: no contribution
            jl_alone = _ZEROS7
            f, diag = s_r * a_r, _ONES7 * s_r
        else:
            a2, m2 = self.joint_limits(x2, xd2)
            m_l = m2[0] + m2[1]
            f_l = m2[0] * a2[0] - m2[1] * a2[1]
            jl_alone = f_l / (m_l + _M_ALONE)
            f = s_r * a_r + f_l
            diag = m_l + s_r
        if self.baseline:
            a_b, M_b = self.attractor(x, xd, goal)
            JtM = J.T @ M_b
            rhs = a_b - jdqd
            M = JtM @ J
            f += JtM @ rhs
            qdd_b = J.T @ _posv(J @ J.T + _LAM_EYE3, rhs)
            M.flat[::8] += diag
        else:
            M, a_b, qdd_b = np.diag(diag), np.zeros(3), np.zeros(7)
        extra = {}
        if self.collision is not None:
            if obstacles is None:
                raise ValueError("RMPflow with a collision leaf needs the obstacle state")
            c = self.collision(q, qd, obstacles)
            if c is None:
                extra["collision"] = _ZEROS7
            else:
                M += c[0]
                f = f + c[1]
                Mc = c[0].copy()
                Mc.flat[::8] += _M_ALONE
                extra["collision"] = _posv(Mc, c[1])
        # resolve: (M / s + jitter I)^{-1} (f / s) == (M + jitter s I)^{-1} f,  s = tr(M) / 7
        s = M.trace() / 7.0
        if not (math.isfinite(s) and s > 0):
            s = 1.0
        M.flat[::8] += (_EPS16 if self.jitter is None else self.jitter) * s
        qdd = _posv(M, f)
        if metric:
            extra["metric"] = M.copy() if math.isfinite(qdd.sum()) else None
        if not math.isfinite(qdd.sum()):
            M.flat[::8] += 1e-3 * s
            qdd = _posv(M, f)
            if not math.isfinite(qdd.sum()):
                qdd = np.zeros(7)
        return {
            "qdd": qdd,
            "reactive": a_r,
            "baseline": qdd_b,
            "baseline_task": a_b,
            "joint_limit": jl_alone,
            "ee_pos": x,
            "ee_vel": xd,
            **extra,
        }


_NP_DTYPES = {torch.float32: np.float32, torch.float64: np.float64}
_SIDES = np.array([[1.0], [-1.0]])  # J of the lower / upper joint-limit task spaces
_ZEROS7, _ONES7 = np.zeros(7), np.ones(7)
_ZEROS7.flags.writeable = False
_ONES7.flags.writeable = False
_LAM_EYE3 = 1e-10 * np.eye(3)  # damping of the baseline-alone solve (m^2)
_EPS16 = 16.0 * float(np.finfo(np.float64).eps)


def _posv(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cholesky solve of ``A x = b`` (LAPACK dposv); NaNs if ``A`` is not positive definite."""
    _, x, info = _dposv(A, b)
    return x if info == 0 else np.full_like(b, np.nan)
