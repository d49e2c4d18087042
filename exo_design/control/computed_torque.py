"""Computed torque with PD (Kelly, Santibanez and Loria, ch. 10): tau = M^(q) (qdd_d + Kv e_dot + Kp e) +
C^(q, v) v + G^(q), v the estimated joint rate.

With an exact model and rate the tracking error obeys e'' + Kv e' + Kp e = 0 (exponential tracking), and under
model error it reaches an ultimate bound. It is the paper's loop with a velocity source in place of the
high-gain observer and fixed gains in place of the switched eps: u = -(Kp e + Kv e_dot) is the acceleration of
the tracking error it commands (x2' = u). kp (1/s^2) and kv (1/s): one value for every joint or one per joint.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca

from .baseline import Baseline, Context, Schema, per_joint

__all__ = ["ComputedTorque"]


@dataclass(frozen=True)
class ComputedTorque(Baseline):
    """tau = M^(q) (qdd_d - u) + C^(q, v) v + G^(q), u = -(kp e + kv e_dot) (the module docstring)."""

    kp: float | tuple[float, ...] = 100.0
    kv: float | tuple[float, ...] = 20.0
    name = "computed-torque"
    #: The parameters' schema: name -> (unit, lowest (exclusive), highest, per joint).
    SCHEMA: ClassVar[Schema] = {"kp": ("1/s^2", 0.0, 1e8, True), "kv": ("1/s", 0.0, 1e4, True)}

    def torque(self, ctx: Context) -> tuple[Any, Any, Any]:
        n = ctx.q.shape[0]
        u = -(per_joint(self.kp, n) * ctx.e + per_joint(self.kv, n) * ctx.e_dot)
        return ctx.inverse_dynamics(ctx.v, ctx.qdd_d - u), u, ca.SX(0, 1)
