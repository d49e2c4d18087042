"""Hybrid integration of the closed loop: CVODES inside casadi between switching events.

The horizon is cut at the fault times (the fault parameters are constant in between) and into
windows of ``solver.window`` seconds; each window is one call of a casadi CVODES integrator
(on the C-compiled right-hand side) with samples every ``output_dt`` or finer. The switching
condition theta = a T is an event: theta is non-decreasing, so a crossing inside a window shows as
theta_k - a T changing sign between two samples and cannot hide; it is then located by a
bracketed root solve (Illinois' regula falsi) on short integrations from the sample before, to
|theta - a T| <= 1e-12 (1 + a T). The state continues from the event with T <- a T (eps =
1/(sigma T)); every other state is continuous across the switch. (casadi's own zero-crossing
support is experimental: on this stiff loop CVODES failed at the first event.)

A failed integration or a blow-up raises :class:`~exo_design.errors.SimulationError` with the
time and the state; a result never holds NaN.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from .. import signals
from ..design.certificate import Certificate, certify_cached
from ..errors import ConfigError, SimulationError
from ..model.core import Model, build_model
from ..model.validity import check_inertia
from ..parameters import load_parameters
from .buffers import call_on_buffers, integrator_window
from .laws import certificate_fields, certificate_key
from .loop import ClosedLoop, build_loop, initial_state, measured_premises, premise_certificate
from .results import SimulationResult, Switch, compute_metrics
from .scenario import Scenario, with_design
from .start import start_offset

__all__ = ["simulate", "plant_model", "bare_plant", "controller_model"]

_BLOWUP = 1e6  # |q|, |qd| or |x_hat| beyond this is a blow-up, not a trajectory


def plant_model(scenario: Scenario) -> Model:
    """The simulated plant: its form, with nominal, sampled or overridden constants, and the wearer strapped to its
    links when the scenario has a ``[patient]`` (:mod:`exo_design.patient`: composed into the arm's links for the
    links form, added as the wearer-only chain's M, C, G to an explicit form)."""
    model = _bare_plant(scenario)
    if scenario.patient is None or scenario.plant_form == "links":
        return model
    from ..patient import wearing

    return wearing(model, scenario.patient)


def bare_plant(scenario: Scenario) -> Model:
    """The simulated plant without any wearer (the arm alone, whatever the scenario's ``[patient]``)."""
    return _bare_plant(dataclasses.replace(scenario, patient=None))


def _bare_plant(scenario: Scenario) -> Model:
    if scenario.plant_form == "links":
        return _links_model(scenario.plant_arm, patient=scenario.patient)
    which = "printed" if scenario.plant_form == "printed" else "corrected"
    try:
        params = load_parameters(scenario.plant_file, which=which)  # type: ignore[arg-type]
    except ConfigError as exc:
        raise ConfigError(f"names a parameter file that cannot be used: {exc}", file=scenario.source,
                          key="plant.file") from None  # fmt: skip
    if scenario.plant_parameters == "sampled":
        params = params.sample(np.random.default_rng(scenario.plant_seed))
    if scenario.plant_overrides:
        try:
            params = params.replace(**dict(scenario.plant_overrides))
        except ConfigError as exc:
            raise ConfigError(exc.detail, file=scenario.source, key=f"plant.overrides.{exc.key}") from None
    model = build_model(scenario.plant_form, params)
    if scenario.plant_file or scenario.plant_overrides or scenario.plant_parameters == "sampled":
        key = ("plant.overrides" if scenario.plant_overrides else "plant.file" if scenario.plant_file
               else "plant.parameters")  # fmt: skip
        check_inertia(model, file=scenario.source, key=key, extra=[scenario.q0])
    return model


def _links_model(arm: tuple[str | None, str | None, tuple[str, ...]] | None,
                 perturb: tuple[tuple[str, float], ...] = (), patient: Any = None) -> Model:  # fmt: skip
    """The recursive model of a scenario's arm (path, tip, locked), its constants scaled by ``perturb`` (RNEA and ABA
    in casadi, :mod:`exo_design.model.recursive`: O(n) per call, no sympy; the derivation stays the audit's), with
    ``patient``'s segments composed into its links."""
    from ..model.chain import load_arm, perturbed

    path, tip, locked = arm if arm is not None else (None, None, ())
    table = load_arm(path, tip=tip, locked=locked)
    if patient is not None:
        from ..patient import worn

        table = worn(table, patient)
    return build_model("links", links=perturbed(table, perturb) if perturb else table, engine="recursive")


def controller_model(scenario: Scenario) -> Model:
    """The controller's nominal model (for "links": its arm, with ``[controller] perturb`` applied), carrying the
    entered wearer when the scenario straps on a ``[patient]`` (issue 41: the device's setup enters his body mass,
    stature and sex, and its model takes de Leva's means for them; ``[controller] fitted = false`` leaves him out).
    A design's own ``[patient]`` (the wearer it was fitted to) takes the scenario's place in the controller's model.
    """
    from .fitting import entered_wearer

    design = scenario.design
    entered = design.patient if getattr(design, "patient", None) is not None else scenario.patient
    fit = entered_wearer(entered) if (entered is not None and scenario.controller_fitted) else None
    if scenario.controller_form != "links":
        model = build_model(scenario.controller_form)
        if fit is None:
            return model
        from ..patient import wearing

        return wearing(model, fit)
    return _links_model(scenario.controller_arm, scenario.controller_perturb, patient=fit)


@lru_cache(maxsize=64)
def _certify(design: Any) -> Certificate:
    """The design's certificate: cached per design in-process, and on disk across processes
    (:func:`~exo_design.design.certificate.certify_cached`, content-addressed)."""
    return certify_cached(design)


_loops: dict[str, ClosedLoop] = {}


def _loop(scenario: Scenario, cert: Certificate, plant: Model, ctrl: Model, compile_c: bool,
          parametric: bool, law: Any = None) -> ClosedLoop:  # fmt: skip
    """build_loop, cached in-process by everything the loop's expression depends on."""
    # Only what enters the loop's expression: not the horizon, the initial state, the plant's constant
    # values (a runtime parameter), the fault times and levels (runtime parameters), the tolerances.
    faults = tuple(dataclasses.replace(f, time=0.0, rho=(), f=()) for f in scenario.faults)
    sc = dataclasses.replace(scenario, design=None, horizon=0.0, output_dt=0.0, source="", sha256="", name="",
                             description="", q0=(), qd0=(), x_hat0=(), reltol=0.0, abstol=0.0, window=0.0,
                             plant_parameters="", plant_seed=0, plant_file=None, plant_overrides=(),
                             faults=faults,
                             reference=dataclasses.replace(scenario.reference, start_offset=()))  # fmt: skip
    plant_values = () if parametric else plant.params.values
    key_parts = (repr(sc), *certificate_key(cert), plant.form, plant.p.size,
                 plant.compiled.key, plant_values, ctrl.form, ctrl.params.values, compile_c, parametric,
                 repr(law))  # fmt: skip
    key = hashlib.sha256(repr(key_parts).encode()).hexdigest()
    if key not in _loops:
        if len(_loops) > 32:
            _loops.clear()
        _loops[key] = build_loop(scenario, cert, plant, ctrl, compile_c=compile_c, parametric_plant=parametric,
                                 law=law)  # fmt: skip
    return _loops[key]


@dataclass
class _Integrators:
    loop: ClosedLoop
    reltol: float
    abstol: float
    plant_p: np.ndarray
    start: np.ndarray  # the measured start's offset (rad; zeros for a fixed start): the loop's last parameters

    def window(self, k: int) -> Any:
        """An integrator over s in [0, 1] with k + 1 samples: built once per loop, tolerances and k in the thread
        (casadi takes some 10 ms to build one, and every run of a campaign needs the same few)."""
        return integrator_window(self.loop.dae, self.reltol, self.abstol, k)

    def run(self, k: int, x0: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The window's states at its k + 1 samples, (k + 1, states): the integrator called on numpy memory (a
        casadi buffer), so that no DM is built and converted; the values are the call's own."""
        f = self.window(k)
        buf, trigger = f.buffer()
        x0, p = np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(p, dtype=float)
        out = np.empty((k + 1, f.size1_out(0)))  # C order (samples, states) is casadi's column-major (states, samples)
        buf.set_arg(f.index_in("x0"), memoryview(x0))
        buf.set_arg(f.index_in("p"), memoryview(p))
        buf.set_res(f.index_out("xf"), memoryview(out))
        trigger()
        return out


def _fault_params(scenario: Scenario, t: float) -> np.ndarray:
    """(rho, f) in force just after time t (the latest fault of each kind that has started)."""
    rho, f = np.ones(scenario.n), np.zeros(scenario.n)
    for fault in scenario.faults:
        if fault.time <= t + 1e-12:
            if fault.kind == "effectiveness":
                rho = np.array(fault.rho)
            else:
                f = np.array(fault.f)
    return np.concatenate([rho, f])


def _integrate(ig: _Integrators, z0: np.ndarray, fault: np.ndarray, t0: float, h: float, k: int) -> np.ndarray:
    p = np.concatenate([fault, [t0, h], ig.plant_p, ig.start])
    try:
        Z = ig.run(k, z0, p)  # inside simulate's signals.deferred() block
    except RuntimeError as exc:
        if signals.pending() is not None:
            signals.raise_if_pending()  # an interrupt, not a failed integration
        if "KeyboardInterrupt" in str(exc):
            raise KeyboardInterrupt from None
        msg = str(exc).splitlines()[-1][:200]
        where = f"[{t0:.6g}, {t0 + h:.6g}] s"
        raise SimulationError(f"the integrator failed in {where}: {msg}", time=t0, state=z0) from None
    bad = ~np.isfinite(Z).all(axis=1) | (np.abs(Z[:, :-2]).max(axis=1) > _BLOWUP)
    if bad.any():
        j = int(np.argmax(bad))
        tb = t0 + h * j / k
        raise SimulationError(f"the closed loop blew up at t = {tb:.6g} s", time=tb, state=Z[max(j - 1, 0)])
    return Z


def _locate(
    ig: _Integrators, z0: np.ndarray, fault: np.ndarray, t0: float, dt: float, level: float
) -> tuple[float, np.ndarray]:
    """The time in (t0, t0 + dt] where theta reaches ``level``, and the state there."""
    th = z0.size - 2  # theta; T is last

    def phi(hh: float) -> tuple[float, np.ndarray]:
        zz = _integrate(ig, z0, fault, t0, hh, 1)[-1]
        return zz[th] - level, zz

    lo, f_lo = 0.0, z0[th] - level
    hi, (f_hi, z_hi) = dt, phi(dt)
    z_best, h_best = z_hi, hi
    side = 0
    tol = 1e-12 * (1.0 + abs(level))
    for _ in range(100):
        m = hi - f_hi * (hi - lo) / (f_hi - f_lo) if f_hi != f_lo else 0.5 * (lo + hi)
        if not lo < m < hi:
            m = 0.5 * (lo + hi)
        f_m, z_m = phi(m)
        h_best, z_best = m, z_m
        if abs(f_m) <= tol or hi - lo <= 1e-15 * max(1.0, t0):
            break
        if f_m > 0:
            hi, f_hi = m, f_m
            if side == -1:
                f_lo *= 0.5  # Illinois: halve the stale end
            side = -1
        else:
            lo, f_lo = m, f_m
            if side == 1:
                f_hi *= 0.5
            side = 1
    return t0 + h_best, z_best


def simulate(*, design: Any = None, scenario: Scenario, progress: Callable[[float, float], None] | None = None,
             compile_c: bool = True, parametric_plant: bool | None = None,
             certificate: Any = None, law: Any = None) -> SimulationResult:  # fmt: skip
    """Simulate a scenario.

    Parameters
    ----------
    design : Design, optional
        Overrides the scenario's design.
    scenario : Scenario
    progress : callable, optional
        Called as progress(t, horizon) after every window.
    compile_c : bool
        Compile the loop to C (default; identical numbers, faster).
    parametric_plant : bool, optional
        Read the plant's constants at run time, so that one compiled loop serves many plants (a
        campaign). Default: only when the scenario samples its plant.
    certificate : Certificate, optional
        The design's certificate, when the caller already has it (or a
        :func:`~exo_design.design.certificate.trajectory_certificate`); default: certified here (cached).
    law : exo_design.control.base.Law, optional
        The control law to run in place of the paper's (:mod:`exo_design.control`: PD with gravity compensation,
        computed torque, sliding mode, Slotine-Li); the certificate then only supplies the records' fields, and the
        measured premise's bound is NaN (a premise of the paper's law says nothing of another law's loop).

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationError
        When the integration fails or the state blows up (with the time and the state).
    """
    with signals.deferred():  # casadi is never interrupted mid-call; the loop checks after every window
        result = _simulate(design, scenario, progress, compile_c, parametric_plant, certificate, law)
    if scenario.patient is not None:  # the wearer's ranges of motion: flag a run that leaves them
        result = result.with_metrics({**result.metrics, "range_of_motion": wearer_range_metric(scenario, result)})
    from .joint_ranges import joint_range_metric

    result = result.with_metrics({**result.metrics, "joint_ranges": joint_range_metric(scenario)})
    return result


def wearer_range_metric(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """Whether the run stays inside the wearer's ranges of motion (the AAOS table on the plant's arm: the AKB
    table for the explicit forms; :func:`exo_design.patient.ranges.range_check`)."""
    from ..model.chain import load_arm
    from ..patient.ranges import load_ranges, range_check, wearer_ranges

    path, tip, locked = scenario.plant_arm if (scenario.plant_form == "links" and scenario.plant_arm) else (None, None,
                                                                                                       ())  # fmt: skip
    ranges, source = wearer_ranges(load_arm(path, tip=tip, locked=locked))
    out = range_check(result.q, result.t, ranges)
    return {**out, "table": load_ranges().name, "source": source}


def _simulate(design: Any, scenario: Scenario, progress: Callable[[float, float], None] | None, compile_c: bool,
              parametric_plant: bool | None, certificate: Any = None, law: Any = None) -> SimulationResult:  # fmt: skip
    wall0 = _time.perf_counter()
    _check_memory(scenario)
    des = design if design is not None else scenario.design
    scenario = with_design(scenario, des)  # the design's [controller] settings, where it gives them
    if law is None:
        law = des.law  # a baseline law's design names its law; None: the paper's, from the certificate
    cert = certificate if certificate is not None else (_certify(des) if des.law is None else None)
    plant, ctrl = plant_model(scenario), controller_model(scenario)
    if scenario.implementation is not None:  # the controller sampled, as on the device
        from .sampled import simulate_sampled

        return simulate_sampled(des, scenario, cert, plant, ctrl, compile_c=compile_c, law=law)
    if parametric_plant is None:  # sampled constants, or a wearer's: one compiled loop serves every draw
        parametric_plant = scenario.plant_parameters == "sampled" or (scenario.patient is not None
                                                                      and scenario.plant_form != "links")  # fmt: skip
    loop = _loop(scenario, cert, plant, ctrl, compile_c, parametric_plant, law)
    ig = _Integrators(loop, scenario.reltol, scenario.abstol, np.asarray(plant.p, dtype=float), start_offset(scenario))
    z = initial_state(scenario, cert, loop, ctrl)
    if not np.isfinite(z).all() or np.abs(z[:-2]).max() > _BLOWUP:
        raise SimulationError("the initial state is already a blow-up (|state| > 1e6)", time=0.0, state=z)
    t, t_end = 0.0, scenario.horizon
    boundaries = sorted({f.time for f in scenario.faults if f.time > 0} | {t_end})
    times, states, params = [np.array([0.0])], [z[None, :]], [_fault_params(scenario, 0.0)[None, :]]
    switches: list[Switch] = []
    th, Ti = z.size - 2, z.size - 1
    int0 = _time.perf_counter()
    while t < t_end - 1e-12:
        fault = _fault_params(scenario, t)
        nxt = min(b for b in boundaries if b > t + 1e-12)
        h = min(scenario.window, nxt - t)
        k = max(1, math.ceil(h / scenario.output_dt - 1e-9))
        Z = _integrate(ig, z, fault, t, h, k)
        ts = t + h * np.arange(k + 1) / k
        level = loop.a * z[Ti]
        crossing = np.nonzero(Z[1:, th] > level)[0] if loop.adaptation and _may_switch(loop, z[Ti]) else []
        if len(crossing) and len(switches) >= scenario.max_switches:
            raise SimulationError(f"more than solver.max_switches = {scenario.max_switches} switches by t = "
                                  f"{float(ts[int(crossing[0]) + 1]):.6g} s: the thresholds grow too slowly "
                                  "(raise switching.a) or the limit is too low", time=float(ts[int(crossing[0])]),
                                  state=Z[int(crossing[0])])  # fmt: skip
        if len(crossing):
            j = int(crossing[0])  # crossing in (ts[j], ts[j + 1]]
            t_sw, z_sw = _locate(ig, Z[j], fault, float(ts[j]), float(ts[j + 1] - ts[j]), level)
            T_old = z_sw[Ti]
            switches.append(Switch(time=t_sw, theta=float(z_sw[th]), T_old=float(T_old), T_new=float(level),
                                   eps_new=loop.eps_of_T(level)))  # fmt: skip
            z_sw = z_sw.copy()
            z_sw[Ti] = level
            times += [ts[1 : j + 1], np.array([t_sw])]
            states += [Z[1 : j + 1], z_sw[None, :]]
            params += [np.repeat(fault[None, :], j + 1, axis=0)]
            t, z = t_sw, z_sw
        else:
            times.append(ts[1:])
            states.append(Z[1:])
            params.append(np.repeat(fault[None, :], k, axis=0))
            t, z = float(ts[-1]), Z[-1]
            if abs(t - nxt) < 1e-9:
                t = nxt
        signals.raise_if_pending()
        if progress is not None:
            progress(t, t_end)
    tt = np.concatenate(times)
    ZZ = np.concatenate(states)
    PP = np.concatenate(params)
    integration = _time.perf_counter() - int0
    result = _assemble(scenario, des, cert, loop, tt, ZZ, PP, switches, _time.perf_counter() - wall0, plant)
    return result.with_metrics({**result.metrics, "integration_time": integration})


_OUT_CHUNK = 4096
BYTES_PER_SAMPLE = 2048  # the series of one stored sample, their copies while assembling, and the writer's buffers


def _available_memory() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (None where there is no such file)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _check_memory(scenario: Scenario) -> None:
    """Refuse, before integrating, a run whose stored samples would not fit in the available memory."""
    samples = math.ceil(scenario.horizon / scenario.output_dt) + 1
    need = samples * BYTES_PER_SAMPLE
    avail = _available_memory()
    if avail is not None and need > 0.8 * avail:
        raise ConfigError(f"{samples} samples need about {need / 2**30:.2f} GiB, and {avail / 2**30:.2f} GiB are "
                          "available: raise output_dt or shorten the horizon", file=scenario.source,
                          key="output_dt")  # fmt: skip


def _outputs(loop: ClosedLoop, t: np.ndarray, Z: np.ndarray, d: np.ndarray) -> list[np.ndarray]:
    """The loop's output signals at every sample, through one cached map of fixed width."""
    fm = _output_map(loop.outputs)
    n = Z.shape[0]
    parts: list[list[np.ndarray]] = []
    for lo in range(0, n, _OUT_CHUNK):
        z, tt = Z[lo : lo + _OUT_CHUNK], t[lo : lo + _OUT_CHUNK]
        m = z.shape[0]
        if m < _OUT_CHUNK:
            z = np.concatenate([z, np.repeat(z[-1:], _OUT_CHUNK - m, axis=0)])
            tt = np.concatenate([tt, np.repeat(tt[-1:], _OUT_CHUNK - m)])
        parts.append([r.T[:, :m] for r in call_on_buffers(fm, [tt, z, np.repeat(d[None, :], _OUT_CHUNK, axis=0)])])
    return [np.concatenate([part[i] for part in parts], axis=1) for i in range(len(parts[0]))]


_output_maps: dict[int, tuple[Any, Any]] = {}


def _output_map(f: Any) -> Any:
    key = id(f)
    hit = _output_maps.get(key)
    if hit is None or hit[0] is not f:
        hit = (f, f.map(_OUT_CHUNK, "serial"))
        _output_maps[key] = hit
    return hit[1]


def _may_switch(loop: ClosedLoop, T: float) -> bool:
    """No switch once eps sits at its floor (the tracking supervisor's eps_min)."""
    return not (loop.eps_floor > 0 and 1.0 / (loop.sigma * loop.a * T) <= loop.eps_floor)


def _assemble(
    scenario: Scenario, design: Any, cert: Certificate, loop: ClosedLoop, t: np.ndarray, Z: np.ndarray,
    P: np.ndarray, switches: list[Switch], wall: float, plant: Model,
) -> SimulationResult:
    q_d, qd_d, u, tau, eps, x_hat = _outputs(loop, t, Z, start_offset(scenario))
    n = scenario.n
    q, qd, x_hat = Z[:, :n], Z[:, n : 2 * n], x_hat.T
    x1, x2 = q_d.T - q, qd_d.T - qd
    mode = np.searchsorted(np.array([s.time for s in switches]), t, side="right")
    tau_h = None
    if scenario.interactions:  # the wearer's torque, the same expression the integrator saw
        from ..patient.torques import interaction_values

        tau_h = interaction_values(scenario.interactions, t, q, qd)
    delta, delta_bound = measured_premises(scenario, premise_certificate(cert, loop.law), plant, t=t, q=q, qd=qd, x1=x1,
                                           x2=x2, x_hat=x_hat, u=u.T, tau=tau.T, rho=P[:, :n],
                                           friction=P[:, n : 2 * n], interaction=tau_h)  # fmt: skip
    result = SimulationResult(
        scenario=scenario.name, design=design.name, t=t, q=q, qd=qd, q_d=q_d.T,
        qd_d=qd_d.T, x1=x1, x2=x2, x_hat=x_hat, u=u.T, tau=tau.T, eps=eps.ravel(),
        theta=Z[:, -2], T=Z[:, -1], rho=P[:, :n], friction=P[:, n : 2 * n],
        mode=mode.astype(np.int32), switches=tuple(switches),
        fault_times=tuple(sorted({f.time for f in scenario.faults})), horizon=scenario.horizon, wall_time=wall,
        metrics={}, **certificate_fields(cert), delta=delta, delta_bound=delta_bound,
        patient=scenario.patient.label() if scenario.patient is not None else "",
        interaction=tau_h,
    )  # fmt: skip
    if not all(np.isfinite(x).all() for x in (result.u, result.tau, result.eps)):
        raise SimulationError("non-finite signals in the result", time=float(t[-1]), state=Z[-1])
    return result.with_metrics(compute_metrics(result))
