"""What the baseline laws share: a velocity source, the tracking errors, and the interface of
:mod:`exo_design.control.base` around one method, :meth:`Baseline.torque`.

A baseline has no switching gain: its schedule (theta, T) stays constant and its eps is reported as 0. It reads the
tracking error e = q_d - q_m (rad) and its estimated rate e_dot = qd_d - v (rad/s, v from
:class:`~exo_design.control.velocity.Velocity`), and gives the torque (N m), the acceleration of the tracking
error it commands (u, rad/s^2: x2' = u when the model is exact; the observer's input) and the rates of its own
states (the adaptive law's parameters). On the device its own states are advanced by forward Euler over the sample.

The device's state: (x1_hat, x2_hat) = (e, e_dot) of the last sample (a record), theta, T, the velocity source's
entries, then the law's own states.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .base import Continuous, Device, clip
from .velocity import Velocity

__all__ = ["Baseline", "Context", "Schema", "per_joint"]

#: A law's parameters: name -> (unit, lowest (exclusive), highest, per joint) (:mod:`exo_design.control.schema`).
Schema = dict[str, tuple[str, float, float, bool]]


@dataclass(frozen=True)
class Context:
    """What a baseline's torque sees: the measured angle q (rad), the error e and its estimated rate e_dot, the
    estimated joint rate v (rad/s), the reference (q_d, qd_d, qdd_d), the law's own states, the controller's
    nominal model and its constants."""

    q: Any
    e: Any
    e_dot: Any
    v: Any
    q_d: Any
    qd_d: Any
    qdd_d: Any
    own: Any
    controller: Any
    pc: Any

    def gravity(self) -> Any:
        """G^(q) of the nominal model (N m)."""
        return self.controller.function("gravload")(self.q, self.pc)

    def inverse_dynamics(self, qd: Any, qdd: Any) -> Any:
        """M^(q) qdd + C^(q, qd) qd + G^(q) of the nominal model (N m)."""
        return self.controller.torque_expression(self.q, qd, qdd, self.pc)

    def coriolis(self, qd: Any, w: Any) -> Any:
        """C^(q, qd) w of the nominal model (N m)."""
        return ca.mtimes(self.controller.function("coriolis")(self.q, qd, self.pc), w)

    def inertia(self, a: Any) -> Any:
        """M^(q) a of the nominal model (N m)."""
        return ca.mtimes(self.controller.function("inertia")(self.q, self.pc), a)


def per_joint(value: float | tuple[float, ...], n: int) -> ca.DM:
    """A gain given once for every joint or per joint, as a column."""
    v = (float(value),) * n if isinstance(value, (int, float)) else tuple(float(x) for x in value)
    return ca.DM(v)


@dataclass(frozen=True)
class Baseline(ABC):
    """The shared part of a baseline law (the module docstring); a law defines :meth:`torque`."""

    velocity: Velocity

    name = "baseline"
    adaptation = False
    reads_constants = False  # its step reads the controller's constants only through pc
    sigma = 1.0  # the schedule's constants: eps is not a baseline's
    a = 1.0
    eps_floor = 0.0

    @abstractmethod
    def torque(self, ctx: Context) -> tuple[Any, Any, Any]:
        """(tau (N m), u (rad/s^2), the own states' rates): the law itself."""

    def own_size(self, controller: Any) -> int:
        """The law's own states (0 unless it adapts)."""
        return 0

    def own_initial(self, controller: Any) -> np.ndarray:
        return np.zeros(self.own_size(controller))

    def own_bound(self, own: Any, controller: Any) -> Any:
        """The own states after an Euler step, kept where the law keeps them (its projection)."""
        return own

    def n_state(self, controller: Any) -> int:
        return self.velocity.n_state(controller.n_joints) + self.own_size(controller)

    def initial(self, controller: Any, q0: np.ndarray, x_hat0: np.ndarray) -> np.ndarray:
        return np.concatenate([self.velocity.initial(q0, x_hat0), self.own_initial(controller)])

    def continuous(self, q: Any, qd: Any, q_d: Any, qd_d: Any, qdd_d: Any, w: Any, T: Any, controller: Any,
                   pc: Any) -> Continuous:  # fmt: skip
        nv = self.velocity.n_state(controller.n_joints)
        vs, own = w[:nv], w[nv:]
        v = self.velocity.rate(q, qd, qd_d, vs)
        e, e_dot = q_d - q, qd_d - v
        tau, u, own_rate = self.torque(Context(q, e, e_dot, v, q_d, qd_d, qdd_d, own, controller, pc))
        rates = ca.vertcat(self.velocity.derivative(e, q, vs, u), own_rate)
        return Continuous(u=u, tau=tau, eps=ca.SX(0.0), x_hat=ca.vertcat(e, e_dot), rates=rates,
                          theta_rate=ca.SX(0.0))  # fmt: skip

    def step_function(self, controller: Any, device: Device, pc: Any = None) -> Any:
        N, h = controller.n_joints, 1.0 / device.sample_rate
        if self.velocity.source == "measured":
            from ..errors import ConfigError

            raise ConfigError("a measured joint rate has no device (the encoder has angles only): expected "
                              'velocity "filter" or "observer"', key="controller.velocity")  # fmt: skip
        nv, no = self.velocity.device_size(N), self.own_size(controller)
        qm, q_d, qd_d, qdd_d = (ca.SX.sym(s, N) for s in ("q", "q_d", "qd_d", "qdd_d"))
        st = ca.SX.sym("state", 2 * N + 2 + nv + no)
        theta, T = st[2 * N], st[2 * N + 1]
        vs, own = st[2 * N + 2 : 2 * N + 2 + nv], st[2 * N + 2 + nv :]
        y = q_d - qm
        v = self.velocity.device_rate(qm, qd_d, vs, h)
        e_dot = qd_d - v
        pc = ca.DM(controller.p) if pc is None else pc
        tau, u, own_rate = self.torque(Context(qm, y, e_dot, v, q_d, qd_d, qdd_d, own, controller, pc))
        if device.torque_limits is not None:
            tau = clip(tau, ca.DM(device.torque_limits))
        own_n = self.own_bound(own + h * own_rate, controller) if no else ca.SX(0, 1)
        st_n = ca.vertcat(y, e_dot, theta, T, self.velocity.device_next(y, qm, vs, v, u, h, device.observer), own_n)
        extra = [] if pc is None or isinstance(pc, ca.DM) else [pc]  # a symbolic pc: the step's sixth input
        return ca.Function("exo_controller_step", [qm, q_d, qd_d, qdd_d, st, *extra], [tau, st_n, u, ca.SX(0.0)],
                           ["q", "q_d", "qd_d", "qdd_d", "state", *(["pc"] if extra else [])],
                           ["tau", "state_next", "u", "eps"])  # fmt: skip

    def device_initial(self, controller: Any, q0: np.ndarray, x_hat0: np.ndarray, T0: float) -> np.ndarray:
        """The device's state before the first sample."""
        n = controller.n_joints
        return np.concatenate([np.zeros(2 * n), [T0, T0], self.velocity.device_initial(q0, x_hat0),
                               self.own_initial(controller)])  # fmt: skip
