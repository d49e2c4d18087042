"""Scenario files: what is simulated (plant, controller model, reference, faults, supervisor).

Layout (TOML; docs/guide/simulation.md has the fields; shipped examples in ``exo_design/data/scenarios``)::

    [about]       name = "..."  description = "..."          # optional
    design = "paper"                  # a design file (relative to the scenario) or shipped name,
                                      # or an inline [design] table in the design-file layout
    horizon = 20.0                    # s
    output_dt = 0.001                 # s, optional: spacing of the stored samples
    [plant]       form = "full"  parameters = "nominal" | "sampled"  seed = 0     # optional (these defaults)
                  file = "my_constants.toml"   overrides = { I13 = 0.7 }      # optional
                  links = "arm.urdf"  tip = "hand"  locked = ["j6"]     # form "links": the arm (a URDF,
                               # a link table or a shipped name: akb, second_arm); n = its moving joints
    [controller]  form = "paper"                                              # optional: its own model
                  links = ..  tip = ..  locked = ..   perturb = { mass = 1.05, com = 1.0, inertia = 0.95,
                               motor_inertia = 1.1 }      # form "links": its arm, constants scaled (0.5 to 2)
                  saturation = [..] | "auto" | {u = [..], estimates = "auto"}   # optional: anti-peaking,
                               # |u| per joint (rad/s^2), the estimates from the certified region, or both
    [reference]   kind = "sinusoid"  amplitude = 1.0  frequency = 1.0  phase = [..] or phase_over_pi = [..]
                                     offset = 0.0                 # q_di = offset + amplitude sin(frequency t + phase)
                  kind = "hold"      q = [..]
                  kind = "minimum_jerk"  times = [..]  waypoints = [[..], ..]
    [initial]     q = [..]  qd = [..]  x_hat = [..]               # rad, rad/s; x_hat (10,) optional
    [[fault]]     time = 4.0  kind = "effectiveness"  rho = 1.2   # scalar or per joint
    [[fault]]     time = 4.0  kind = "friction"  f = 0.5  v_s = 0.01   # tau_f = f tanh(qd / v_s)
    [supervisor]  kind = "estimation" | "tracking"  adaptation = true
                  eps = 0.5                   # the fixed eps when adaptation = false (default eps0)
                  dead_zone = "certificate"   # or a number (rad): w in theta-dot
                  bound = 0.02  mu_track = 1.0  eps_min = 0.01      # kind "tracking" only
    [patient]     body_mass = 75.0  sex = "male"  stature = 1.75  table = "de_leva_1996"   # optional: a wearer
                  segments = { hand = { mass = 0.5 } }     # strapped to the plant's links (exo_design.patient;
                               # sex defaults to "male", stature to the table's reference subject of that sex)
    [[interaction]]  kind = "voluntary"  torque = [..]  time = 1.0  rise = 0.1  duration = 2.0   # optional: the
                  kind = "spasticity"  gain = [..]  threshold = [..]  catch_angle = [..]  catch_width = 0.1
                                       catch_gain = 2.0  v_s = 0.01      # wearer's torques on the joints (N m;
                  kind = "tremor"  amplitude = [..]  frequency = 6.0  phase = [..]  band = [4, 12]   # Hz
                               # exo_design.patient.torques), added to what the plant receives
    [limits]      torque = [..]               # N m per joint, optional
    [solver]      reltol = 1e-9  abstol = 1e-11  window = 1.0       # optional (CVODES; window in s)
    [implementation]  sample_rate = 1000.0  delay = 0  observer = "exact" | "euler"   # optional: the
                  controller sampled (Hz, whole samples); encoder_counts = 4096 or resolution = 1e-3 (rad);
                  noise = 1e-4 (rad, standard deviation)  seed = 0       (exo_design.sim.sampled)

Scalars given for a per-joint quantity apply to every joint; a list has one entry per joint, n of
them: 5, or the plant arm's moving joints (the design's ``[arm]`` must agree). Every invalid field raises
:class:`~exo_design.errors.ConfigError` naming the file and the field; nothing is evaluated.

Limits (:data:`LIMITS`, README "Limits"), checked on load so that no scenario hangs, exhausts the
memory or overflows: horizon <= 3600 s; output_dt >= 1e-5 s and at most
:data:`MAX_SAMPLES` stored samples (horizon / output_dt); solver.window in [1e-3, 100] s,
reltol in [1e-13, 1e-3], abstol in [1e-16, 1e-3], max_switches <= 10000; angles and waypoints
within 100 rad, rates within 1e3 rad/s, frequencies within 1e3 rad/s; rho in (0, 1e3]; friction
within 1e4 N m; torque limits within 1e6 N m. A design or parameter file that cannot be used is
reported with the scenario file and the field that named it.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import describe, get_number, get_range, get_string, read_input, shipped_names
from ..control.paper import Supervisor
from ..design.sections import parse_saturation
from ..design.spec import Design, load_design, parse_design, set_fields
from ..errors import ConfigError
from ..parameters import load_parameters
from .scenario_format import (
    FORMS,
    LIMITS,
    MAX_SAMPLES,
    PLANT_PARAMETERS,
    Fault,
    Implementation,
    N,
    Reference,
    _arm,
    _arm_joints,
    _check,
    _faults,
    _implementation,
    _patient,
    _perturb,
    _reference,
    _supervisor,
    _vector,
)

__all__ = ["Scenario", "Implementation", "Reference", "Fault", "Supervisor", "load_scenario", "shipped_scenarios", "N",
           "with_design", "check_design_arm", "parse_saturation"]  # fmt: skip

@dataclass(frozen=True)
class Scenario:
    """A parsed, checked scenario (see the module docstring for the fields)."""

    name: str
    description: str
    design: Design
    horizon: float
    output_dt: float
    plant_form: str
    plant_parameters: str
    plant_seed: int
    plant_file: str | None
    plant_overrides: tuple[tuple[str, float], ...]
    controller_form: str
    reference: Reference
    q0: tuple[float, ...]
    qd0: tuple[float, ...]
    x_hat0: tuple[float, ...]
    faults: tuple[Fault, ...]
    supervisor: Supervisor
    torque_limits: tuple[float, ...] | None
    reltol: float
    abstol: float
    window: float
    source: str
    sha256: str
    max_switches: int = 1000
    implementation: Implementation | None = None
    saturation: tuple[tuple[float, ...] | None, bool] | None = None  # [controller] saturation: (u levels, auto)
    n: int = N  # joints: from the plant's arm
    plant_arm: tuple[str | None, str | None, tuple[str, ...]] | None = None  # (links path, tip, locked) of "links"
    controller_arm: tuple[str | None, str | None, tuple[str, ...]] | None = None
    controller_perturb: tuple[tuple[str, float], ...] = ()  # factors on the controller arm's constants
    patient: Any = None  # a wearer strapped to the plant's links (exo_design.patient.Patient), or None
    interactions: tuple = ()  # the wearer's torques on the joints ([[interaction]]; exo_design.patient.torques)
    joint_ranges: str = "refuse"  # a reference leaving the joint ranges: "refuse" (exit 2) or "stress" (run anyway)
    controller_fitted: bool = True  # [controller] fitted: its model carries the entered wearer (the [patient], means)


def shipped_scenarios() -> tuple[str, ...]:
    """Names of the scenarios shipped in ``exo_design/data/scenarios``."""
    return shipped_names("scenarios")


def parse_scenario(doc: Mapping[str, Any], *, source: str, base: Path | None = None, sha256: str = "") -> Scenario:
    """Check a parsed scenario document (``base``: the folder design/parameter paths are relative to)."""
    _check(doc, "", source)
    design = _design(doc["design"], source, base)
    horizon = get_range(doc, "horizon", file=source, where="", low=0.0, high=LIMITS["horizon"][1], low_open=True,
                        unit="s")  # fmt: skip
    output_dt = (get_range(doc, "output_dt", file=source, where="", low=LIMITS["output_dt"][0], high=horizon, unit="s")
                 if "output_dt" in doc else min(1e-3, horizon))  # fmt: skip
    if horizon / output_dt > MAX_SAMPLES:
        raise ConfigError(f"horizon / output_dt = {horizon / output_dt:.4g} samples, more than the {MAX_SAMPLES} a run "
                          f"may store: raise output_dt to at least {horizon / MAX_SAMPLES:.3g} s", file=source,
                          key="output_dt")  # fmt: skip
    pl = doc.get("plant", {})
    _check(pl, "plant", source)
    form = get_string(pl, "form", file=source, where="plant", default="full")
    if form not in FORMS:
        raise ConfigError(f"expected one of {', '.join(FORMS)}, found {form!r}", file=source, key="plant.form")
    which = get_string(pl, "parameters", file=source, where="plant", default="nominal")
    if which not in PLANT_PARAMETERS:
        raise ConfigError(f"expected nominal or sampled, found {which!r}", file=source, key="plant.parameters")
    seed = pl.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"expected an integer >= 0, found {seed!r}", file=source, key="plant.seed")
    pfile = get_string(pl, "file", file=source, where="plant", default="") or None
    if pfile is not None and base is not None and not Path(pfile).is_absolute():
        pfile = str(base / pfile)
    if pfile is not None:
        try:
            load_parameters(pfile, which="printed" if form == "printed" else "corrected")
        except ConfigError as exc:
            raise ConfigError(f"names a parameter file that cannot be used: {exc}", file=source,
                              key="plant.file") from None  # fmt: skip
    ov = pl.get("overrides", {})
    if not isinstance(ov, Mapping):
        raise ConfigError(f"expected a table of constants, found {ov!r}", file=source, key="plant.overrides")
    overrides = tuple((k, get_number(ov, k, file=source, where="plant.overrides")) for k in ov)
    from ..parameters import MAX_CONSTANT

    for k, v in overrides:
        if abs(v) > MAX_CONSTANT:
            raise ConfigError(f"expected |value| <= {MAX_CONSTANT:g}, found {v!r}", file=source,
                              key=f"plant.overrides.{k}")  # fmt: skip
    known = load_parameters().names
    for k, _ in overrides:
        if k not in known:
            raise ConfigError(f"unknown constant (expected one of: {', '.join(known)})", file=source,
                              key=f"plant.overrides.{k}")  # fmt: skip
    if form == "links" and (overrides or pfile or which == "sampled"):
        raise ConfigError("the links form takes its numbers from the link table", file=source, key="plant.parameters")
    plant_arm = _arm(pl, "plant", form, source, base)
    n = _arm_joints(plant_arm, "plant", source)
    ct = doc.get("controller", {})
    _check(ct, "controller", source)
    saturation = parse_saturation(ct["saturation"], source, n=n) if "saturation" in ct else None
    cform = get_string(ct, "form", file=source, where="controller", default="paper")
    if cform not in FORMS:
        raise ConfigError(f"expected one of {', '.join(FORMS)}, found {cform!r}", file=source, key="controller.form")
    if get_string(ct, "parameters", file=source, where="controller", default="nominal") != "nominal":
        raise ConfigError("the controller uses its model's nominal constants", file=source, key="controller.parameters")
    ctrl_arm = _arm(ct, "controller", cform, source, base)
    perturb = _perturb(ct, cform, source)
    fitted = ct.get("fitted", True)
    if not isinstance(fitted, bool):
        raise ConfigError(f"expected true (the controller's model carries the entered wearer) or false, found "
                          f"{describe(fitted)}", file=source, key="controller.fitted")  # fmt: skip
    if (cform == "links") != (form == "links") and n != 5:
        raise ConfigError(f"the plant is a {n}-joint arm; the controller's model must be of it too (form = "
                          "\"links\")", file=source, key="controller.form")  # fmt: skip
    if cform == "links" and _arm_joints(ctrl_arm, "controller", source) != n:
        raise ConfigError(f"the controller's arm has {_arm_joints(ctrl_arm, 'controller', source)} moving joints, the "
                          f"plant's {n}", file=source, key="controller.links")  # fmt: skip
    check_design_arm(design, n=n, arm=plant_arm, scenario=source)
    ini = doc["initial"]
    _check(ini, "initial", source)
    q0 = _vector(ini, "q", file=source, where="initial", n=n)
    qd0 = _vector(ini, "qd", file=source, where="initial", default=(0.0,) * n, limit="rate", n=n)
    xh0 = _vector(ini, "x_hat", file=source, where="initial", n=2 * n, default=(0.0,) * (2 * n), limit="x_hat")
    lim = doc.get("limits", {})
    _check(lim, "limits", source)
    limits = _vector(lim, "torque", file=source, where="limits", limit="torque", n=n) if "torque" in lim else None
    if limits is not None and any(x <= 0 for x in limits):
        raise ConfigError(f"expected torque limits > 0 (N m), found {list(limits)}", file=source, key="limits.torque")
    from .joint_ranges import JOINT_RANGE_POLICIES

    range_policy = get_string(lim, "joint_ranges", file=source, where="limits", default="refuse")
    if range_policy not in JOINT_RANGE_POLICIES:
        raise ConfigError(f"expected one of {', '.join(JOINT_RANGE_POLICIES)}, found {range_policy!r}", file=source,
                          key="limits.joint_ranges")  # fmt: skip
    sv = doc.get("solver", {})
    _check(sv, "solver", source)
    tol: dict[str, float] = {}
    for k, default in (("reltol", 1e-9), ("abstol", 1e-11), ("window", 1.0)):
        lo, hi = LIMITS[f"solver.{k}"]
        tol[k] = get_range(sv, k, file=source, where="solver", low=lo, high=hi) if k in sv else default
    max_sw = sv.get("max_switches", 1000)
    lo_sw, hi_sw = LIMITS["solver.max_switches"]
    if isinstance(max_sw, bool) or not isinstance(max_sw, int) or not lo_sw <= max_sw <= hi_sw:
        raise ConfigError(f"expected an integer in [{lo_sw}, {hi_sw}], found {describe(max_sw)}", file=source,
                          key="solver.max_switches")  # fmt: skip
    implementation = _implementation(doc["implementation"], source, horizon) if "implementation" in doc else None
    faults = _faults(doc.get("fault", []), source, n)
    for f in faults:
        if f.time >= horizon:
            raise ConfigError(f"fault at {f.time} s is not before the horizon {horizon} s", file=source, key="fault")
    about = doc.get("about", {})
    _check(about, "about", source)
    patient = _patient(doc["patient"], form, plant_arm, n, source) if "patient" in doc else None
    if patient is not None and fitted:  # the controller's model carries the entered wearer: its arm must hold him
        from .fitting import controller_wearer

        controller_wearer(patient, cform, ctrl_arm, source)
    interactions = ()
    if "interaction" in doc:
        from ..patient.torques import parse_interactions

        nyquist = ((implementation.sample_rate / 2, f"the controller sampled at {implementation.sample_rate:g} Hz")
                   if implementation is not None else
                   (0.5 / output_dt, f"the stored samples every {output_dt:g} s"))  # fmt: skip
        interactions = parse_interactions(doc["interaction"], file=source, n=n, horizon=horizon, nyquist=nyquist)
    scenario = Scenario(
        name=get_string(about, "name", file=source, where="about", default=Path(source).stem),
        description=get_string(about, "description", file=source, where="about"),
        design=design, horizon=horizon, output_dt=output_dt, plant_form=form, plant_parameters=which,
        plant_seed=int(seed), plant_file=pfile, plant_overrides=overrides, controller_form=cform,
        reference=_reference(doc["reference"], source, n), q0=q0, qd0=qd0, x_hat0=xh0, faults=faults,
        supervisor=_supervisor(doc["supervisor"], source), torque_limits=limits, reltol=tol["reltol"],
        abstol=tol["abstol"], window=tol["window"], max_switches=int(max_sw), source=source, sha256=sha256,
        implementation=implementation, saturation=saturation, n=n, plant_arm=plant_arm, controller_arm=ctrl_arm,
        controller_perturb=perturb, patient=patient, interactions=interactions, joint_ranges=range_policy,
        controller_fitted=fitted,
    )  # fmt: skip
    from .joint_ranges import check_reference_ranges

    check_reference_ranges(scenario)  # what no device can do is refused before any run
    return scenario


def _design(d: Any, source: str, base: Path | None) -> Design:
    """The scenario's design: an inline table, a file relative to the scenario's folder, or a shipped name.

    A relative path is looked up in the scenario's folder only (never the current directory); a
    design that cannot be used is reported with the scenario file and the field ``design``.
    """
    from ..design.spec import shipped_designs

    if isinstance(d, Mapping):
        return parse_design(d, source=f"{source}: design")  # its messages name the scenario already
    try:
        if not isinstance(d, str):
            raise ConfigError(f"expected a design file, a shipped name or a [design] table, found {describe(d)}",
                              file=source, key="design")  # fmt: skip
        path = Path(d)
        if not path.is_absolute() and base is not None:
            path = base / d
            if not path.exists() and d in shipped_designs():
                return load_design(d)
            if not path.exists():
                raise ConfigError(f"no design file {d!r} in the scenario's folder {base} (looked for {path}), and "
                                  f"not a shipped design ({', '.join(shipped_designs())})", file=source,
                                  key="design")  # fmt: skip
        return load_design(path if path.exists() else d)
    except ConfigError as exc:
        if exc.file == source:
            raise
        raise ConfigError(f"names a design that cannot be used: {exc}", file=source, key="design") from None


ArmSpec = tuple[str | None, str | None, tuple[str, ...]]


def _arm_name(arm: ArmSpec | None) -> str:
    """How a message names an arm; None (and a links form without links) is the AKB arm of the explicit forms."""
    if arm is None or arm[0] is None:
        return "the AKB PUMA 560 arm (the paper's)"
    return f"the arm {Path(arm[0]).name}" + (f" to {arm[1]}" if arm[1] else "")


@functools.cache
def _arm_fingerprint(arm: ArmSpec | None) -> str:
    """Every number of an arm's chain (:meth:`~exo_design.model.chain.Chain.fingerprint`)."""
    from ..model.chain import chain_of, load_arm

    return chain_of(load_arm(None if arm is None else arm[0], tip=None if arm is None else arm[1],
                             locked=() if arm is None else arm[2])).fingerprint()  # fmt: skip


def check_design_arm(design: Design, *, n: int, arm: ArmSpec | None, scenario: str) -> None:
    """Refuse a design made for another arm than the one it is to control: the one rule, wherever a design meets a
    scenario (its ``[design]``, ``--design``, ``[design] base`` of requirements, campaigns, check, tune, noise).

    Parameters
    ----------
    design : Design
        The design; its ``[arm]`` gives the joints it is for (``joints``) and, where it names one (``links``),
        the arm.
    n : int
        The moving joints of the scenario's arm.
    arm : tuple or None
        The scenario's arm: its ``[plant]`` links, as (path, tip, locked); None for the explicit forms, which are
        the AKB arm.
    scenario : str
        The scenario's name or file, for the message.

    Raises
    ------
    ConfigError
        (exit code 2) Naming the design (its source) and the arm: a design for another number of joints, or one
        whose ``[arm] links`` names another arm (compared by every number of the chain) than the scenario's.
    """
    label = f"design {design.name!r} ({design.source})"
    if design.joints != n:
        raise ConfigError(f"the {label} is for {design.joints} joints, but the scenario runs {_arm_name(arm)}, of {n} "
                          "joints: give a design for this arm", file=scenario, key="design")  # fmt: skip
    if design.arm is not None and _arm_fingerprint(design.arm) != _arm_fingerprint(arm):  # no arm named: any of n
        raise ConfigError(f"the {label} is for {_arm_name(design.arm)}, but the scenario runs {_arm_name(arm)} "
                          "(another arm, of the same number of joints): give a design for this arm", file=scenario,
                          key="design")  # fmt: skip


def with_design(scenario: Scenario, design: Design) -> Scenario:
    """The scenario run with ``design``: its design replaced, and the design's ``[controller]`` settings (dead
    zone, floor of eps, saturation, the observer's start, the tracking bound), where it gives them, in place of
    the scenario's; a measured start is resolved (:func:`resolve_start`).

    Raises
    ------
    ConfigError
        For a design made for another arm (:func:`check_design_arm`).
    """
    import dataclasses

    check_design_arm(design, n=scenario.n, arm=scenario.plant_arm, scenario=scenario.source)
    from .start import resolve_start

    scenario = resolve_start(scenario)
    sup = scenario.supervisor
    if design.dead_zone is not None:
        sup = dataclasses.replace(sup, dead_zone=design.dead_zone)
    if design.eps_min is not None:
        sup = dataclasses.replace(sup, eps_min=design.eps_min)
    if design.track_bound is not None:  # the tracking supervisor, with the design's bound
        sup = dataclasses.replace(sup, kind="tracking", bound=design.track_bound)
    if design.mu_track is not None:
        sup = dataclasses.replace(sup, mu_track=design.mu_track)
    sat = design.saturation if design.saturation is not None else scenario.saturation
    x_hat0 = scenario.x_hat0
    if design.observer_start == "zero":
        x_hat0 = (0.0,) * (2 * scenario.n)
    elif design.observer_start == "measured":  # the first reading, the arm at rest: x1_hat = q_d - q, x2_hat = qd_d
        from .saturation import _reference_at_zero

        q_d0, qd_d0 = _reference_at_zero(scenario)
        x_hat0 = tuple(float(v) for v in (*(q_d0 - scenario.q0), *qd_d0))
    return dataclasses.replace(scenario, design=design, supervisor=sup, saturation=sat, x_hat0=x_hat0)


def load_scenario(scenario: str | Path, overrides: Iterable[str] = ()) -> Scenario:
    """Load a scenario file, or a shipped scenario by name, with ``section.key=value`` overrides."""
    doc, raw, source, base = read_input(scenario, "scenarios", "scenario")
    doc = _scenario_overrides(doc, list(overrides), source)
    return parse_scenario(doc, source=source, base=base, sha256=hashlib.sha256(raw).hexdigest())


def _scenario_overrides(doc: dict[str, Any], overrides: list[str], source: str) -> dict[str, Any]:
    """``section.key=value`` (or ``key=value`` at the top) overrides, values read as TOML."""
    tables = {"about", "plant", "controller", "reference", "initial", "supervisor", "limits", "solver",
              "implementation", "patient"}
    return set_fields(doc, overrides, source=source, sections=tables, top_level=True)
