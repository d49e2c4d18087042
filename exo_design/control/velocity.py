"""Where a baseline law's joint rates come from: the encoder has angles only.

* ``"filter"``: the first-order filtered derivative of the measured angle, v = s w_c / (s + w_c) q_m with the
  cutoff w_c (rad/s). Continuous: xi' = w_c (q_m - xi), v = w_c (q_m - xi) (xi(0) = q_m(0), so v(0) = 0). On the
  device, exact for a rate constant over the sample: v_k = alpha v_{k-1} + (1 - alpha) (q_k - q_{k-1}) / h,
  alpha = e^{-w_c h}.
* ``"observer"``: the paper's observer of eq. (3) at a fixed gain, the poles (p1, p2) (rad/s) of its error
  dynamics per joint (l1 = p1 + p2, l2 = -p1 p2, eps = 1), driven by the law's commanded acceleration of the
  tracking error where the law has one (computed torque and sliding mode) and by zero otherwise (then a
  high-gain differentiator). On the device, the paper's exact discretisation
  (:func:`~exo_design.control.paper.observer_matrices`).
* ``"measured"``: the plant's true rate (a tachometer; continuous loops only): the ideal source, for checking a
  law's theory apart from its estimator.

The estimate enters as x2_hat = qd_d - v (the tracking error's rate), with x1_hat = y = q_d - q_m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .paper import observer_matrices, observer_rhs

__all__ = ["Velocity", "SOURCES"]

SOURCES = ("filter", "observer", "measured")


@dataclass(frozen=True)
class Velocity:
    """A velocity source (the module docstring): ``source``, the filter's ``cutoff`` (rad/s) and the observer's
    ``poles`` (rad/s, negative)."""

    source: str = "filter"
    cutoff: float = 150.0
    poles: tuple[float, float] = (-150.0, -200.0)

    @property
    def gains(self) -> tuple[float, float]:
        """The observer's (l1, l2) at eps = 1."""
        p1, p2 = self.poles
        return p1 + p2, -p1 * p2

    def n_state(self, n: int) -> int:
        """Its states: xi (n) for the filter, x_hat (2n) for the observer, none measured."""
        return {"filter": n, "observer": 2 * n, "measured": 0}[self.source]

    def initial(self, q0: np.ndarray, x_hat0: np.ndarray) -> np.ndarray:
        """Its states at t = 0: xi = q0 (no rate yet), or the observer's x_hat0."""
        return {"filter": np.asarray(q0, dtype=float), "observer": np.asarray(x_hat0, dtype=float),
                "measured": np.zeros(0)}[self.source]  # fmt: skip

    def rate(self, q: Any, qd: Any, qd_d: Any, v: Any) -> Any:
        """The joint rate estimate (rad/s) from the measured angle q, the true rate qd (``measured`` only) and the
        source's states v."""
        n = q.shape[0]
        if self.source == "filter":
            return self.cutoff * (q - v)
        if self.source == "observer":
            return qd_d - v[n:]
        return qd

    def derivative(self, y: Any, q: Any, v: Any, u: Any) -> Any:
        """The states' rates: xi' (filter) or x_hat' (observer, driven by the commanded acceleration u)."""
        if self.source == "filter":
            return self.cutoff * (q - v)
        if self.source == "observer":
            l1, l2 = self.gains
            return observer_rhs(v, y, u, 1.0, l1, l2)
        return ca.SX(0, 1)

    def device_size(self, n: int) -> int:
        """Its entries in the device's state: (q_{k-1}, v_{k-1}) for the filter, x_hat for the observer."""
        return 2 * n if self.source != "measured" else 0

    def device_rate(self, qm: Any, qd_d: Any, v: Any, h: float) -> Any:
        """The rate estimate at this sample from the measured angle and the stored entries."""
        n = qm.shape[0]
        if self.source == "filter":
            alpha = math.exp(-self.cutoff * h)
            return alpha * v[n:] + (1.0 - alpha) * (qm - v[:n]) / h
        if self.source == "observer":
            return qd_d - v[n:]
        raise ValueError("a measured rate has no device: the encoder has angles only")

    def device_next(self, y: Any, qm: Any, v: Any, rate: Any, u: Any, h: float, discretisation: str) -> Any:
        """The stored entries for the next sample."""
        if self.source == "filter":
            return ca.vertcat(qm, rate)
        n = qm.shape[0]
        Phi, Gu, Gy = observer_matrices(self.gains, 1.0, h, discretisation)
        x1, x2 = v[:n], v[n:]
        return ca.vertcat(Phi[0][0] * x1 + Phi[0][1] * x2 + Gu[0] * u + Gy[0] * y,
                          Phi[1][0] * x1 + Phi[1][1] * x2 + Gu[1] * u + Gy[1] * y)  # fmt: skip

    def device_initial(self, q0: np.ndarray, x_hat0: np.ndarray) -> np.ndarray:
        """The stored entries before the first sample: (q0, 0) for the filter, x_hat0 for the observer."""
        if self.source == "filter":
            return np.concatenate([np.asarray(q0, dtype=float), np.zeros(len(q0))])
        return np.asarray(x_hat0, dtype=float) if self.source == "observer" else np.zeros(0)
