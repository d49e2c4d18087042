"""The closed loop as one casadi expression: the plant, and the law of :mod:`exo_design.control` that drives it.

Signals (n joints, the scenario's arm: 5 for the paper; SI units):

* tracking error x1 = q_d - q, x2 = qd_d - qd; the measurement is y = x1 only (C = [I 0]);
* the law (:class:`~exo_design.control.base.Law`; the paper's by default, :mod:`exo_design.control.paper`) gives
  the command u (rad/s^2), the torque tau (N m), clipped here to the torque limits, and the gain eps from the
  measured angle, the reference and its own states w; their rates w' and the switching supervisor's theta';
* plant: M(q) qdd + C(q, qd) qd + G(q) + tau_f = rho tau, tau_f = f tanh(qd / v_s) (+ the wearer's torques);
* the premise's signal delta = x2' - rho u (Assumption 1's delta(t, x), the paper's own definition:
  x2' = rho u + delta), recorded at every output sample by :func:`measured_premises` from the plant's
  forward dynamics at the stored state and applied torque (not by differences);
* supervisor: eps = 1/(sigma T) with T the current threshold, a state with zero rate; a switch (theta reaching
  a T) multiplies it by a (:mod:`exo_design.sim.hybrid` locates it).

The state is z = (q, qd, w, theta, T) (for the paper's law w = (x1_hat, x2_hat): 4n + 2, 22 for five joints); the
parameters p = (rho, f, t0, h, plant constants, d) hold the fault in force, the window [t0, t0 + h]
(integrated in normalised time s = (t - t0)/h), the plant's constants and the offset d of a reference started at the
measured pose (``[reference] start = "measured"``; unused otherwise), so that one compiled loop serves every sampled
plant and every start of a campaign.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..control.base import Law, clip
from ..control.paper import PaperLaw
from ..design.certificate import Certificate
from ..model.core import Model
from .reference import reference_expressions
from .scenario import Scenario

__all__ = ["ClosedLoop", "build_loop", "initial_state", "initial_threshold", "measured_premises",
           "premise_certificate"]




@dataclass(frozen=True)
class ClosedLoop:
    """The compiled closed loop of one scenario and law.

    Attributes
    ----------
    dae : casadi.Function
        The right-hand side in casadi's DAE signature (t = s, x = z, p), compiled to C when possible.
    outputs : casadi.Function
        (t, z, d) -> (q_d, qd_d, u, tau, eps, x_hat): the signals stored with the states (d: the measured start's
        offset, as in p; x_hat the law's estimate of (x1, x2)).
    sigma, a : float
        The switching law's sigma and growth factor.
    adaptation : bool
    eps_floor : float
    """

    dae: Any
    outputs: Any
    sigma: float
    a: float
    adaptation: bool
    eps_floor: float
    law: Law

    def eps_of_T(self, T: float) -> float:
        return max(1.0 / (self.sigma * T), self.eps_floor)


def build_loop(scenario: Scenario, cert: Certificate, plant: Model, controller: Model, *,
               compile_c: bool = True, parametric_plant: bool = False,
               law: Law | None = None) -> ClosedLoop:  # fmt: skip
    """Build the closed loop of ``scenario`` (see the module docstring) around ``law``, by default the scenario's
    (:func:`~exo_design.sim.laws.scenario_law`).

    With ``parametric_plant`` the plant's constants are read from ``p`` at run time (one compiled
    loop serves every sampled plant); otherwise they are folded into the expression (faster for a
    single plant; ``p`` still carries them, unused).
    """
    from .laws import scenario_law

    n = scenario.n
    if plant.n_joints != n or controller.n_joints != n:
        from ..errors import ConfigError

        raise ConfigError(f"the scenario is for {n} joints; the plant's model has {plant.n_joints}, the controller's "
                          f"{controller.n_joints}", file=scenario.source, key="plant.links")  # fmt: skip
    law = scenario_law(scenario, cert) if law is None else law
    nw = law.n_state(controller)
    pc = ca.DM(controller.p)
    lim = ca.DM(scenario.torque_limits) if scenario.torque_limits is not None else None

    def signals(t: Any, z: Any, d: Any) -> tuple[Any, Any]:
        """The reference (q_d, qd_d) and the law's side of the loop at time t and state z, the torque clipped."""
        q = z[0:n]
        q_d, qd_d, qdd_d = reference_expressions(scenario.reference, t, d)
        out = law.continuous(q, z[n : 2 * n], q_d, qd_d, qdd_d, z[2 * n : 2 * n + nw], z[2 * n + nw + 1], controller,
                             pc)  # fmt: skip
        if lim is not None:
            out = dataclasses.replace(out, tau=clip(out.tau, lim))
        return (q_d, qd_d), out

    s = ca.SX.sym("s")
    z = ca.SX.sym("z", 2 * n + nw + 2)
    p = ca.SX.sym("p", 2 * n + 2 + plant.p.size + n)
    rho, fric, t0, h = p[0:n], p[n : 2 * n], p[2 * n], p[2 * n + 1]
    plant_p, start = p[2 * n + 2 : 2 * n + 2 + plant.p.size], p[2 * n + 2 + plant.p.size :]
    q, qd = z[0:n], z[n : 2 * n]
    _, out = signals(t0 + s * h, z, start)
    v_s = next((f.v_s for f in reversed(scenario.faults) if f.kind == "friction"), 1.0)
    tau_f = fric * ca.tanh(qd / v_s)
    tau_in = rho * out.tau - tau_f
    if scenario.interactions:  # the wearer's own torques (exo_design.patient.torques)
        from ..patient.torques import interaction_expression

        tau_in = tau_in + interaction_expression(scenario.interactions, t0 + s * h, q, qd)
    qdd = plant.function("fdyn")(q, qd, tau_in, plant_p if parametric_plant else ca.DM(plant.p))
    ode = h * ca.vertcat(qd, qdd, out.rates, out.theta_rate, 0.0)
    empty = ca.SX(0, 1)
    dae = ca.Function("closed_loop", [s, z, empty, p, empty], [ode, empty, empty, empty], ca.dyn_in(), ca.dyn_out())
    t_out, d_out = ca.SX.sym("t"), ca.SX.sym("d", n)
    (o_qd, o_qdd), o = signals(t_out, z, d_out)
    outputs = ca.Function("loop_outputs", [t_out, z, d_out], [o_qd, o_qdd, o.u, o.tau, o.eps, o.x_hat],
                          ["t", "z", "d"], ["q_d", "qd_d", "u", "tau", "eps", "x_hat"])  # fmt: skip
    if compile_c:
        from ..jit import compiled

        dae = compiled(dae, jacobian=True)
        outputs = compiled(outputs)
    return ClosedLoop(dae=dae, outputs=outputs, sigma=law.sigma, a=law.a, adaptation=law.adaptation,
                      eps_floor=law.eps_floor, law=law)  # fmt: skip


def initial_state(scenario: Scenario, cert: Certificate, loop: ClosedLoop, controller: Model) -> np.ndarray:
    """z(0): q0, qd0, the law's states (the paper's: x_hat0), theta0 = T0 = 1/(sigma eps0) (or the fixed eps
    without adaptation; 1 for a law without a switched gain)."""
    T0 = initial_threshold(scenario, cert, loop.law)
    w0 = loop.law.initial(controller, np.asarray(scenario.q0, dtype=float), np.asarray(scenario.x_hat0, dtype=float))
    return np.concatenate([scenario.q0, scenario.qd0, w0, [T0, T0]])


def initial_threshold(scenario: Scenario, cert: Certificate, law: Law) -> float:
    """T0: 1/(sigma eps0) of the paper's law (the certificate's eps0, or the scenario's fixed eps without
    adaptation); 1 for a law without a switched gain."""
    if not isinstance(law, PaperLaw):
        return 1.0
    sup = scenario.supervisor
    eps0 = float(cert["switching"]["eps0"]) if sup.adaptation else float(sup.eps or cert["switching"]["eps0"])
    return 1.0 / (law.sigma * eps0)


def premise_certificate(cert: Certificate | None, law: Law) -> Certificate | None:
    """The certificate whose premise bounds the loop's delta: the paper's law's own; none for another law's loop
    (:func:`measured_premises` then gives NaN)."""
    return cert if isinstance(law, PaperLaw) else None


def measured_premises(scenario: Scenario, cert: Certificate | None, plant: Model, *, t: np.ndarray, q: np.ndarray,
                      qd: np.ndarray, x1: np.ndarray, x2: np.ndarray, x_hat: np.ndarray, u: np.ndarray,
                      tau: np.ndarray, rho: np.ndarray, friction: np.ndarray,
                      interaction: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """delta(t) = x2' - rho u at every sample, and the certificate's premise bound on ||delta|| there.

    x2' = qdd_d - qdd with qdd the plant's forward dynamics at the sample's state under the torque
    the plant receives (rho tau - f tanh(qd / v_s)): the same expression the integrator (or the
    sampled loop's Runge-Kutta step) evaluates, so delta is exact, not a difference quotient. ``interaction``
    (samples, n) is the wearer's torque the plant received (N m).

    Returns
    -------
    delta : numpy.ndarray
        (samples, n), rad/s^2.
    bound : numpy.ndarray
        (samples,), rad/s^2: c (||x1|| + ||x2||) + v (+ gamma ||u|| for derived premises); NaN where a
        derived premise does not apply (:func:`exo_design.design.premises.premise_bound`).
    """
    from ..design.premises import covers_plant, premise_bound
    from .reference import reference_values

    n = scenario.n
    _, qd_d, qdd_d = reference_values(scenario.reference, t)
    v_s = next((f.v_s for f in reversed(scenario.faults) if f.kind == "friction"), 1.0)
    tau_h = interaction if interaction is not None else np.zeros_like(q)
    qdd = plant.fdyn(q, qd, rho * tau - friction * np.tanh(qd / v_s) + tau_h)
    delta = qdd_d - np.reshape(qdd, q.shape) - rho * u
    lim = scenario.torque_limits
    clipped = np.zeros(len(t), dtype=bool)
    if lim is not None:
        clipped = (np.abs(tau) >= np.asarray(lim) * (1.0 - 1e-12)).any(axis=1)
    constants = dict(zip(plant.params.names, plant.params.values, strict=True))
    if cert is None:  # a baseline law's design: no premise of the paper's kind
        return delta, np.full(len(t), np.nan)
    if not covers_plant(cert["premises"], plant_form=plant.form, controller_form=scenario.controller_form,
                        constants=constants):  # fmt: skip
        return delta, np.full(len(t), np.nan)  # a plant outside the plant set: the derived premise says nothing of it
    return delta, premise_bound(cert["premises"], x1=x1, x2=x2, e2=x2 - x_hat[:, n:], u=u, q=q, qd_d=qd_d,
                                qdd_d=qdd_d, rho=rho, friction=friction, clipped=clipped,
                                interaction=tau_h)  # fmt: skip
