"""What every control law offers the simulation, the campaigns and the C export: one small interface.

A law is a frozen dataclass of its parameters with two faces:

* the continuous loop (:mod:`exo_design.sim.loop`): its own states ``w`` (``n_state(n)`` of them, after the
  plant's q and qd in the loop's state), :meth:`Law.signals` (the command, the torque and the gain eps from the
  measured angle, the reference and w), :meth:`Law.rates` (w') and :meth:`Law.theta_rate` (the switching
  supervisor's theta', zero for a law without one);
* the device (:mod:`exo_design.sim.sampled`, :mod:`exo_design.export`): :meth:`Law.step_function`, one sample
  of the controller as a casadi Function with the signature below, which the sampled loop runs and the export
  generates as C.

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

__all__ = ["Device", "Law", "Controller", "clip"]


@dataclass(frozen=True)
class Device:
    """How the controller runs: its rate (Hz), its computation delay (whole samples), the drives' limits (N m per
    joint, or None) and the discretisation of its continuous dynamics ("exact" or "euler")."""

    sample_rate: float = 1000.0
    delay: int = 0
    torque_limits: tuple[float, ...] | None = None
    observer: str = "exact"


class Law(Protocol):
    """A control law (the module docstring)."""

    name: str

    def n_state(self, n: int) -> int:
        """Its states in the continuous loop, for n joints."""

    def signals(self, q: Any, q_d: Any, qd_d: Any, qdd_d: Any, w: Any, T: Any, controller: Any,
                pc: Any) -> tuple[Any, Any, Any]:  # fmt: skip
        """(u, tau, eps): the command (rad/s^2), the torque before the drives' limits (N m) and the gain."""

    def rates(self, y: Any, w: Any, u: Any, eps: Any) -> Any:
        """w' given the measured tracking error y = q_d - q_m (rad)."""

    def theta_rate(self, y: Any, w: Any, x1: Any, eps: Any) -> Any:
        """theta' of the switching supervisor (0 without one)."""

    def step_function(self, controller: Any, device: Device) -> Any:
        """One sample on the device (the module docstring's signature)."""


def clip(x: Any, limit: Any) -> Any:
    """min(max(x, -limit), limit), per entry (casadi)."""
    return ca.fmin(ca.fmax(x, -limit), limit)


@dataclass(frozen=True)
class Controller:
    """A law on a device: what the sampled loop runs and ``exo-design export`` generates."""

    law: Law
    device: Device

    def step_function(self, model: Any) -> Any:
        """One sample, with ``model`` the controller's nominal model (:meth:`Law.step_function`)."""
        return self.law.step_function(model, self.device)
