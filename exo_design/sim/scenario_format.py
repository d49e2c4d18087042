"""The scenario file's format: its tables, kinds and ranges, and the readers of its sections (reference, faults,
supervisor, implementation, arms, patient). :mod:`exo_design.sim.scenario` assembles a
:class:`~exo_design.sim.scenario.Scenario` from them."""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import check_keys, describe, get_number, get_range, get_string, number_list
from ..control.paper import Supervisor
from ..design.sections import SATURATION_MAX
from ..errors import ConfigError
from ..patient.torques import INTERACTION_KEYS as _INTERACTION_KEYS

N = 5
MAX_SAMPLES = 2_000_000  # stored samples of one run (about 1 GiB of series in memory)
MAX_SWITCHES = 10_000  # the largest solver.max_switches
# name: (low, high): the documented ranges of the scenario's numbers (magnitudes for vectors)
LIMITS: dict[str, tuple[float, float]] = {
    "horizon": (0.0, 3600.0),
    "output_dt": (1e-5, 3600.0),
    "angle": (0.0, 100.0),  # rad: initial angles, reference offsets, amplitudes, held angles, waypoints
    "rate": (0.0, 1e3),  # rad/s: initial rates; reference frequencies
    "x_hat": (0.0, 1e3),
    "rho": (0.0, 1e3),
    "friction": (0.0, 1e4),  # N m
    "v_s": (1e-6, 1e3),  # rad/s
    "torque": (0.0, 1e6),  # N m
    "solver.window": (1e-3, 100.0),
    "solver.reltol": (1e-13, 1e-3),
    "solver.abstol": (1e-16, 1e-3),
    "supervisor": (0.0, 1e9),  # eps, dead_zone, bound, mu_track, eps_min
    "saturation": (0.0, SATURATION_MAX),  # rad/s^2: the bound on the control u per joint
    "implementation.sample_rate": (1.0, 1e6),  # Hz
    "implementation.delay": (0, 100),  # whole samples
    "implementation.resolution": (1e-12, 1.0),  # rad
    "implementation.encoder_counts": (1, 1e12),  # counts per revolution
    "implementation.noise": (0.0, 1.0),  # rad, standard deviation
    "supervisor.eps": (1e-9, 1e3),  # eps and eps_min: the range of a design's eps (exo_design.design.sections.LIMITS)
    "perturb": (0.5, 2.0),  # factors on the controller arm's constants
    "solver.max_switches": (0, MAX_SWITCHES),
}


#: What ``[controller] perturb`` may scale on every body of the controller's arm (factors in [0.5, 2]).
PERTURBABLE = ("mass", "com", "inertia", "motor_inertia")


def _keys(required: str, optional: str = "") -> tuple[frozenset[str], frozenset[str]]:
    return frozenset(required.split()), frozenset(optional.split())


#: table -> (required keys, optional keys): what the loader accepts in each table of a scenario ("" is the top
#: level; ``reference.KIND`` and ``fault.KIND`` are the kinds of those tables). The JSON Schema
#: (``exo-design schema scenario``, :mod:`exo_design.formats`) is built from this table and :data:`LIMITS`.
SECTIONS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "": _keys("design horizon reference initial supervisor",
              "about output_dt plant controller fault limits solver implementation patient interaction"),
    "about": _keys("", "name description"),
    "plant": _keys("", "form parameters seed file overrides links tip locked"),
    "controller": _keys("", "form parameters saturation links tip locked perturb fitted"),
    "controller.perturb": _keys("", " ".join(PERTURBABLE)),
    "reference.sinusoid": _keys("kind", "amplitude frequency phase phase_over_pi offset"),
    "reference.hold": _keys("kind q"),
    "reference.minimum_jerk": _keys("kind times waypoints", "start"),
    "initial": _keys("q", "qd x_hat"),
    "fault.effectiveness": _keys("time kind rho"),
    "fault.friction": _keys("time kind f v_s"),
    "supervisor": _keys("kind", "adaptation eps dead_zone bound mu_track eps_min"),
    "limits": _keys("", "torque joint_ranges"),
    "solver": _keys("", "reltol abstol window max_switches"),
    "implementation": _keys("sample_rate", "delay encoder_counts resolution noise seed observer"),
    "patient": _keys("body_mass", "sex stature table segments"),
    **{f"interaction.{k}": (req, opt) for k, (req, opt) in _INTERACTION_KEYS.items()},
}
#: The kinds of the tables that have them, and the choices of the string fields.
REFERENCE_KINDS = ("sinusoid", "hold", "minimum_jerk")
#: Where a minimum-jerk reference starts: its first waypoint, or the pose the device reads at t = 0.
REFERENCE_STARTS = ("fixed", "measured")
FAULT_KINDS = ("effectiveness", "friction")
SUPERVISOR_KINDS = ("estimation", "tracking")
PLANT_PARAMETERS = ("nominal", "sampled")
OBSERVERS = ("exact", "euler")


def _check(t: Any, section: str, file: str, where: str | None = None) -> None:
    required, optional = SECTIONS[section]
    check_keys(t, file=file, where=section.split(".")[0] if where is None else where, required=required,
               optional=optional)  # fmt: skip


#: The model forms a scenario's plant and controller may take (``links``: an arm from its description).
FORMS = ("full", "paper", "printed", "links")


@dataclass(frozen=True)
class Reference:
    """The desired trajectory q_d(t) (rad), with analytic first and second derivatives.

    ``kind`` is "sinusoid" (offset + amplitude sin(frequency t + phase), per joint), "hold"
    (constant ``q``) or "minimum_jerk" (quintic segments with zero velocity and acceleration at
    each waypoint, ``times`` increasing, held after the last).
    """

    kind: str
    amplitude: tuple[float, ...] = ()
    frequency: tuple[float, ...] = ()
    phase: tuple[float, ...] = ()
    offset: tuple[float, ...] = ()
    q: tuple[float, ...] = ()
    times: tuple[float, ...] = ()
    waypoints: tuple[tuple[float, ...], ...] = ()
    start: str = "fixed"  # minimum_jerk: "fixed" (the first waypoint) or "measured" (the pose read at t = 0)
    start_offset: tuple[float, ...] = ()  # "measured": the reading at t = 0 less the first waypoint (resolve_start)


@dataclass(frozen=True)
class Fault:
    """A fault from ``time`` on: actuator effectiveness ``rho`` (per joint) or Coulomb friction
    ``f`` (N m per joint) smoothed by ``v_s`` (rad/s)."""

    time: float
    kind: str
    rho: tuple[float, ...] = ()
    f: tuple[float, ...] = ()
    v_s: float = 0.0


@dataclass(frozen=True)
class Implementation:
    """The controller as it runs on the device (:mod:`exo_design.sim.sampled`).

    ``sample_rate`` (Hz); ``delay`` (whole samples of computation delay); ``resolution`` (rad, the
    encoder's quantum; 0: none); ``noise`` (rad, standard deviation of white measurement noise,
    drawn with ``seed``); ``observer`` ("exact" or "euler").
    """

    sample_rate: float
    delay: int
    resolution: float
    noise: float
    seed: int
    observer: str


def _vector(table: Mapping[str, Any], key: str, *, file: str, where: str, n: int = N,
            default: tuple[float, ...] | None = None, limit: str = "angle") -> tuple[float, ...]:  # fmt: skip
    """A number or a list of ``n`` numbers, each of magnitude within LIMITS[limit]."""
    out = _vector_raw(table, key, file=file, where=where, n=n, default=default)
    hi = LIMITS[limit][1]
    big = [x for x in out if abs(x) > hi]
    if big:
        raise ConfigError(f"expected magnitudes <= {hi:g}, found {big[0]!r}", file=file, key=f"{where}.{key}")
    return out


def _vector_raw(table: Mapping[str, Any], key: str, *, file: str, where: str, n: int = N,
                default: tuple[float, ...] | None = None) -> tuple[float, ...]:  # fmt: skip
    dotted = f"{where}.{key}"
    if key not in table:
        if default is not None:
            return default
        raise ConfigError("missing", file=file, key=dotted)
    return number_list(table[key], n, file=file, key=dotted)


def _reference(t: Any, file: str, n: int = N) -> Reference:
    if not isinstance(t, Mapping):
        raise ConfigError("expected a table", file=file, key="reference")
    kind = get_string(t, "kind", file=file, where="reference")
    if kind == "sinusoid":
        _check(t, "reference.sinusoid", file)
        if "phase" in t and "phase_over_pi" in t:
            raise ConfigError("give phase or phase_over_pi, not both", file=file, key="reference.phase")
        if "phase_over_pi" in t:
            phase = tuple(math.pi * x for x in _vector(t, "phase_over_pi", file=file, where="reference", n=n))
        else:
            phase = _vector(t, "phase", file=file, where="reference", default=(0.0,) * n, n=n)
        ones, zeros = (1.0,) * n, (0.0,) * n
        return Reference(kind=kind, amplitude=_vector(t, "amplitude", file=file, where="reference", default=ones, n=n),
                         frequency=_vector(t, "frequency", file=file, where="reference", default=ones,
                                           limit="rate", n=n),
                         phase=phase, offset=_vector(t, "offset", file=file, where="reference", default=zeros, n=n))
    if kind == "hold":
        _check(t, "reference.hold", file)
        return Reference(kind=kind, q=_vector(t, "q", file=file, where="reference", n=n))
    if kind == "minimum_jerk":
        _check(t, "reference.minimum_jerk", file)
        times, wps = t["times"], t["waypoints"]
        if not isinstance(times, list) or len(times) < 2:
            raise ConfigError(f"expected two or more times, found {times!r}", file=file, key="reference.times")
        tt = _vector({"times": times}, "times", file=file, where="reference", n=len(times), limit="horizon")
        if any(b <= a for a, b in itertools.pairwise(tt)):
            raise ConfigError(f"expected increasing times, found {list(tt)}", file=file, key="reference.times")
        if not isinstance(wps, list) or len(wps) != len(tt):
            raise ConfigError(f"expected {len(tt)} waypoints (one per time), found {wps!r}", file=file,
                              key="reference.waypoints")  # fmt: skip
        pts = tuple(_vector({f"waypoints[{i}]": w}, f"waypoints[{i}]", file=file, where="reference", n=n)
                    for i, w in enumerate(wps, 1))  # fmt: skip
        start = get_string(t, "start", file=file, where="reference", default="fixed")
        if start not in REFERENCE_STARTS:
            raise ConfigError(f"expected one of {', '.join(REFERENCE_STARTS)}, found {start!r}", file=file,
                              key="reference.start")  # fmt: skip
        return Reference(kind=kind, times=tt, waypoints=pts, start=start)
    raise ConfigError(f"expected one of {', '.join(REFERENCE_KINDS)}, found {kind!r}", file=file, key="reference.kind")


def _faults(rows: Any, file: str, n: int = N) -> tuple[Fault, ...]:
    if not isinstance(rows, list):
        raise ConfigError("expected [[fault]] tables", file=file, key="fault")
    out = []
    for i, row in enumerate(rows, 1):
        where = f"fault[{i}]"
        kind = get_string(row, "kind", file=file, where=where) if isinstance(row, Mapping) else None
        if kind == "effectiveness":
            _check(row, "fault.effectiveness", file, where)
            rho = _vector(row, "rho", file=file, where=where, limit="rho", n=n)
            if any(r <= 0 for r in rho):
                raise ConfigError(f"expected rho > 0 (Assumption 2), found {list(rho)}", file=file, key=f"{where}.rho")
            fault = Fault(time=get_number(row, "time", file=file, where=where), kind=kind, rho=rho)
        elif kind == "friction":
            _check(row, "fault.friction", file, where)
            f = _vector(row, "f", file=file, where=where, limit="friction", n=n)
            if any(x < 0 for x in f):
                raise ConfigError(f"expected f >= 0 (N m), found {list(f)}", file=file, key=f"{where}.f")
            v_s = get_range(row, "v_s", file=file, where=where, low=LIMITS["v_s"][0], high=LIMITS["v_s"][1],
                            unit="rad/s")  # fmt: skip
            fault = Fault(time=get_number(row, "time", file=file, where=where), kind=kind, f=f, v_s=v_s)
        else:
            raise ConfigError(f"expected kind effectiveness or friction, found {kind!r}", file=file,
                              key=f"{where}.kind")  # fmt: skip
        if fault.time < 0:
            raise ConfigError(f"expected a time >= 0 (s), found {fault.time!r}", file=file, key=f"{where}.time")
        out.append(fault)
    return tuple(sorted(out, key=lambda f: f.time))


def _supervisor(t: Any, file: str) -> Supervisor:
    _check(t, "supervisor", file)
    kind = get_string(t, "kind", file=file, where="supervisor")
    if kind not in SUPERVISOR_KINDS:
        raise ConfigError(f"expected estimation or tracking, found {kind!r}", file=file, key="supervisor.kind")
    adaptation = t.get("adaptation", True)
    if not isinstance(adaptation, bool):
        raise ConfigError(f"expected true or false, found {adaptation!r}", file=file, key="supervisor.adaptation")

    def positive(key: str, default: float | None) -> float | None:
        if key not in t:
            return default
        if key in ("eps", "eps_min"):
            lo, hi = LIMITS["supervisor.eps"]
            return get_range(t, key, file=file, where="supervisor", low=lo, high=hi)
        return get_range(t, key, file=file, where="supervisor", low=0.0, high=LIMITS["supervisor"][1], low_open=True)

    dz_raw = t.get("dead_zone", "certificate")
    if dz_raw == "certificate":
        dz = None
    elif (isinstance(dz_raw, (int, float)) and not isinstance(dz_raw, bool) and math.isfinite(dz_raw)
          and 0 <= dz_raw <= LIMITS["supervisor"][1]):  # fmt: skip
        dz = float(dz_raw)
    else:
        raise ConfigError(f'expected "certificate" or a number in [0, {LIMITS["supervisor"][1]:g}] (rad), found '
                          f"{describe(dz_raw)}", file=file, key="supervisor.dead_zone")  # fmt: skip
    if kind == "estimation" and any(k in t for k in ("bound", "mu_track", "eps_min")):
        extra = next(k for k in ("bound", "mu_track", "eps_min") if k in t)
        raise ConfigError("only the tracking supervisor takes this", file=file, key=f"supervisor.{extra}")
    bound = positive("bound", None)
    if kind == "tracking" and bound is None:
        raise ConfigError("missing: the tracking supervisor needs its clinical bound (rad)", file=file,
                          key="supervisor.bound")  # fmt: skip
    return Supervisor(kind=kind, adaptation=adaptation, eps=positive("eps", None), dead_zone=dz, bound=bound,
                      mu_track=positive("mu_track", 1.0) or 1.0, eps_min=positive("eps_min", 0.0) or 0.0)  # fmt: skip


def _patient(t: Any, form: str, arm: Any, n: int, source: str) -> Any:
    """The ``[patient]`` table, checked against the plant's arm (it must say where a wearer is strapped)."""
    from ..model.chain import chain_of, load_arm
    from ..patient import parse_patient, segment_parts

    patient = parse_patient(t, file=source)
    path, tip, locked = arm if (form == "links" and arm is not None) else (None, None, ())
    table = load_arm(path, tip=tip, locked=locked)
    try:
        segment_parts(chain_of(table), patient)
    except ConfigError as exc:
        raise ConfigError(exc.detail, file=source, key="patient") from None
    from .fitting import check_wearer_joints

    check_wearer_joints(table, source, "patient")
    return patient


def _whole(table: Mapping[str, Any], key: str, *, file: str, default: int) -> int:
    v = table.get(key, default)
    lo, hi = LIMITS[f"implementation.{key}"]
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"expected a whole number in [{lo:g}, {hi:g}], found {describe(v)}", file=file,
                          key=f"implementation.{key}")  # fmt: skip
    return int(v)


def _implementation(t: Any, source: str, horizon: float) -> Implementation:
    """``[implementation]``: sample_rate, delay, encoder_counts or resolution, noise, seed, observer."""
    if not isinstance(t, Mapping):
        raise ConfigError(f"expected a table, found {describe(t)}", file=source, key="implementation")
    _check(t, "implementation", source)

    def rng(key: str, *, low_open: bool = False) -> float:
        lo, hi = LIMITS[f"implementation.{key}"]
        return get_range(t, key, file=source, where="implementation", low=lo, high=hi, low_open=low_open)

    rate = rng("sample_rate")
    if horizon * rate > MAX_SAMPLES:
        raise ConfigError(f"horizon x sample_rate = {horizon * rate:.4g} samples, more than the {MAX_SAMPLES} a run "
                          "may take", file=source, key="implementation.sample_rate")  # fmt: skip
    if "encoder_counts" in t and "resolution" in t:
        raise ConfigError("give encoder_counts or resolution, not both", file=source, key="implementation.resolution")
    resolution = 0.0
    if "encoder_counts" in t:
        resolution = 2.0 * math.pi / _whole(t, "encoder_counts", file=source, default=1)
    elif "resolution" in t:
        resolution = rng("resolution")
    observer = get_string(t, "observer", file=source, where="implementation", default="exact")
    if observer not in OBSERVERS:
        raise ConfigError(f"expected 'exact' or 'euler', found {observer!r}", file=source,
                          key="implementation.observer")  # fmt: skip
    seed = t.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"expected an integer >= 0, found {describe(seed)}", file=source, key="implementation.seed")
    return Implementation(sample_rate=rate, delay=_whole(t, "delay", file=source, default=0), resolution=resolution,
                          noise=rng("noise") if "noise" in t else 0.0, seed=int(seed), observer=observer)  # fmt: skip


def _arm(t: Mapping[str, Any], where: str, form: str, source: str,
         base: Path | None) -> tuple[str | None, str | None, tuple[str, ...]] | None:  # fmt: skip
    """``links``, ``tip``, ``locked`` of [plant] or [controller]: (path or None for the shipped table, tip,
    locked), or None when the form is not "links"."""
    from ..model.chain import arm_path

    given = [k for k in ("links", "tip", "locked") if k in t]
    if form != "links":
        if given:
            raise ConfigError("only the links form takes an arm", file=source, key=f"{where}.{given[0]}")
        return None
    path = arm_path(get_string(t, "links", file=source, where=where), base=base) if "links" in t else None
    locked = t.get("locked", [])
    if not isinstance(locked, list) or not all(isinstance(x, str) for x in locked):
        raise ConfigError(f"expected a list of joint names, found {describe(locked)}", file=source,
                          key=f"{where}.locked")  # fmt: skip
    tip = get_string(t, "tip", file=source, where=where, default="") or None
    return path, tip, tuple(locked)


def _arm_joints(arm: tuple[str | None, str | None, tuple[str, ...]] | None, where: str, source: str) -> int:
    """The moving joints of an arm (5 for the explicit forms); a bad arm is named by its field."""
    if arm is None:
        return N
    from ..model.chain import load_arm

    try:
        return load_arm(arm[0], tip=arm[1], locked=arm[2]).n_joints
    except ConfigError as exc:
        raise ConfigError(f"names an arm that cannot be used: {exc}", file=source, key=f"{where}.links") from None


def _perturb(t: Mapping[str, Any], form: str, source: str) -> tuple[tuple[str, float], ...]:
    if "perturb" not in t:
        return ()
    if form != "links":
        raise ConfigError("only the links form's constants can be perturbed here", file=source,
                          key="controller.perturb")  # fmt: skip
    table = t["perturb"]
    if not isinstance(table, Mapping):
        raise ConfigError(f"expected a table of factors, found {describe(table)}", file=source,
                          key="controller.perturb")  # fmt: skip
    _check(table, "controller.perturb", source, "controller.perturb")
    lo, hi = LIMITS["perturb"]
    return tuple((k, get_range(table, k, file=source, where="controller.perturb", low=lo, high=hi))
                 for k in PERTURBABLE if k in table)  # fmt: skip
