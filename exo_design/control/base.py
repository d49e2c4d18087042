"""What every control law offers the simulation, the campaigns and the C export: one small interface.

A law is a frozen dataclass of its parameters with two faces:

* the continuous loop (:mod:`exo_design.sim.loop`): its own states ``w`` (``n_state(controller)`` of them, after
  the plant's q and qd in the loop's state, starting at ``initial``) and :meth:`Law.continuous`: from the measured
  angle, the reference, w and the supervisor's threshold T, the command, the torque, the gain eps, the estimate
  of the tracking error, w' and theta' (:class:`Continuous`);
* the device (:mod:`exo_design.sim.sampled`, :mod:`exo_design.export`): :meth:`Law.step_function`, one sample
  of the controller as a casadi Function with the signature below, which the sampled loop runs and the export
  generates as C, and its state before the first sample (``device_initial``).

A law whose step reads the controller's constants other than through ``pc`` (Slotine-Li's adaptation gain and
projection box, from the nominal parameters) says so with ``reads_constants`` true.

A law also states its switching schedule: ``adaptation`` (whether theta moves), ``sigma`` and ``a`` (eps =
1/(sigma T), a switch multiplies T by a) and ``eps_floor``; a law without a switched gain has ``adaptation``
false.

The step's signature, for every law: inputs ``q`` (the measured angles, rad), ``q_d``, ``qd_d``, ``qdd_d`` (the
reference, rad, rad/s, rad/s^2) and ``state`` (the law's state on the device, a column); outputs ``tau`` (N m, to
apply, within the drives' limits), ``state_next``, ``u`` (the law's command, rad/s^2) and ``eps`` (the gain, or 0
for a law without one). The state starts with x_hat (the law's estimate of the tracking error (x1, x2), 2n), theta
and T (the supervisor's, constant for a law without one); the law's own entries follow.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import casadi as ca
import numpy as np

__all__ = ["Device", "Law", "Continuous", "Controller", "clip"]


@dataclass(frozen=True)
class Device:
    """How the controller runs: its rate (Hz), its computation delay (whole samples), the drives' limits (N m per
    joint, or None) and the discretisation of its continuous dynamics ("exact" or "euler")."""

    sample_rate: float = 1000.0
    delay: int = 0
    torque_limits: tuple[float, ...] | None = None
    observer: str = "exact"


@dataclass(frozen=True)
class Continuous:
    """A law's side of the continuous loop at one state (casadi expressions): the command u (rad/s^2), the torque
    before the drives' limits (N m), the gain eps, the estimate x_hat of (x1, x2) (2n), the rates of the law's
    states w and the supervisor's theta'."""

    u: Any
    tau: Any
    eps: Any
    x_hat: Any
    rates: Any
    theta_rate: Any


class Law(Protocol):
    """A control law (the module docstring)."""

    name: str
    adaptation: bool
    reads_constants: bool
    sigma: float
    a: float
    eps_floor: float

    def n_state(self, controller: Any) -> int:
        """Its states in the continuous loop, for the controller's model."""

    def initial(self, controller: Any, q0: np.ndarray, x_hat0: np.ndarray) -> np.ndarray:
        """Its states at t = 0 from the start's pose q0 and the scenario's observer start x_hat0."""

    def continuous(self, q: Any, qd: Any, q_d: Any, qd_d: Any, qdd_d: Any, w: Any, T: Any, controller: Any,
                   pc: Any) -> Continuous:  # fmt: skip
        """Its side of the loop (:class:`Continuous`) at the measured angle q (and the true rate qd, which only an
        ideal rate sensor reads), the reference, its states w and the threshold T."""

    def step_function(self, controller: Any, device: Device, pc: Any = None) -> Any:
        """One sample on the device (the module docstring's signature), with the controller's constants ``pc``
        (default: its nominal values, as numbers; a casadi symbol makes them the step's sixth input, ``pc``, so that
        one step serves every value of them)."""

    def device_initial(self, controller: Any, q0: np.ndarray, x_hat0: np.ndarray, T0: float) -> np.ndarray:
        """Its state on the device before the first sample."""


def clip(x: Any, limit: Any) -> Any:
    """min(max(x, -limit), limit), per entry (casadi)."""
    return ca.fmin(ca.fmax(x, -limit), limit)


@dataclass(frozen=True)
class Controller:
    """A law on a device: what the sampled loop runs and ``exo-design export`` generates."""

    law: Law
    device: Device

    def step_function(self, model: Any, pc: Any = None) -> Any:
        """One sample, with ``model`` the controller's nominal model (:meth:`Law.step_function`)."""
        return self.law.step_function(model, self.device, pc)
