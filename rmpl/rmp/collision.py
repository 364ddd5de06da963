"""Collision-avoidance leaf RMPs (Cheng et al. 2018, RMPflow App. D; RMP2, Li et al. 2021).

Control points
    :data:`CONTROL_POINTS`: spheres ``(joint j, offset o in joint j's frame, radius r)`` on
    links 3-7, the hand and the two fingers (29 in all), fitted to the MuJoCo collision meshes
    (k-means of surface samples, ``r`` = 99th percentile of the cluster's distances; the
    union covers the meshes, ``tests/test_oracle.py``). With ``(R_j, o_j)`` the joint's world
    pose, ``v_j, w_j`` the world-aligned linear and angular velocity of its origin, ``a_j`` the
    classical acceleration of its origin and ``alpha_j`` its angular acceleration, both at
    ``q_ddot = 0`` (Pinocchio ``forwardKinematics(q, q_dot, 0)``, LOCAL_WORLD_ALIGNED)::

        r = R_j o,    p = o_j + r
        J_p = J_v,j - [r]_x J_w,j                              (3, 7)
        J_dot_p q_dot = a_j + alpha_j x r + w_j x (w_j x r)     (3,)

Distance task spaces
    For every control point ``(p, r)`` and active obstacle, ``x = d(p) - r``, with ``d`` the
    analytic signed distance from ``p`` to the obstacle's surface (negative inside) and
    ``n = grad d`` its unit normal (pointing from the obstacle to the point)::

        sphere  (c, R):         d = |p - c| - R,                       n = (p - c) / |p - c|
        box     (c, h):         u = |p - c| - h (per axis)
                                outside: d = |max(u, 0)|,  n = sign(p - c) max(u, 0) / d
                                inside:  d = max_k u_k,   n = sign(p_k - c_k) e_k (k = argmax)
        cylinder (c, R, H), upright along z:   rho = |(p - c)_xy|,  e_r = (p - c)_xy / rho
                                u_r = rho - R,  u_z = |p_z - c_z| - H
                                the box formula in the 2-D coordinates (u_r, u_z) with
                                directions (e_r, sign(p_z - c_z) e_z)

    ``x_dot = J q_dot`` with ``J = n^T J_p`` (1, 7) and ``J_dot q_dot ~ n^T J_dot_p q_dot``: the
    term ``n_dot^T p_dot`` (the distance's curvature, >= 0 outside a convex obstacle) is left
    out, as in RMPflow's reference implementation.

Leaf RMP (:class:`CollisionRMP`, the velocity-gated barrier of the joint-limit leaf, in metres).
With the approach speed ``v = max(-x_dot, 0)``::

    s(x, x_dot) = max(x - v^2 / (2 decel), 0)          distance left after braking at ``decel``
    gate(x_dot) = 1 - sigmoid(x_dot / v_gate)           ~1 approaching, 1/2 at rest, ~0 leaving
    h(s)        = max(1 - s / radius, 0)                no influence beyond ``radius``
    m(x, x_dot) = scale gate(x_dot) h(s)^2 / (s / l_m + eps_m)
    a(x, x_dot) = gain exp(-x / l_a) + damping v + brake v^2 / (2 max(x, eps_b))

``m`` grows like ``1/s`` towards contact (earlier, the faster the point approaches) and its
acceleration is a repulsion decaying over ``l_a``, a damper of the approach speed and
``brake`` times the constant deceleration that stops the point at the surface. The root sees
``M += sum m J^T J`` and ``f += sum m J^T (a - J_dot q_dot)`` over all pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rmpl import robot

# (joint index in the Pinocchio model (panda_jointj), offset in that joint's frame (m), radius)
CONTROL_POINTS: tuple[tuple[int, tuple[float, float, float], float], ...] = (
    # link 3
    (3, (-0.017, -0.019, -0.083), 0.074),
    (3, (0.083, -0.007, -0.001), 0.072),
    (3, (0.098, 0.078, 0.007), 0.070),
    (3, (0.009, 0.052, -0.015), 0.074),
    (3, (0.044, 0.033, -0.098), 0.072),
    # link 4
    (4, (-0.083, 0.018, -0.005), 0.071),
    (4, (-0.090, 0.107, -0.007), 0.074),
    (4, (0.004, 0.057, -0.005), 0.068),
    (4, (0.015, -0.027, 0.050), 0.071),
    (4, (-0.030, 0.043, 0.082), 0.073),
    # link 5
    (5, (0.002, 0.098, 0.012), 0.071),
    (5, (-0.006, 0.020, -0.008), 0.076),
    (5, (-0.002, -0.016, -0.235), 0.074),
    (5, (0.008, 0.082, -0.089), 0.076),
    (5, (-0.004, -0.008, -0.124), 0.077),
    (5, (0.004, 0.059, -0.198), 0.076),
    # link 6
    (6, (0.079, 0.054, 0.003), 0.064),
    (6, (0.036, -0.032, 0.024), 0.065),
    (6, (0.104, -0.025, -0.010), 0.063),
    (6, (-0.014, 0.013, 0.008), 0.065),
    # link 7 (flange)
    (7, (-0.011, -0.009, 0.077), 0.055),
    (7, (0.036, 0.037, 0.081), 0.054),
    # hand
    (7, (0.008, 0.005, 0.104), 0.048),
    (7, (0.053, 0.052, 0.137), 0.048),
    (7, (-0.048, -0.046, 0.105), 0.049),
    (7, (-0.001, 0.001, 0.158), 0.049),
    (7, (-0.052, -0.053, 0.155), 0.043),
    # fingers (two spheres each, along the finger to the tip at z = 0.22)
    (7, (0.013, 0.006, 0.180), 0.022),
    (7, (0.013, 0.006, 0.205), 0.022),
    (7, (-0.013, -0.006, 0.180), 0.022),
    (7, (-0.013, -0.006, 0.205), 0.022),
)

OBSTACLE_FEATURES = 10  # active, pos(3), half extents(3), one-hot(cuboid, sphere, cylinder)


class ControlPoints:
    """World positions, Jacobians and curvature terms of the control points (module docstring)."""

    def __init__(self, points=CONTROL_POINTS, model=None):
        self.model = robot.pinocchio_model() if model is None else model
        self.data = self.model.createData()
        self.joint = np.array([p[0] for p in points], dtype=int)
        self.offset = np.array([p[1] for p in points], dtype=np.float64)  # (n, 3)
        self.radius = np.array([p[2] for p in points], dtype=np.float64)  # (n,)
        self.joints = [int(j) for j in np.unique(self.joint)]
        self._idx = np.searchsorted(
            np.array(self.joints), self.joint
        )  # point -> row in per-joint arrays
        self._zero = np.zeros(self.model.nv)
        self._lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def __len__(self) -> int:
        return len(self.radius)

    def __getstate__(self):
        state = self.__dict__.copy()
        state.pop("data")
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.data = self.model.createData()

    def positions(self, q: np.ndarray) -> np.ndarray:
        """``p (n, 3)`` only (forward kinematics)."""
        pin.forwardKinematics(self.model, self.data, q)
        R = np.stack([self.data.oMi[j].rotation for j in self.joints])[self._idx]
        o = np.stack([self.data.oMi[j].translation for j in self.joints])[self._idx]
        return o + np.einsum("nij,nj->ni", R, self.offset)

    def numpy(self, q: np.ndarray, qd: np.ndarray):
        """``(p (n, 3), J_p (n, 3, 7), J_dot_p q_dot (n, 3))`` in float64."""
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q, qd, self._zero)
        pin.computeJointJacobians(m, d)
        Rs, os_, Js, v_ang, v_lin, a_ang, a_lin = [], [], [], [], [], [], []
        for j in self.joints:
            M = d.oMi[j]
            v, a = d.v[j], d.a[j]  # local spatial velocity / acceleration of joint j's frame
            Rs.append(M.rotation)
            os_.append(M.translation)
            Js.append(pin.getJointJacobian(m, d, int(j), self._lwa))
            v_ang.append(v.angular)
            v_lin.append(v.linear)
            a_ang.append(a.angular)
            a_lin.append(a.linear)
        i = self._idx
        R_j, w_l = np.stack(Rs), np.stack(v_ang)
        # world-frame angular velocity / acceleration and the classical acceleration of the
        # origin, R (a_lin + w_l x v_lin), per joint; then per control point
        w = np.einsum("nij,nj->ni", R_j, w_l)[i]
        al = np.einsum("nij,nj->ni", R_j, np.stack(a_ang))[i]
        ac = np.einsum("nij,nj->ni", R_j, np.stack(a_lin) + _cross(w_l, np.stack(v_lin)))[i]
        R, o, J6 = R_j[i], np.stack(os_)[i], np.stack(Js)[i]
        r = np.einsum("nij,nj->ni", R, self.offset)
        p = o + r
        # J_p = J_v - [r]_x J_w  ==  J_v + J_w x r  (column-wise cross product)
        Jw = J6[:, 3:]
        Jp = J6[:, :3] + _cross(Jw.transpose(0, 2, 1), r[:, None, :]).transpose(0, 2, 1)
        jdqd = ac + _cross(al, r) + _cross(w, _cross(w, r))
        return p, Jp, jdqd


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` over the last axis (broadcast); ``np.cross``'s formula without its overhead."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def obstacle_distance(p: np.ndarray, obstacles: np.ndarray):
    """Signed distances ``d (n, k)`` and unit normals ``n (n, k, 3)`` from points ``p (n, 3)``
    to the surfaces of ``k`` obstacles ``(k, 10)`` (the env's layout; inactive rows included)."""
    obstacles = np.asarray(obstacles, dtype=np.float64).reshape(-1, OBSTACLE_FEATURES)
    c, h, kind = obstacles[:, 1:4], obstacles[:, 4:7], obstacles[:, 7:10].argmax(-1)
    diff = p[:, None, :] - c[None]  # (n, k, 3)
    n_pts, k = diff.shape[:2]
    dist = np.empty((n_pts, k))
    normal = np.empty((n_pts, k, 3))
    for j in range(k):
        dj = diff[:, j]
        if kind[j] == 1:  # sphere
            nr = np.linalg.norm(dj, axis=-1)
            dist[:, j] = nr - h[j, 0]
            normal[:, j] = dj / np.maximum(nr, 1e-12)[:, None]
            continue
        if kind[j] == 0:  # axis-aligned box: 3 coordinates u_k along e_k
            u = np.abs(dj) - h[j]
            dirs = np.broadcast_to(np.eye(3), (n_pts, 3, 3)) * np.sign(dj)[:, :, None]
        else:  # upright cylinder: coordinates (u_r, u_z) along (e_r, +-e_z)
            rho = np.linalg.norm(dj[:, :2], axis=-1)
            e_r = np.zeros((n_pts, 3))
            e_r[:, :2] = dj[:, :2] / np.maximum(rho, 1e-12)[:, None]
            e_z = np.zeros((n_pts, 3))
            e_z[:, 2] = np.where(dj[:, 2] >= 0, 1.0, -1.0)
            u = np.stack((rho - h[j, 0], np.abs(dj[:, 2]) - h[j, 2]), axis=-1)
            dirs = np.stack((e_r, e_z), axis=1)
        dist[:, j], normal[:, j] = _box_like(u, dirs)
    return dist, normal


def _box_like(u: np.ndarray, dirs: np.ndarray):
    """Distance and normal from per-axis excesses ``u (n, m)`` along directions ``dirs (n,m,3)``."""
    up = np.maximum(u, 0.0)
    out = np.linalg.norm(up, axis=-1)
    inside = out <= 0.0
    n_out = np.einsum("nm,nmc->nc", up, dirs) / np.maximum(out, 1e-12)[:, None]
    kmax = u.argmax(-1)
    n_in = dirs[np.arange(len(u)), kmax]
    d = np.where(inside, u.max(-1), out)
    n = np.where(inside[:, None], n_in, n_out)
    return d, n


@dataclass(frozen=True)
class CollisionRMP:
    """1-D barrier RMP on the distance of a control sphere to an obstacle (module docstring).

    Defaults (tuned in the project env, ``docs/rmpflow.md``): ``scale = 10``,
    ``metric_length = 0.05 m`` (``l_m``), ``metric_eps = 0.01`` (``eps_m``), ``radius = 0.1 m``,
    ``velocity_gate = 0.05 m/s``, ``gain = 2 m/s^2``, ``accel_length = 0.02 m`` (``l_a``),
    ``damping = 4 s^-1``, ``brake = 2``, ``brake_eps = 0.005 m`` (``eps_b``), ``decel = 2 m/s^2``.
    """

    scale: float = 10.0
    metric_length: float = 0.05
    metric_eps: float = 0.01
    radius: float = 0.1
    velocity_gate: float = 0.05
    gain: float = 2.0
    accel_length: float = 0.02
    damping: float = 4.0
    brake: float = 2.0
    brake_eps: float = 0.005
    decel: float = 2.0

    def __post_init__(self):
        from rmpl.rmp.leaves import _positive

        _positive(
            self,
            "scale",
            "metric_length",
            "metric_eps",
            "radius",
            "velocity_gate",
            "accel_length",
            "brake_eps",
            "decel",
        )
        for name in ("gain", "damping", "brake"):
            if getattr(self, name) < 0:
                raise ValueError(f"CollisionRMP.{name}={getattr(self, name)} must be >= 0")

    def __call__(self, x: np.ndarray, xd: np.ndarray):
        """Canonical 1-D RMPs ``(a, m)``, element-wise over ``x, xd`` (NumPy, any shape)."""
        v = np.maximum(-xd, 0.0)
        s = np.maximum(x - v * v * (0.5 / self.decel), 0.0)
        h = np.maximum(1.0 - s * (1.0 / self.radius), 0.0)
        gate = 0.5 - 0.5 * np.tanh(xd * (0.5 / self.velocity_gate))
        m = self.scale * gate * (h * h) / (s / self.metric_length + self.metric_eps)
        a = (
            self.gain * np.exp(-x / self.accel_length)
            + self.damping * v
            + (0.5 * self.brake) * v * v / np.maximum(x, self.brake_eps)
        )
        return a, m


class CollisionLeaf:
    """All (control point, active obstacle) pairs pulled back to the root: ``(M_c, f_c)``."""

    def __init__(self, rmp: CollisionRMP | None = None, points: ControlPoints | None = None):
        self.rmp = CollisionRMP() if rmp is None else rmp
        self.points = ControlPoints() if points is None else points

    def __repr__(self) -> str:
        return f"CollisionLeaf({self.rmp}, {len(self.points)} points)"

    def task_spaces(self, q, qd, obstacles):
        """``(x (P,), J (P, 7), J_dot q_dot (P,))`` over the pairs with an active obstacle."""
        obs = np.asarray(obstacles, dtype=np.float64).reshape(-1, OBSTACLE_FEATURES)
        obs = obs[obs[:, 0] > 0.5]
        if len(obs) == 0:
            return np.zeros(0), np.zeros((0, 7)), np.zeros(0)
        p, Jp, jdqd = self.points.numpy(q, qd)
        d, n = obstacle_distance(p, obs)  # (N, k), (N, k, 3)
        x = (d - self.points.radius[:, None]).reshape(-1)
        J = np.einsum("nkc,ncj->nkj", n, Jp).reshape(-1, Jp.shape[-1])
        jd = np.einsum("nkc,nc->nk", n, jdqd).reshape(-1)
        return x, J, jd

    def __call__(self, q, qd, obstacles):
        """``(M_c (7, 7), f_c (7,))``; ``None`` when no pair has weight."""
        x, J, jd = self.task_spaces(q, qd, obstacles)
        if len(x) == 0:
            return None
        xd = J @ qd
        a, m = self.rmp(x, xd)
        keep = m > 0
        if not keep.any():
            return None
        J, m, rhs = J[keep], m[keep], (a - jd)[keep]
        mJ = m[:, None] * J
        return J.T @ mJ, mJ.T @ rhs
