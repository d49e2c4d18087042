"""Sliding mode with a boundary layer (Slotine and Sastry 1983; Slotine and Li 1991, ch. 7).

With e = q_d - q, the sliding variable s = e_dot + Lambda e, the reference rate qd_r = qd_d + Lambda e and
acceleration qdd_r = qdd_d + Lambda e_dot,

    tau = M^(q) (qdd_r + K sat(s / Phi)) + C^(q, v) qd_r + G^(q)        (sat: clipped to [-1, 1] per joint).

The gain is an acceleration (rad/s^2), so the premises in acceleration give the reaching condition joint by
joint. The command is u = -(Lambda e_dot + K sat(s / Phi)) (x2' = qdd_d - qdd = u when the model is exact); with
x2' = rho u + delta and an exact rate, s_i' = -rho_i K_i sat(s_i / Phi_i) + delta_i + (1 - rho_i) lambda_i e_dot_i.
If rho_i K_i >= F_i + eta_i, F_i bounding the last two terms, then s_i s_i' <= -eta_i |s_i| outside the layer:
s_i reaches |s_i| <= Phi_i in finite time (at most |s_i(0)| / eta_i) and stays, and thereafter |e_i| <=
Phi_i / lambda_i up to a term that decays as e^{-lambda_i t}. lam (1/s), k (rad/s^2) and phi (rad/s): one value
for every joint or one per joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca

from .baseline import Baseline, Context, Schema, per_joint

__all__ = ["SlidingMode"]


@dataclass(frozen=True)
class SlidingMode(Baseline):
    """The boundary-layer sliding mode of the module docstring."""

    lam: float | tuple[float, ...] = 10.0
    k: float | tuple[float, ...] = 20.0
    phi: float | tuple[float, ...] = 0.05
    name = "sliding-mode"
    #: The parameters' schema: name -> (unit, lowest (exclusive), highest, per joint).
    SCHEMA: ClassVar[Schema] = {"lam": ("1/s", 0.0, 1e4, True), "k": ("rad/s^2", 0.0, 1e8, True),
                                "phi": ("rad/s", 0.0, 1e4, True)}

    def torque(self, ctx: Context) -> tuple[Any, Any, Any]:
        n = ctx.q.shape[0]
        lam, k, phi = per_joint(self.lam, n), per_joint(self.k, n), per_joint(self.phi, n)
        s = ctx.e_dot + lam * ctx.e
        qd_r = ctx.qd_d + lam * ctx.e
        u = -(lam * ctx.e_dot + k * ca.fmin(ca.fmax(s / phi, -1.0), 1.0))  # x2' = u: qdd = qdd_d - u
        tau = ctx.inertia(ctx.qdd_d - u) + ctx.coriolis(ctx.v, qd_r) + ctx.gravity()
        return tau, u, ca.SX(0, 1)
