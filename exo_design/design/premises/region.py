"""The region and the plant set of derived premises: their fields, limits and the ``[premises]`` reader."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...errors import ConfigError

PREMISE_KINDS = ("assumed", "derived")
#: Relative inflation of every derived constant (far above the float64 rounding of the grid evaluations).
SAFETY = 1e-6
#: The weight of ||d_k M||^2 in the nodes' allocation over the joints: about 2 / lambda_min(M)^2 of the exoskeleton
#: (lambda_min ~ 0.18 kg m^2). It only spreads the nodes; every bound is sound whatever it is.
INVERSE_WEIGHT = 40.0
#: Grid nodes over the q box (at most; spread over the joints the model depends on).
GRID_NODES = 20000
#: (low, high) of the region's and the plant set's numbers ([premises] of a design).
REGION_LIMITS: dict[str, tuple[float, float]] = {
    "q": (-100.0, 100.0),  # rad
    "qd_max": (0.0, 1e3),  # rad/s
    "qdd_max": (0.0, 1e4),  # rad/s^2
    "qddd_max": (0.0, 1e5),  # rad/s^3, ||d qdd_d / dt|| (the reference's jerk)
    "x2_max": (0.0, 1e3),  # rad/s
    "e2_max": (0.0, 1e3),  # rad/s
    "x1_max": (0.0, 10.0),  # rad
    "initial_x1": (0.0, 10.0),  # rad, ||x1(0)||
    "initial_x1_joint": (0.0, 10.0),  # rad per joint, |x1_j(0)| (beside the norm bound initial_x1)
    "initial_x2": (0.0, 1e3),  # rad/s, ||x2(0)||
    "initial_e2": (0.0, 1e3),  # rad/s, ||x2(0) - x2_hat(0)|| (the observer starts at the first measurement: e1(0) = 0)
    "tolerance": (0.0, 100.0),  # times the tabulated half-widths
    "friction": (0.0, 1e3),  # N m
    "interaction": (0.0, 1e3),  # N m per joint: the wearer's torques on the joints (exo_design.patient.torques)
    "torque_max": (0.0, 1e6),  # N m per joint
    "qd_joint_max": (0.0, 1e3),  # rad/s per joint, |qd_d,i|
    "qdd_joint_max": (0.0, 1e4),  # rad/s^2 per joint, |qdd_d,i|
    "rho_steps": (0, 1000),  # how many times rho(t) may step
    "step_after": (0.0, 1e6),  # s: rho's step comes at or after this time (the peak route's fault model)
    "measurement_max": (0.0, 10.0),  # rad, ||y - x1||: the position measurement's error (quantum and noise bound)
}
_KEYS = {"kind", "conditions", "plant", "controller", "q_min", "q_max", "qd_max", "qdd_max", "x1_max", "x2_max",
         "e2_max", "tolerance", "friction", "initial_x1", "initial_x2", "initial_e2", "torque_max",
         "qd_joint_max", "qdd_joint_max", "qddd_max", "rho_steps", "interaction", "range_of_motion",
         "feasibility_wearers", "step_after", "measurement_max", "initial_x1_joint"}  # fmt: skip
#: The model forms the premises may be derived for (the explicit five-joint forms).
PLANT_FORMS = ("full", "paper")


@dataclass(frozen=True)
class Region:
    """Where derived premises hold: q box (rad), reference rate and acceleration bounds, error bounds."""

    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    qd_max: float  # rad/s, ||qd_d||
    qdd_max: float  # rad/s^2, ||qdd_d||
    x1_max: float  # rad, ||x1|| (the guarantee's invariance is checked against it)
    x2_max: float  # rad/s, ||x2||
    e2_max: float  # rad/s, ||x2 - x2_hat||
    initial_x1: float = 0.0  # rad: the initial set, ||x1(0)|| <=
    #: rad per joint: |x1_j(0)| <= (beside the norm bound; the peak route's per-joint bounds start from it)
    initial_x1_joint: tuple[float, ...] | None = None
    initial_x2: float = 0.0  # rad/s: ||x2(0)|| <=
    initial_e2: float = 0.0  # rad/s: ||x2(0) - x2_hat(0)|| <= (e1(0) = 0: the observer starts at the measurement)
    torque_max: tuple[float, ...] | None = None  # N m per joint: the actuators' limits the guarantee must stay inside
    qd_joint_max: tuple[float, ...] | None = None  # rad/s per joint: |qd_d,i| <= (beside the norm bound qd_max)
    qdd_joint_max: tuple[float, ...] | None = None  # rad/s^2 per joint: |qdd_d,i| <= (beside qdd_max)
    qddd_max: float | None = None  # rad/s^3, ||qddd_d|| (the reference's jerk: the shifted equilibrium's rate)
    #: rad, ||y - x1|| <= measurement_max: the position measurement's error at every sample (half the encoder's quantum
    #: plus the noise's bound), an input of the peak route (:mod:`exo_design.design.peak`); 0: exact measurements
    measurement_max: float = 0.0
    #: the wearer's ranges of motion (a table of exo_design/data/ranges on the AKB arm's [[wearer_joint]] rows): the
    #: q box lies inside them, and the safe set's joint-range claim holds the joints to them
    range_of_motion: str | None = None


@dataclass(frozen=True)
class PlantSet:
    """The plants the derived premises cover: model forms, constants' box, rho interval, friction."""

    plant: str  # the plant's model form
    controller: str  # the controller's model form (nominal constants)
    tolerance: float  # the constants in nominal +- tolerance x (Table 1-2 half-width)
    rho_min: float
    rho_max: float
    friction: float  # N m, |tau_f,i| <= friction
    #: How many times rho(t) may step (piecewise constant between): the moving equilibrium's route
    #: (:mod:`exo_design.design.lmi.shifted`) charges each step's jump of s; the other routes take any rho(t).
    rho_steps: int = 1
    #: N m per joint, |tau_h,i| <= interaction: the wearer's own torques (voluntary effort, spasticity, tremor;
    #: :mod:`exo_design.patient.torques`), a bounded term in delta like the friction.
    interaction: float = 0.0
    #: The wearers the feasibility check's holding torque covers (a :class:`~exo_design.patient.population.Population`;
    #: :mod:`.wearers`): a statement about the drives. The delta premises (c, v, gamma) hold the arm's constants only.
    feasibility_wearers: Any = None
    #: s: the earliest time of rho's step (the fault model; the start's transient has decayed by then in the peak
    #: route, :mod:`exo_design.design.peak`). 0: any time.
    step_after: float = 0.0


@dataclass(frozen=True)
class DerivedPremises:
    """The derived constants and their evidence (every number an upper bound)."""

    c: float
    v: float
    gamma: float
    terms: Mapping[str, float]  # the bounded pieces (inertia, D, eta, gravity, ...), for the record
    grid: Mapping[str, Any]
    #: per joint, the holding torque's numerator: its sound bound and a witness (N m; :mod:`.feasibility`)
    holding: tuple[Mapping[str, Any], ...] = ()
    #: the same over the plant set's box widened by the wearers' change of the constants (``feasibility_wearers``)
    holding_wearers: tuple[Mapping[str, Any], ...] = ()
    #: that change, per constant [low, high] (the plant form's constants; :func:`.wearers.wearer_box`)
    wearer_box: Mapping[str, Any] | None = None


def _finite_list(v: Any, n: int, *, file: str, key: str) -> tuple[float, ...]:
    from ...config import number_list

    out = number_list(v, n, file=file, key=key)
    lo, hi = REGION_LIMITS["q"]
    for x in out:
        if not lo <= x <= hi:
            raise ConfigError(f"expected angles in [{lo:g}, {hi:g}] rad, found {x!r}", file=file, key=key)
    return out


def parse_premises(doc: Mapping[str, Any] | None, *, source: str, n: int, rho: tuple[float, float]
                   ) -> tuple[str, Region | None, PlantSet | None]:  # fmt: skip
    """The design's ``[premises]`` section: kind, and for derived premises the region and the plant set.

    ``conditions = "NAME"`` reads the shipped defaults ``exo_design/data/premises/NAME.toml``; the
    section's own keys replace them. Every field is checked: an empty or inverted box, a negative or
    non-finite bound, or a number beyond :data:`REGION_LIMITS` raises :class:`ConfigError` naming it.
    """
    from ...config import check_keys, get_range, get_string, read_data_toml, shipped_names

    if doc is None:
        return "assumed", None, None
    check_keys(doc, file=source, where="premises", optional=_KEYS)
    kind = get_string(doc, "kind", file=source, where="premises", default="assumed")
    if kind not in PREMISE_KINDS:
        raise ConfigError(f"expected one of {', '.join(repr(k) for k in PREMISE_KINDS)}, found {kind!r}",
                          file=source, key="premises.kind")  # fmt: skip
    if kind == "assumed":
        extra = sorted(set(doc) - {"kind"})
        if extra:
            raise ConfigError(f"assumed premises take no region or plant set, found {extra[0]!r}", file=source,
                              key=f"premises.{extra[0]}")  # fmt: skip
        return kind, None, None
    table: dict[str, Any] = {}
    if "conditions" in doc:
        name = get_string(doc, "conditions", file=source, where="premises")
        if name not in shipped_names("premises"):
            raise ConfigError(f"expected one of the shipped conditions ({', '.join(shipped_names('premises'))}), "
                              f"found {name!r}", file=source, key="premises.conditions")  # fmt: skip
        table.update(read_data_toml(f"premises/{name}.toml")[0])
    table.update({k: v for k, v in doc.items() if k not in ("kind", "conditions")})
    missing = [k for k in ("q_min", "q_max", "qd_max", "qdd_max", "x1_max", "x2_max", "e2_max") if k not in table]
    if missing:
        raise ConfigError("derived premises need the region: give it or name conditions", file=source,
                          key=f"premises.{missing[0]}")  # fmt: skip
    q_min = _finite_list(table["q_min"], n, file=source, key="premises.q_min")
    q_max = _finite_list(table["q_max"], n, file=source, key="premises.q_max")
    rom = None
    if "range_of_motion" in table:
        rom = get_string(table, "range_of_motion", file=source, where="premises")
        q_min, q_max = _within_ranges(rom, q_min, q_max, source)
    for i, (a, b) in enumerate(zip(q_min, q_max, strict=True)):
        if b < a:
            raise ConfigError(f"expected q_max >= q_min on joint {i + 1}, found [{a!r}, {b!r}] (an empty box)",
                              file=source, key="premises.q_max")  # fmt: skip

    def num(key: str, default: float | None = None) -> float:
        if key not in table and default is not None:
            return default
        lo, hi = REGION_LIMITS[key]
        return get_range(table, key, file=source, where="premises", low=lo, high=hi)

    region = Region(q_min=q_min, q_max=q_max, qd_max=num("qd_max"), qdd_max=num("qdd_max"), x1_max=num("x1_max"),
                    x2_max=num("x2_max"), e2_max=num("e2_max"), initial_x1=num("initial_x1", 0.0),
                    initial_x2=num("initial_x2", 0.0), initial_e2=num("initial_e2", 0.0),
                    torque_max=_torque_max(table, n, source), qd_joint_max=_per_joint(table, "qd_joint_max", n, source),
                    qdd_joint_max=_per_joint(table, "qdd_joint_max", n, source),
                    qddd_max=num("qddd_max") if "qddd_max" in table else None, range_of_motion=rom,
                    measurement_max=num("measurement_max", 0.0),
                    initial_x1_joint=_per_joint(table, "initial_x1_joint", n, source))  # fmt: skip
    plant = get_string(table, "plant", file=source, where="premises", default="full")
    controller = get_string(table, "controller", file=source, where="premises", default="paper")
    for key, form in (("plant", plant), ("controller", controller)):
        if form not in PLANT_FORMS:
            raise ConfigError(f"expected one of {', '.join(repr(f) for f in PLANT_FORMS)} (the explicit five-joint "
                              f"forms), found {form!r}", file=source, key=f"premises.{key}")  # fmt: skip
    if n != 5:
        raise ConfigError(f"derived premises are for the five-joint explicit forms; the design is for {n} joints",
                          file=source, key="premises.kind")  # fmt: skip
    wearers = None
    if "feasibility_wearers" in table:
        from ...patient.population import parse_population

        if plant != "full":
            raise ConfigError("the wearers enter the feasibility check through the full form's constants: give "
                              f"plant = \"full\", found {plant!r}", file=source,
                              key="premises.feasibility_wearers")  # fmt: skip
        wearers = parse_population(table["feasibility_wearers"], file=source, where="premises.feasibility_wearers")
    pset = PlantSet(plant=plant, controller=controller, tolerance=num("tolerance", 1.0), rho_min=rho[0],
                    rho_max=rho[1], friction=num("friction", 0.0), rho_steps=_count(table, "rho_steps", source, 1),
                    interaction=num("interaction", 0.0), feasibility_wearers=wearers,
                    step_after=num("step_after", 0.0))
    return kind, region, pset


def _within_ranges(name: str, q_min: tuple[float, ...], q_max: tuple[float, ...],
                   source: str) -> tuple[tuple[float, ...], tuple[float, ...]]:  # fmt: skip
    """The q box cut to the wearer's ranges of motion ``name`` on the AKB arm (the explicit forms' arm)."""
    from ...model.links import load_links
    from ...patient.ranges import shipped_ranges, wearer_ranges

    if name not in shipped_ranges():
        raise ConfigError(f"expected one of the shipped ranges of motion ({', '.join(shipped_ranges())}), found "
                          f"{name!r}", file=source, key="premises.range_of_motion")  # fmt: skip
    ranges, _ = wearer_ranges(load_links(), name)
    lo = tuple(max(a, r[0]) for a, r in zip(q_min, ranges, strict=True))
    hi = tuple(min(b, r[1]) for b, r in zip(q_max, ranges, strict=True))
    for i, (a, b) in enumerate(zip(lo, hi, strict=True)):
        if b < a:
            raise ConfigError(f"the q box of joint {i + 1} lies outside the wearer's range of motion "
                              f"[{ranges[i][0]:.4g}, {ranges[i][1]:.4g}] rad", file=source,
                              key="premises.range_of_motion")  # fmt: skip
    return lo, hi


def _count(table: Mapping[str, Any], key: str, source: str, default: int) -> int:
    """A whole number within :data:`REGION_LIMITS` ``[key]`` (``rho_steps``), or ``default`` when absent."""
    if key not in table:
        return default
    v = table[key]
    lo, hi = REGION_LIMITS[key]
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f"expected a whole number in [{lo:g}, {hi:g}], found {v!r}", file=source,
                          key=f"premises.{key}")  # fmt: skip
    return int(v)


def _torque_max(table: Mapping[str, Any], n: int, source: str) -> tuple[float, ...] | None:
    """``torque_max``: one positive limit per joint (N m), or absent (the actuators deliver any torque)."""
    return _per_joint(table, "torque_max", n, source, low_open=True, unit=" N m")


def _per_joint(table: Mapping[str, Any], key: str, n: int, source: str, *, low_open: bool = False,
               unit: str = "") -> tuple[float, ...] | None:  # fmt: skip
    """One bound per joint within :data:`REGION_LIMITS` ``[key]`` (``qd_joint_max`` rad/s, ``qdd_joint_max``
    rad/s^2, ``initial_x1_joint`` rad, ``torque_max`` N m, whose lower end is open), or None when absent."""
    if key not in table:
        return None
    from ...config import number_list

    vals = number_list(table[key], n, file=source, key=f"premises.{key}")
    lo, hi = REGION_LIMITS[key]
    if not all((lo < x if low_open else lo <= x) and x <= hi for x in vals):
        where = f"({lo:g}, {hi:g}]" if low_open else f"[{lo:g}, {hi:g}]"
        raise ConfigError(f"expected {n} bounds in {where}{unit}, found {list(vals)}", file=source,
                          key=f"premises.{key}")  # fmt: skip
    return vals
