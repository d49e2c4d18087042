"""The sampled-data loop: the controller as it runs on the device, the plant in continuous time.

A scenario with ``[implementation]`` is simulated here instead of by the hybrid integration of
:mod:`exo_design.sim.hybrid`. Every h = 1/sample_rate seconds, at t_k = k h,

1. the encoder is read: q_m = quantise(q(t_k) + n_k), n_k white Gaussian noise (rad, seeded), the
   quantum being the encoder's resolution (round to the nearest count);
2. the law's step (:meth:`~exo_design.control.base.Law.step_function`; the paper's by default, whose sample
   :mod:`exo_design.control.paper` describes) computes the torque from q_m and the reference, clipped to the
   torque limits, and its next state;
3. the torque reaches the actuators ``delay`` samples later (held over a sample: zero-order hold).

The plant M q'' + C q' + G + tau_f = rho tau_a is integrated between samples by the classical
Runge-Kutta method with the torque held, in steps of at most 1 ms (one step a sample at 1 kHz and
above). The whole run is one casadi ``mapaccum`` of the compiled step over the horizon, so 20 000
samples cost one call: no integrator restarts (CVODES would be restarted at every sample, since
the held torque jumps there).
"""

from __future__ import annotations

import math
import time as _time
from typing import Any

import casadi as ca
import numpy as np

from .. import signals
from ..control.base import Controller
from ..design.certificate import Certificate
from ..errors import SimulationError
from ..model.core import Model
from .buffers import call_on_buffers
from .laws import certificate_fields, certificate_key, scenario_device, scenario_law
from .reference import reference_expressions
from .results import SimulationResult, Switch, compute_metrics
from .scenario import Scenario

__all__ = ["simulate_sampled", "controller_spec", "plant_step_function", "rk4_interval", "MAX_SUBSTEP"]

MAX_SUBSTEP = 1e-3  # s: the plant's Runge-Kutta step is at most this
_BLOWUP = 1e6


def controller_spec(scenario: Scenario, cert: Certificate) -> Controller:
    """The controller of a scenario: its law (:func:`~exo_design.sim.laws.scenario_law`) on its device (its
    ``[implementation]`` and drives)."""
    return Controller(law=scenario_law(scenario, cert), device=scenario_device(scenario))


def rk4_interval(rhs: Any, q: Any, qd: Any, h: float, *, t: Any = None) -> tuple[Any, Any]:
    """(q, qd) after ``h`` seconds of q' = qd, qd' = rhs(q, qd)[1] by the classical Runge-Kutta method in equal
    steps of at most :data:`MAX_SUBSTEP` (``rhs`` returns (q', qd'); given the interval's start time ``t``, it is
    called as rhs(q, qd, time))."""
    n_sub = max(1, math.ceil(h / MAX_SUBSTEP - 1e-9))
    dt = h / n_sub
    qq, vv = q, qd

    def at(a: Any, b: Any, k: int, c: float) -> tuple[Any, Any]:  # rhs at substep k's start plus c seconds
        return rhs(a, b) if t is None else rhs(a, b, t + k * dt + c)

    for k in range(n_sub):
        a1, b1 = at(qq, vv, k, 0.0)
        a2, b2 = at(qq + 0.5 * dt * a1, vv + 0.5 * dt * b1, k, 0.5 * dt)
        a3, b3 = at(qq + 0.5 * dt * a2, vv + 0.5 * dt * b2, k, 0.5 * dt)
        a4, b4 = at(qq + dt * a3, vv + dt * b3, k, dt)
        qq = qq + dt / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        vv = vv + dt / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4)
    return qq, vv


def plant_step_function(scenario: Scenario, plant: Model, pp: Any = None) -> Any:
    """The plant over one sample with the torque held: (q, qd, tau, rho, friction) -> (q, qd) at t_k + h.

    The classical Runge-Kutta method in steps of at most :data:`MAX_SUBSTEP`; the friction's
    smoothing speed is the scenario's (its last friction fault). ``pp``: the plant's constants (default its values;
    a casadi symbol makes them the Function's last input ``p``, so that one step serves every value of them).
    """
    N = scenario.n  # joints of this loop
    impl = scenario.implementation
    h = 1.0 / (impl.sample_rate if impl is not None else 1000.0)
    q, qd, tau, rho, fric = (ca.SX.sym(n, N) for n in ("q", "qd", "tau", "rho", "friction"))
    t0 = ca.SX.sym("t")
    v_s = next((f.v_s for f in reversed(scenario.faults) if f.kind == "friction"), 1.0)
    fd, pp = plant.function("fdyn"), (ca.DM(plant.p) if pp is None else pp)
    from ..patient.torques import interaction_expression

    def rhs(qq: Any, vv: Any, tt: Any) -> tuple[Any, Any]:
        tau_in = rho * tau - fric * ca.tanh(vv / v_s)
        if scenario.interactions:  # the wearer's own torques (exo_design.patient.torques)
            tau_in = tau_in + interaction_expression(scenario.interactions, tt, qq, vv)
        return vv, fd(qq, vv, tau_in, pp)

    qq, vv = rk4_interval(rhs, q, qd, h, t=t0)
    extra = [] if isinstance(pp, ca.DM) else [pp]  # symbolic constants: the step's last input
    return ca.Function("plant_step", [q, qd, tau, rho, fric, t0, *extra], [qq, vv],
                       ["q", "qd", "tau", "rho", "friction", "t", *(["p"] if extra else [])],
                       ["q_next", "qd_next"])  # fmt: skip


def _step_function(scenario: Scenario, plant: Model, controller: Model, law: Any,
                   trace: bool = False) -> tuple[Any, int, int]:  # fmt: skip
    """The controller's sample and the plant's interval as one casadi Function (z, w) -> (z+, out).

    z = (q, qd, the controller's state, the torques in flight (delay x 5)); w = (t_k, rho, friction, noise, d, the
    plant's constants, the controller's constants), d the offset of a reference started at the measured pose (unused
    for a fixed start). The constants are inputs, so that one Function serves every plant and fitted controller of a
    campaign (:func:`_step`).
    """
    N = scenario.n  # joints of this loop
    impl = scenario.implementation
    assert impl is not None
    n_p, n_c = int(plant.p.size), int(controller.p.size)
    pp, pc = ca.SX.sym("pp", n_p), ca.SX.sym("pc", n_c)
    ctrl = Controller(law=law, device=scenario_device(scenario)).step_function(controller, pc)
    d = impl.delay
    ns = int(ctrl.size1_in(4))
    nz = 2 * N + ns + N * d
    z = ca.SX.sym("z", nz)
    w = ca.SX.sym("w", 1 + 4 * N)
    t, rho, fric, noise, start = w[0], w[1 : 1 + N], w[1 + N : 1 + 2 * N], w[1 + 2 * N : 1 + 3 * N], w[1 + 3 * N :]
    q, qd, cst, buf_tau = z[0:N], z[N : 2 * N], z[2 * N : 2 * N + ns], z[2 * N + ns :]
    q_d, qd_d, qdd_d = reference_expressions(scenario.reference, t, start)
    qm = q + noise
    if impl.resolution > 0:
        qm = impl.resolution * ca.floor(qm / impl.resolution + 0.5)
    tau, cst_n, u, eps = ctrl(qm, q_d, qd_d, qdd_d, cst, pc)
    if d > 0:  # the device applies a torque `delay` samples after it was computed
        tau_a, new_tau = buf_tau[0:N], ca.vertcat(buf_tau[N:], tau)
    else:
        tau_a, new_tau = tau, ca.SX(0, 1)
    qq, vv = plant_step_function(scenario, plant, pp)(q, qd, tau_a, rho, fric, t, pp)
    z_next = ca.vertcat(qq, vv, cst_n, new_tau)
    out = ca.vertcat(q, qd, cst[0 : 2 * N + 2], q_d, qd_d, u, tau_a, eps)
    if trace:  # the controller's own inputs and outputs (for comparing an implementation of its step)
        out = ca.vertcat(out, qm, qdd_d, tau, cst)
    return ca.Function("sampled_step", [z, ca.vertcat(w, pp, pc)], [z_next, out]), nz, int(out.shape[0])


def simulate_sampled(design: Any, scenario: Scenario, cert: Certificate, plant: Model, controller: Model, *,
                     compile_c: bool = True, trace: dict[str, np.ndarray] | None = None,
                     law: Any = None) -> SimulationResult:  # fmt: skip
    """Simulate a scenario with ``[implementation]`` (see the module docstring).

    ``trace``, when given a dict, receives the controller's inputs and outputs at every sample
    (``t``, ``q`` measured, ``q_d``, ``qd_d``, ``qdd_d``, ``state``, ``tau``, ``u``, ``eps``), so that
    an implementation of the step (the exported C) can be compared with it sample by sample. ``law`` runs in
    place of the paper's (:func:`exo_design.sim.hybrid.simulate`).
    """
    N = scenario.n  # joints of this loop
    wall0 = _time.perf_counter()
    impl = scenario.implementation
    assert impl is not None
    the_law = law if law is not None else scenario_law(scenario, cert)
    step, nz, _ = _step(scenario, cert, plant, controller, compile_c, trace is not None, the_law)
    h = 1.0 / impl.sample_rate
    K = max(1, round(scenario.horizon * impl.sample_rate))
    t = h * np.arange(K)
    rho, fric = np.ones((K, N)), np.zeros((K, N))
    for f in sorted(scenario.faults, key=lambda f: f.time):
        on = t >= f.time - 1e-12
        if f.kind == "effectiveness":
            rho[on] = f.rho
        else:
            fric[on] = f.f
    noise = (np.random.default_rng(impl.seed).normal(0.0, impl.noise, size=(K, N)) if impl.noise > 0
             else np.zeros((K, N)))  # fmt: skip
    from .start import start_offset

    start = np.broadcast_to(start_offset(scenario), (K, N))
    consts = np.concatenate([np.asarray(plant.p, dtype=float).ravel(), np.asarray(controller.p, dtype=float).ravel()])
    # (K, inputs) in C order: casadi's column-major (inputs, K), a chunk of rows one contiguous block
    WT = np.column_stack([t, rho, fric, noise, start, np.broadcast_to(consts, (K, consts.size))])
    from .loop import initial_threshold, measured_premises, premise_certificate

    T0 = initial_threshold(scenario, cert, the_law)
    c0 = the_law.device_initial(controller, np.asarray(scenario.q0, dtype=float),
                                np.asarray(scenario.x_hat0, dtype=float), T0)  # fmt: skip
    z0 = np.concatenate([scenario.q0, scenario.qd0, c0, np.zeros(nz - 2 * N - len(c0))])
    # (z = q, qd, the controller's state, the commands and torques in flight: zero before the first sample)
    int0 = _time.perf_counter()
    parts, z = [], np.asarray(z0, dtype=float)
    for lo in range(0, K, _CHUNK):
        n = min(_CHUNK, K - lo)
        try:  # on numpy memory (casadi's buffers): each output comes back as (samples, entries)
            zs, out = call_on_buffers(_accumulated(step, n), [z, WT[lo : lo + n]])
        except RuntimeError as exc:
            raise SimulationError(f"the sampled loop failed: {str(exc).splitlines()[-1][:200]}", time=float(t[lo]),
                                  state=z) from None  # fmt: skip
        z = zs[-1]
        parts.append(out)
        signals.raise_if_pending()  # an interrupt ends the run between chunks (exit 130)
    integration = _time.perf_counter() - int0
    O = np.concatenate(parts)  # (K, nout)
    states = O[:, : 4 * N]
    bad = ~np.isfinite(O).all(axis=1) | (np.abs(states).max(axis=1) > _BLOWUP)
    if bad.any():
        j = int(np.argmax(bad))
        raise SimulationError(f"the sampled loop blew up at t = {t[j]:.6g} s", time=float(t[j]),
                              state=O[max(j - 1, 0), : 4 * N])  # fmt: skip
    if trace is not None:
        c0 = 4 * N + 2 + 4 * N + 1
        trace.update(t=t, q=O[:, c0 : c0 + N], qdd_d=O[:, c0 + N : c0 + 2 * N], tau=O[:, c0 + 2 * N : c0 + 3 * N],
                     state=O[:, c0 + 3 * N :], q_d=O[:, 4 * N + 2 : 5 * N + 2], qd_d=O[:, 5 * N + 2 : 6 * N + 2],
                     u=O[:, 6 * N + 2 : 7 * N + 2], eps=O[:, 8 * N + 2])  # fmt: skip
    Tcol = O[:, 4 * N + 1]
    jumps = np.nonzero(Tcol[1:] > Tcol[:-1])[0] + 1
    if len(jumps) > scenario.max_switches:
        j = int(jumps[scenario.max_switches])
        raise SimulationError(f"more than solver.max_switches = {scenario.max_switches} switches by t = "
                              f"{t[j]:.6g} s", time=float(t[j]), state=O[j, : 4 * N])  # fmt: skip
    sigma = the_law.sigma
    switches = tuple(Switch(float(t[j]), float(O[j, 4 * N]), float(Tcol[j - 1]), float(Tcol[j]),
                            1.0 / (sigma * float(Tcol[j]))) for j in jumps)  # fmt: skip
    stride = max(1, round(scenario.output_dt * impl.sample_rate))
    keep = np.arange(0, K, stride)
    if keep[-1] != K - 1:
        keep = np.append(keep, K - 1)
    O, tk = O[keep], t[keep]
    c = 4 * N + 2
    q, qd, xh = O[:, 0:N], O[:, N : 2 * N], O[:, 2 * N : 4 * N]
    q_d, qd_d, u, tau, eps = O[:, c : c + N], O[:, c + N : c + 2 * N], O[:, c + 2 * N : c + 3 * N], \
        O[:, c + 3 * N : c + 4 * N], O[:, c + 4 * N]  # fmt: skip
    mode = np.searchsorted(np.array([s.time for s in switches]), tk, side="right")

    tau_h = None
    if scenario.interactions:  # the wearer's torque at the samples, the same expression the plant step saw
        from ..patient.torques import interaction_values

        tau_h = interaction_values(scenario.interactions, tk, q, qd)
    delta, delta_bound = measured_premises(scenario, premise_certificate(cert, the_law), plant, t=tk, q=q, qd=qd,
                                           x1=q_d - q, x2=qd_d - qd, x_hat=xh, u=u, tau=tau, rho=rho[keep],
                                           friction=fric[keep], interaction=tau_h)  # fmt: skip
    result = SimulationResult(
        scenario=scenario.name, design=design.name, t=tk, q=q, qd=qd, q_d=q_d, qd_d=qd_d, x1=q_d - q, x2=qd_d - qd,
        x_hat=xh, u=u, tau=tau, eps=eps, theta=O[:, 4 * N], T=O[:, 4 * N + 1], rho=rho[keep], friction=fric[keep],
        mode=mode.astype(np.int32), switches=switches,
        fault_times=tuple(sorted({f.time for f in scenario.faults})), horizon=scenario.horizon,
        wall_time=_time.perf_counter() - wall0, metrics={}, **certificate_fields(cert), delta=delta,
        delta_bound=delta_bound,
        patient=scenario.patient.label() if scenario.patient is not None else "",
        interaction=tau_h,
    )  # fmt: skip
    m = compute_metrics(result)
    m["integration_time"] = integration
    m["sample_rate"] = impl.sample_rate
    return result.with_metrics(m)


_steps: dict[str, tuple[Any, int, int]] = {}
_CHUNK = 1000  # samples per mapaccum call (building a mapaccum costs time in proportion to its length)
_accumulators: dict[tuple[int, int], tuple[Any, Any]] = {}


def _accumulated(step: Any, n: int) -> Any:
    """``step.mapaccum(n)``, built once per step Function and length."""
    key = (id(step), n)
    hit = _accumulators.get(key)
    if hit is None or hit[0] is not step:
        if len(_accumulators) > 64:
            _accumulators.clear()
        hit = (step, step.mapaccum(f"sampled_run{n}", n))
        _accumulators[key] = hit
    return hit[1]


def _step(scenario: Scenario, cert: Certificate, plant: Model, controller: Model, compile_c: bool,
          trace: bool, law: Any) -> tuple[Any, int, int]:  # fmt: skip
    """The step Function, built once per (scenario, law, model forms) and compiled to C when possible; the models'
    constants are its inputs (:func:`_step_function`), so a campaign's plants and fitted controllers share it."""
    import dataclasses
    import hashlib

    # Only what enters the step's expression: not the horizon, the initial state (with a fixed eps), the fault
    # times and levels or the noise (inputs of the run), the output spacing, nor the models' constants (inputs);
    # the law itself (its gains and its anti-peaking levels, which may follow the initial state) does.
    faults = tuple(dataclasses.replace(f, time=0.0, rho=(), f=()) for f in scenario.faults)
    impl = dataclasses.replace(scenario.implementation, noise=0.0, seed=0)
    sup = dataclasses.replace(scenario.supervisor, eps=None)  # a fixed eps enters the initial T only
    ref = dataclasses.replace(scenario.reference, start_offset=())  # the measured start's offset: an input (w)
    sc = dataclasses.replace(scenario, design=None, horizon=0.0, output_dt=0.0, source="", sha256="", name="",
                             description="", q0=(), qd0=(), x_hat0=(), faults=faults, implementation=impl,
                             max_switches=0, supervisor=sup, reference=ref, plant_overrides=(),
                             patient=None)  # fmt: skip  (the drawn constants and the wearer enter as constants)
    parts = (repr(sc), *certificate_key(cert), plant.form, plant.compiled.key, plant.params.names,
             controller.form, controller.compiled.key, controller.params.names, compile_c, trace, repr(law),
             controller.params.values if law.reads_constants else ())
    key = hashlib.sha256(repr(parts).encode()).hexdigest()
    if key not in _steps:
        if len(_steps) > 16:
            _steps.clear()
        f, nz, nout = _step_function(scenario, plant, controller, law, trace)
        if compile_c:
            from ..jit import compiled

            f = compiled(f)
        _steps[key] = (f, nz, nout)
    return _steps[key]
