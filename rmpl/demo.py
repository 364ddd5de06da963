"""The classical oracle as a residual: a smooth demonstrator for behaviour cloning.

The learner's tree (baseline + reactive + joint limits) is affine in the residual ``a``::

    qdd(a) = qdd(0) + K a,     K[:, i] = qdd(e_i) - qdd(0)

(the reactive leaf's force ``-M_r action_scale a`` enters the resolve linearly). The oracle tree
(the same leaves plus the analytic collision leaf, :mod:`rmpl.rmp.collision`, zero residual,
and always the goal attractor, also when the learner's tree has none: Vanilla Learning)
gives ``qdd_o``. The demonstration is the residual that makes the learner's tree reproduce it::

    a* = clip(argmin_a ||qdd(0) + K a - qdd_o||, -1, 1)  = clip(K^+ (qdd_o - qdd(0)), -1, 1)

The reactive leaf is ``a_r = -action_scale a - damping qd`` with metric ``m_r I`` and the root
solves ``M_reg qdd = f`` with ``M_reg`` (the regularised root metric, :meth:`RMPflow.numpy`)
independent of ``a``, so ``K = -action_scale m_r M_reg^{-1}`` is invertible and::

    a* = clip(-M_reg (qdd_o - qdd(0)) / (action_scale m_r), -1, 1)

one evaluation of the learner's tree instead of eight (``tests/test_demo.py`` checks it against
the finite-difference ``K`` and the unclipped identity ``qdd(a*) = qdd_o``).

Unlike :class:`rmpl.heuristic.HeuristicResidual` this is continuous in the state (up to the
clip), so a small actor can imitate it. It needs the privileged obstacle state.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase


class OracleResidual(TensorDictModuleBase):
    """Residual that imitates classical RMPflow with collision avoidance (module docstring)."""

    def __init__(self, rmp: dict):
        from rmpl.stack import make_rmpflow

        super().__init__()
        self.in_keys = ["q", "qd", "goal_pos", "obstacles"]
        self.out_keys = ["action"]
        kw = {k: v for k, v in rmp.items() if k != "ctrl_cost"}
        self.learner = make_rmpflow(**{**kw, "collision": False})
        # the teacher always has the goal attractor: for VL (baseline off in the learner's
        # tree) the residual must then carry the whole reaching motion
        self.oracle = make_rmpflow(**{**kw, "collision": True, "baseline": True})
        self._eye = np.eye(7)

    def residual(self, q, qd, goal, obstacles) -> np.ndarray:
        zero = np.zeros(7)
        target = self.oracle.numpy(q, qd, goal, zero, obstacles)["qdd"]
        out = self.learner.numpy(q, qd, goal, zero, metric=True)
        gain = self.learner.reactive.action_scale * self.learner.reactive.scale
        if out["metric"] is None or gain == 0:  # the resolve's fallback ran, or a has no effect
            return self.residual_fd(q, qd, goal, target, out["qdd"])
        return np.clip(out["metric"] @ (out["qdd"] - target) / gain, -1.0, 1.0)

    def residual_fd(self, q, qd, goal, target, base) -> np.ndarray:
        """``a*`` from the finite-difference ``K`` (seven more evaluations of the tree)."""
        K = np.stack([self.learner.numpy(q, qd, goal, e)["qdd"] - base for e in self._eye], axis=1)
        a, *_ = np.linalg.lstsq(K, target - base, rcond=1e-6)
        return np.clip(a, -1.0, 1.0)

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        q, qd, g, ob = (td.get(k).detach().cpu().double().numpy() for k in self.in_keys)
        if q.ndim == 1:
            a = self.residual(q, qd, g, ob)
        else:
            a = np.stack([self.residual(*row) for row in zip(q, qd, g, ob)])
        td.set("action", torch.as_tensor(a, dtype=torch.float32, device=td.device))
        return td
