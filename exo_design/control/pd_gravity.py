"""PD control with gravity compensation (Takegaki and Arimoto 1981): tau = Kp e + Kd e_dot + G^(q).

With e = q_d - q and a set-point (qd_d = 0, so e_dot = -qd) this is the textbook tau = Kp e - Kd qd + G(q),
globally asymptotically stable when the model's gravity is exact. With a gravity error dG it needs
lambda_min(Kp) > sup ||d(dG)/dq|| and leaves an offset of at most sup ||dG|| / lambda_min(Kp) (Kelly, Santibanez
and Loria, *Control of Robot Manipulators in Joint Space*, ch. 7-8). The gains are diagonal: kp (N m/rad) and kd
(N m s/rad), one value for every joint or one per joint. It commands no acceleration (u = 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca

from .baseline import Baseline, Context, Schema, per_joint

__all__ = ["PDGravity"]


@dataclass(frozen=True)
class PDGravity(Baseline):
    """tau = kp e + kd e_dot + G^(q) (the module docstring)."""

    kp: float | tuple[float, ...] = 400.0
    kd: float | tuple[float, ...] = 40.0
    name = "pd-gravity"
    #: The parameters' schema: name -> (unit, lowest (exclusive), highest, per joint).
    SCHEMA: ClassVar[Schema] = {"kp": ("N m/rad", 0.0, 1e6, True), "kd": ("N m s/rad", 0.0, 1e6, True)}

    def torque(self, ctx: Context) -> tuple[Any, Any, Any]:
        n = ctx.q.shape[0]
        tau = per_joint(self.kp, n) * ctx.e + per_joint(self.kd, n) * ctx.e_dot + ctx.gravity()
        return tau, ca.SX.zeros(n, 1), ca.SX(0, 1)
