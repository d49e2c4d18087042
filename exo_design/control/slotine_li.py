"""Slotine and Li's adaptive law (Slotine and Li 1987, IJRR 6(3); Slotine and Li 1991, ch. 9).

With e = q_d - q, s = e_dot + Lambda e, qd_r = qd_d + Lambda e and qdd_r = qdd_d + Lambda e_dot,

    tau = Y(q, v, qd_r, qdd_r) pi_hat + k + K_D s,        pi_hat' = Gamma Y^T s,

Y pi + k = M(q) qdd_r + C(q, v) qd_r + G(q) the model linear in its parameters (:mod:`exo_design.model.regressor`:
the controller model's constants, or its bodies' inertial parameters). For the exact structure and rate,
V = s^T M s / 2 + pi~^T Gamma^-1 pi~ / 2 (pi~ = pi_hat - pi) has V' = -s^T K_D s, by the skew-symmetry of
M' - 2C: s and e tend to zero, pi_hat stays bounded. A bounded disturbance leaves s bounded only with the
parameters kept bounded: the projection here stops each pi_hat_j at the box pi_nom,j +- bound |pi_nom,j| (an
update that points out of the box is set to zero there; on the device the Euler step is clipped to it), which
keeps V' <= -s^T K_D s + |s| |d| and so s ultimately within ||d|| / lambda_min(K_D) (the parameters' error
stays within the box). Gamma = gamma diag(pi_nom,j^2 + (1e-6)^2), so that gamma (1/J) adapts each parameter in
proportion to its own size. lam (1/s), kd (N m s/rad): one value for every joint or one per joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from ..model.regressor import regressor, regressor_products
from .baseline import Baseline, Context, Schema, per_joint

__all__ = ["SlotineLi"]


@dataclass(frozen=True)
class SlotineLi(Baseline):
    """The adaptive law of the module docstring."""

    lam: float | tuple[float, ...] = 10.0
    kd: float | tuple[float, ...] = 20.0
    gamma: float = 1.0
    bound: float = 1.0
    name = "slotine-li"
    reads_constants = True  # Gamma and the projection box come from the nominal parameters
    #: The parameters' schema: name -> (unit, lowest (exclusive), highest, per joint).
    SCHEMA: ClassVar[Schema] = {"lam": ("1/s", 0.0, 1e4, True), "kd": ("N m s/rad", 0.0, 1e6, True),
                                "gamma": ("1/J", 0.0, 1e6, False), "bound": ("", 0.0, 100.0, False)}

    def own_size(self, controller: Any) -> int:
        return int(regressor(controller)[1].size)

    def own_initial(self, controller: Any) -> np.ndarray:
        return regressor(controller)[1].copy()

    def _box(self, controller: Any) -> tuple[ca.DM, ca.DM]:
        pi = regressor(controller)[1]
        return ca.DM(pi - self.bound * np.abs(pi)), ca.DM(pi + self.bound * np.abs(pi))

    def own_bound(self, own: Any, controller: Any) -> Any:
        lo, hi = self._box(controller)
        return ca.fmin(ca.fmax(own, lo), hi)

    def torque(self, ctx: Context) -> tuple[Any, Any, Any]:
        n = ctx.q.shape[0]
        lam, kd = per_joint(self.lam, n), per_joint(self.kd, n)
        s = ctx.e_dot + lam * ctx.e
        qd_r, qdd_r = ctx.qd_d + lam * ctx.e, ctx.qdd_d + lam * ctx.e_dot
        f, pi = regressor_products(ctx.controller)  # Y pi_hat + k and Y^T s, without forming Y
        y_pi, y_s = f(ctx.q, ctx.v, qd_r, qdd_r, ctx.own, s)
        tau = y_pi + kd * s
        rate = self.gamma * ca.DM(pi**2 + 1e-12) * y_s
        lo, hi = self._box(ctx.controller)
        out = ca.logic_or(ca.logic_and(ctx.own >= hi, rate > 0), ca.logic_and(ctx.own <= lo, rate < 0))
        return tau, -lam * ctx.e_dot, rate * ca.logic_not(out)
