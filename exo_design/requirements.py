"""Requirements: what a design must meet on the exoskeleton, under which conditions (``exo-design check``).

A requirements file (TOML; shipped example ``clinical``, addressable by name)::

    extends = "clinical"          # optional: another file's tables, each replaced whole by this file's own
    [about]        name = "..."  description = "..."
    pass_fraction = 0.95          # the fraction of runs that must meet every requirement (check's exit 0)
    objective = "tracking"        # the requirement whose worst-run value the search minimises
    [conditions]                  # a campaign (exo_design.campaign): the scenario and its variations
    scenario = "clinical"   scenario_set = ["implementation.sample_rate=1000.0", ...]
    runs = 100   seed = 7          # check's default campaign
    [conditions.vary]   plant = "tolerances"  fault_time = [4.0, 6.0]  rho = [0.7, 1.0]  initial_q = 0.02
    [design]       base = "paper"   set = ["uncertainty.rho_min=0.6"]      # what the search starts from
    [requirements.torque]     max = [4.0, 64.0, 16.0, 1.6, 1.6]           # N m per joint: peak |tau_i|
    [requirements.tracking]   bound = 0.01  settle = 1.0  recovery = 1.0   # rad, s, s: ||x1||
    [requirements.observer]   bound = 0.5   settle = 1.0  recovery = 1.0   # ||x - x_hat||
    [requirements.certified]                                              # the final eps certified
    [requirements.guaranteed] bound = 0.01  premises = "clinical"          # rad: certified for the plant set
    [search]       runs = 8  seed = 1  popsize = 4  maxiter = 12  validation_runs = 100  validation_seed = 99
                   margin = 0.05              # every requirement's margin on the search runs, at least
    [variables]    controller_pole_1 = [-8.0, -1.0]  eps_min = [0.005, 0.05]  ...   # [low, high] each

The requirements (one function each, :func:`exo_design.check.requirement_values`, computed from a
:class:`~exo_design.sim.results.SimulationResult`; the same functions check a design and drive the
tuning, :mod:`exo_design.tune`):

* ``torque``: the peak |tau_i| of every joint over the run, against ``max`` (N m);
* ``tracking``: the largest ||x1|| from ``settle`` (s) on, leaving out the ``recovery`` seconds after
  each fault (so ||x1|| must be back below the bound within ``recovery`` of every fault);
* ``observer``: the same for the observer error ||x - x_hat|| (x = (x1, x2));
* ``certified``: the eps the run ends at lies in the certified window, above the sampled-data
  limit eps_min of the certificate and with verified LMI evidence at that eps, and the certificate's
  premises are derived (for a plant set over a region) and hold on the run: every sample inside
  the region, ||delta|| within the derived bound (assumed premises never meet it: a verdict about
  typed-in constants certifies nothing about the run);
* ``guaranteed``: the design's certificate, with premises derived for the requirement file's own
  conditions (``premises``: a shipped conditions file, default the conditions' scenario name; the
  design's own [premises] are replaced by them), is "certified for the plant set over the region" and
  its guaranteed ultimate bound ``guarantee.x1_bound`` is at most ``bound`` (rad). A property of the
  design, not of a run: every run carries the same value (the certificate is computed once and cached).

Each gives a value, its bound and a margin (relative: (bound - value) / bound; for ``certified``,
in decades of eps inside the window, negative outside it or without evidence). A run meets a
requirement when its margin is >= 0; a run that fails (a blow-up) meets none.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config import check_keys, describe, get_number, get_range, get_string, read_extended, read_input, shipped_names
from .design.spec import Design, apply_overrides, load_design, parse_design, set_fields
from .errors import ConfigError

__all__ = ["Requirement", "Requirements", "Variable", "Search", "KINDS", "VARIABLES", "load_requirements",
           "shipped_requirements", "design_with", "FAILED_MARGIN"]

#: The requirement kinds, each a table [requirements.KIND], in the order they are reported.
KINDS: tuple[str, ...] = ("torque", "tracking", "observer", "certified", "guaranteed")
#: A run that failed (blew up) gets this margin on every requirement (the constraints need a finite number).
FAILED_MARGIN = -10.0
#: The decision variables of the search: name -> (design section, key, what it is).
VARIABLES: dict[str, tuple[str, str, str]] = {
    "controller_pole_1": ("gains", "controller_poles", "first pole of A_K (1/s at eps = 1, real, < 0)"),
    "controller_pole_2": ("gains", "controller_poles", "second pole of A_K"),
    "observer_pole_1": ("gains", "observer_poles", "first pole of A_L (real, < 0)"),
    "observer_pole_2": ("gains", "observer_poles", "second pole of A_L"),
    "eps0": ("switching", "eps0", "eps(0)"),
    "a": ("switching", "a", "growth of the thresholds T_i"),
    "mu": ("switching", "mu", "rate of theta"),
    "dead_zone": ("controller", "dead_zone", "the supervisor's dead zone w (rad)"),
    "eps_min": ("controller", "eps_min", "the floor of eps (also the certificate's operating eps)"),
    "track_bound": ("controller", "track_bound", "the tracking supervisor's bound on ||x1|| (rad)"),
    "mu_track": ("controller", "mu_track", "the tracking supervisor's rate"),
    "saturation_u": ("controller", "saturation", "the bound on u (rad/s^2, every joint; the estimates held in "
                                                 "the certified region)"),
    **{f"saturation_u_{j}": ("controller", "saturation", f"the bound on u of joint {j} (rad/s^2; replaces "
                                                         "saturation_u there)") for j in range(1, 6)},
}  # fmt: skip


def _law_variables() -> dict[str, tuple[str, str, str]]:
    """A baseline law's variables (:mod:`exo_design.control`): law_<key> (every joint), law_<key>_<j> (joint j,
    replacing law_<key> there) for each parameter of each law's schema, and law_cutoff (its velocity filter's)."""
    from .control import LAWS

    out: dict[str, tuple[str, str, str]] = {}
    for name, cls in LAWS.items():
        for key, (unit, _, _, per_joint) in getattr(cls, "SCHEMA", {}).items():
            out.setdefault(f"law_{key}", ("law", key, f"[law] {key} ({unit}; {name})"))
            if per_joint:
                out.update({f"law_{key}_{j}": ("law", key, f"[law] {key} of joint {j} ({unit})") for j in range(1, 6)})
    out["law_cutoff"] = ("law.velocity", "cutoff", "[law.velocity] cutoff (rad/s): the filtered derivative's")
    return out


VARIABLES.update(_law_variables())
#: table -> (required keys, optional keys) of a requirements file ("" is the top level; ``conditions`` is a
#: campaign, :data:`exo_design.campaign.SECTIONS`); the JSON Schema (:mod:`exo_design.formats`) is built from this
#: table, :data:`LIMITS`, :data:`KINDS` and :data:`VARIABLES`.
SECTIONS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "": (frozenset({"conditions", "requirements", "objective", "variables"}),
         frozenset({"about", "pass_fraction", "design", "search", "extends"})),
    "about": (frozenset(), frozenset({"name", "description"})),
    "design": (frozenset(), frozenset({"base", "set"})),
    "search": (frozenset(), frozenset({"runs", "seed", "popsize", "maxiter", "validation_runs", "validation_seed",
                                       "margin", "exclude"})),
    "requirements.torque": (frozenset({"max"}), frozenset()),
    "requirements.tracking": (frozenset({"bound"}), frozenset({"settle", "recovery"})),
    "requirements.observer": (frozenset({"bound"}), frozenset({"settle", "recovery"})),
    "requirements.certified": (frozenset(), frozenset()),
    "requirements.guaranteed": (frozenset({"bound"}), frozenset({"premises"})),
}  # fmt: skip
#: The ranges of the file's numbers: (low, high); ``OPEN_LOW`` holds those whose low end is excluded.
LIMITS: dict[str, tuple[float, float]] = {
    "pass_fraction": (0.0, 1.0),
    "requirements.torque.max": (0.0, 1e6),  # N m
    "requirements.bound": (0.0, 1e3),  # tracking and observer (rad, or the norm of the error)
    "requirements.settle": (0.0, 3600.0),  # s
    "requirements.recovery": (0.0, 3600.0),  # s
    "requirements.guaranteed.bound": (0.0, 10.0),  # rad
    "search.runs": (1, 10_000),
    "search.seed": (0, 2**62),
    "search.popsize": (1, 1000),
    "search.maxiter": (0, 10_000),
    "search.validation_runs": (1, 100_000),
    "search.validation_seed": (0, 2**62),
    "search.margin": (0.0, 0.9),
    "variables.pole": (-1e6, 0.0),  # 1/s: the poles' bounds, low >= -1e6, high < 0
}
OPEN_LOW = frozenset({"pass_fraction", "requirements.torque.max", "requirements.bound",
                      "requirements.guaranteed.bound"})  # fmt: skip
_MARGIN_CAP = 1.0  # margins are reported as computed; the constraints clip them to [FAILED_MARGIN, 1]
_SIGNIFICANT = 4  # candidate values are rounded to this many significant digits (readable, reproducible files)


@dataclass(frozen=True)
class Requirement:
    """One requirement (see the module docstring): ``kind``, its bounds and time windows (s)."""

    kind: str
    bound: tuple[float, ...] = ()  # torque: 5 values (N m); tracking: rad; observer: 1; certified: (); guaranteed: rad
    settle: float = 0.0
    recovery: float = 0.0
    premises: str = ""  # guaranteed: the shipped conditions the premises are derived for


@dataclass(frozen=True)
class Variable:
    """A decision variable of the search (:data:`VARIABLES`) with its bounds."""

    name: str
    low: float
    high: float


@dataclass(frozen=True)
class Search:
    """The search's settings: runs per candidate and their seed, the optimiser's population factor and
    generations and seed, and the held-out validation campaign."""

    runs: int = 8
    seed: int = 1
    popsize: int = 4
    maxiter: int = 12
    validation_runs: int = 100
    validation_seed: int = 99
    margin: float = 0.0  # the margin every requirement must keep on the search runs (room for held-out runs)
    #: Requirements the search does not hold its candidates to (the validation still checks them): one no candidate
    #: can meet (``certified`` for designs whose premises are assumed) would stop every candidate at its first run.
    exclude: tuple[str, ...] = ()


@dataclass(frozen=True)
class Requirements:
    """A parsed, checked requirements file."""

    name: str
    description: str
    source: str
    sha256: str
    conditions: Any  # exo_design.campaign.Campaign
    base: Design
    requirements: tuple[Requirement, ...]
    objective: str
    pass_fraction: float
    search: Search
    variables: tuple[Variable, ...]
    text: str = ""

    def requirement(self, kind: str) -> Requirement | None:
        return next((r for r in self.requirements if r.kind == kind), None)

    def key(self) -> str:
        """SHA-256 of what an evaluation depends on: the conditions' key, the requirements, the base design."""
        parts = {"conditions": self.conditions.key, "requirements": [dataclasses.asdict(r) for r in self.requirements],
                 "base": self.base.canonical_sha256(), "objective": self.objective,
                 "variables": [dataclasses.asdict(v) for v in self.variables]}  # fmt: skip
        return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def shipped_requirements() -> tuple[str, ...]:
    """Names of the requirements shipped in ``exo_design/data/requirements``."""
    return shipped_names("requirements")


def _int(t: Mapping[str, Any], key: str, *, file: str, where: str, low: int, high: int, default: int) -> int:
    v = t.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
        raise ConfigError(f"expected an integer in [{low}, {high}], found {describe(v)}", file=file,
                          key=f"{where}.{key}" if where else key)  # fmt: skip
    return int(v)


def _limited(t: Mapping[str, Any], key: str, limit: str, *, file: str, where: str, unit: str = "") -> float:
    """``t[key]`` within ``LIMITS[limit]``, its low end excluded when ``limit`` is in :data:`OPEN_LOW` (the same
    table the schema reads)."""
    lo, hi = LIMITS[limit]
    return get_range(t, key, file=file, where=where, low=lo, high=hi, low_open=limit in OPEN_LOW, unit=unit)


def _requirement(kind: str, t: Any, file: str, default_premises: str = "") -> Requirement:
    where = f"requirements.{kind}"
    if not isinstance(t, Mapping):
        raise ConfigError(f"expected a table, found {describe(t)}", file=file, key=where)
    required, optional = SECTIONS[where]
    check_keys(t, file=file, where=where, required=required, optional=optional)
    if kind == "torque":
        v = t["max"]
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = [v] * 5
        if not isinstance(v, list) or len(v) != 5:
            raise ConfigError(f"expected a number or 5 numbers (N m), found {describe(v)}", file=file,
                              key=f"{where}.max")  # fmt: skip
        bound = tuple(_limited({"max": x}, "max", "requirements.torque.max", file=file, where=where, unit="N m")
                      for x in v)  # fmt: skip
        return Requirement(kind=kind, bound=bound)
    if kind in ("tracking", "observer"):
        bound = _limited(t, "bound", "requirements.bound", file=file, where=where)
        settle, recovery = (_limited(t, k, f"requirements.{k}", file=file, where=where, unit="s") if k in t else 0.0
                            for k in ("settle", "recovery"))  # fmt: skip
        return Requirement(kind=kind, bound=(bound,), settle=settle, recovery=recovery)
    if kind == "guaranteed":
        from .config import shipped_names

        bound = _limited(t, "bound", "requirements.guaranteed.bound", file=file, where=where, unit="rad")
        name = get_string(t, "premises", file=file, where=where, default=default_premises)
        if name not in shipped_names("premises"):
            raise ConfigError(f"expected one of the shipped conditions ({', '.join(shipped_names('premises'))}), "
                              f"found {name!r}", file=file, key=f"{where}.premises")  # fmt: skip
        return Requirement(kind=kind, bound=(bound,), premises=name)
    return Requirement(kind=kind)


def _variables(t: Any, base: Design, file: str) -> tuple[Variable, ...]:
    if not isinstance(t, Mapping):
        raise ConfigError(f"expected a table of name = [low, high], found {describe(t)}", file=file, key="variables")
    out = []
    for name, b in t.items():
        key = f"variables.{name}"
        if name not in VARIABLES:
            raise ConfigError(f"unknown variable (expected one of: {', '.join(VARIABLES)})", file=file, key=key)
        if not isinstance(b, list) or len(b) != 2:
            raise ConfigError(f"expected bounds [low, high], found {describe(b)}", file=file, key=key)
        lo, hi = (get_number({"b": x}, "b", file=file, where=key) for x in b)
        if not lo < hi:
            raise ConfigError(f"expected low < high, found [{lo!r}, {hi!r}]", file=file, key=key)
        if name.endswith(("pole_1", "pole_2")) and not (hi < LIMITS["variables.pole"][1]
                                                        and lo >= LIMITS["variables.pole"][0]):
            raise ConfigError(f"expected stable real poles, -1e6 <= low < high < 0, found [{lo!r}, {hi!r}]", file=file,
                              key=key)  # fmt: skip
        if name == "track_bound" and not lo > 0:
            raise ConfigError(f"expected low > 0 (rad), found {lo!r}", file=file, key=key)
        if not name.endswith(("pole_1", "pole_2")) and not lo >= 0:
            raise ConfigError(f"expected low >= 0, found {lo!r}", file=file, key=key)
        section, law_key = VARIABLES[name][0], VARIABLES[name][1]
        if section.startswith("law") and base.law is None:
            raise ConfigError("belongs to a baseline law's design ([law]); the base design is the paper's law",
                              file=file, key=key)  # fmt: skip
        if not section.startswith("law") and base.law is not None:
            raise ConfigError(f"belongs to the paper's law; the base design is law {base.law.name!r}'s", file=file,
                              key=key)  # fmt: skip
        if section == "law" and law_key not in base.law.SCHEMA:
            raise ConfigError(f"law {base.law.name!r} has no parameter {law_key!r} (expected one of: "
                              f"{', '.join(base.law.SCHEMA)})", file=file, key=key)  # fmt: skip
        out.append(Variable(name=name, low=float(lo), high=float(hi)))
    if not out:
        raise ConfigError("the search space is empty: give at least one variable with bounds", file=file,
                          key="variables")  # fmt: skip
    # every corner of the box must give a valid design (so that no candidate is refused mid-search)
    for corner in ([v.low for v in out], [v.high for v in out]):
        try:
            design_with(base, out, np.array(corner))
        except ConfigError as exc:
            raise ConfigError(f"a candidate at the bounds is not a valid design: {exc.detail}", file=file,
                              key=f"variables ({exc.key})") from None  # fmt: skip
    return tuple(out)


def _round(x: float) -> float:
    return float(f"{x:.{_SIGNIFICANT}g}") if x != 0 else 0.0


def design_with(base: Design, variables: Iterable[Variable], x: np.ndarray, *, name: str = "candidate",
                rationale: str = "a candidate of exo-design tune") -> Design:  # fmt: skip
    """The base design with the variables set to ``x`` (rounded to 4 significant digits).

    ``eps_min``, when a variable, is also the certificate's operating eps (``[check] eps``), so that the
    certificate holds evidence at the floor the switching may stop at.
    """
    doc = base.to_dict()
    vals = {v.name: _round(float(xi)) for v, xi in zip(variables, x, strict=True)}
    doc["about"] = {"name": name, "rationale": rationale}
    if base.law is not None:
        return parse_design(_with_law_values(doc, vals, base.joints), source=name)
    g = doc["gains"]
    for which in ("controller", "observer"):
        names = [f"{which}_pole_1", f"{which}_pole_2"]
        if any(n in vals for n in names):
            cur = g.get(f"{which}_poles")
            if cur is None or any(isinstance(p, list) for p in cur):
                cur = [-1.0, -2.0]
                if not all(n in vals for n in names):
                    raise ConfigError(f"the base design gives {which} gains as coefficients or complex poles: make "
                                      "both poles variables", key=names[0])  # fmt: skip
            g[f"{which}_poles"] = [vals.get(names[0], cur[0]), vals.get(names[1], cur[1])]
            g.pop("k1" if which == "controller" else "l1", None)
            g.pop("k2" if which == "controller" else "l2", None)
    for n in ("eps0", "a", "mu"):
        if n in vals:
            doc["switching"][n] = vals[n]
    ctrl = doc.setdefault("controller", {})
    if "dead_zone" in vals:
        ctrl["dead_zone"] = vals["dead_zone"]
    for n in ("track_bound", "mu_track"):
        if n in vals:
            ctrl[n] = vals[n]
    if "eps_min" in vals:
        ctrl["eps_min"] = vals["eps_min"]
        doc.setdefault("check", {})["eps"] = vals["eps_min"]
    if any(n.startswith("saturation_u") for n in vals):
        given = base.saturation[0] if base.saturation is not None and base.saturation[0] is not None else None
        u = [vals.get(f"saturation_u_{j}", vals.get("saturation_u", None if given is None else given[j - 1]))
             for j in range(1, 6)]  # fmt: skip
        if any(x is None for x in u):
            raise ConfigError("a joint without a bound on u: give saturation_u (every joint) or saturation_u_J for "
                              "every joint J, or a base design with saturation levels", key="saturation_u")  # fmt: skip
        ctrl["saturation"] = {"u": u, "estimates": "auto"}
    if not ctrl:
        doc.pop("controller")
    return parse_design(doc, source=name)


def _with_law_values(doc: dict[str, Any], vals: Mapping[str, float], n: int) -> dict[str, Any]:
    """A baseline law's design document with its variables set: law_<key> on every joint, then law_<key>_<j>."""
    law = doc["law"]
    joint = {name: vals[name] for name in vals if name != f"law_{VARIABLES[name][1]}" and name != "law_cutoff"}
    for name in vals.keys() - joint.keys():
        section, key, _ = VARIABLES[name]
        (law["velocity"] if section == "law.velocity" else law)[key] = vals[name]
    for name, value in joint.items():
        key, j = VARIABLES[name][1], int(name.rsplit("_", 1)[1])
        if j > n:
            raise ConfigError(f"the design has {n} joints", key=f"variables.{name}")
        cur = list(law[key]) if isinstance(law[key], list) else [law[key]] * n
        cur[j - 1] = value
        law[key] = cur
    return doc


def load_requirements(path: str | Path, overrides: Iterable[str] = ()) -> Requirements:
    """Load a requirements file, or a shipped one by name, with ``section.key=value`` overrides.

    Raises
    ------
    ConfigError
        Naming the file and the field: an unknown requirement or variable, inverted bounds, a variable
        without bounds, an empty search space, an objective that is not a requirement, bad conditions.
    """
    from .campaign import parse_campaign

    doc, raw, source, base_dir = read_input(path, "requirements", "requirements")
    cond_dir = base_dir
    if "extends" in doc:
        doc, raw, cond_dir, base_dir = read_extended(doc, raw, source, base_dir, "requirements", "requirements",
                                                     ("conditions", "design"))
    doc = set_fields(doc, overrides, source=source, sections={"about", "conditions", "design", "search"},
                     top_level=True)  # fmt: skip
    check_keys(doc, file=source, where="", required=SECTIONS[""][0], optional=SECTIONS[""][1])
    about = doc.get("about", {})
    check_keys(about, file=source, where="about", optional=SECTIONS["about"][1])
    cond = doc["conditions"]
    if not isinstance(cond, Mapping):
        raise ConfigError(f"expected a table, found {describe(cond)}", file=source, key="conditions")
    try:
        camp = parse_campaign(dict(cond), source=source, base=cond_dir,
                              sha256=hashlib.sha256(raw).hexdigest())  # fmt: skip
    except ConfigError as exc:
        if exc.file != source:
            raise
        raise ConfigError(exc.detail, file=source, key=f"conditions.{exc.key}" if exc.key else "conditions") from None
    dsec = doc.get("design", {})
    check_keys(dsec, file=source, where="design", optional=SECTIONS["design"][1])
    base_name = get_string(dsec, "base", file=source, where="design", default="")
    sets = dsec.get("set", [])
    if not isinstance(sets, list) or not all(isinstance(x, str) for x in sets):
        raise ConfigError(f"expected a list of section.key=value strings, found {describe(sets)}", file=source,
                          key="design.set")  # fmt: skip
    from .campaign import _scenario
    from .sim.scenario import check_design_arm

    sc = _scenario(camp)  # the conditions' scenario, as every run varies it
    try:
        if base_name:
            p = Path(base_name)
            if base_dir is not None and not p.is_absolute() and (base_dir / p).exists():
                base_name = str(base_dir / p)
            base = load_design(base_name, sets)
        else:
            base = parse_design(apply_overrides(sc.design.to_dict(), sets, source=source), source=source)
    except ConfigError as exc:
        raise ConfigError(f"names a design that cannot be used: {exc}", file=source, key="design.base") from None
    check_design_arm(base, n=sc.n, arm=sc.plant_arm, scenario=f"{source}: conditions.scenario {sc.source}")
    rt = doc["requirements"]
    if not isinstance(rt, Mapping) or not rt:
        raise ConfigError(f"expected one or more tables [requirements.KIND] ({', '.join(KINDS)})", file=source,
                          key="requirements")  # fmt: skip
    for k in rt:
        if k not in KINDS:
            raise ConfigError(f"unknown requirement (expected one of: {', '.join(KINDS)})", file=source,
                              key=f"requirements.{k}")  # fmt: skip
    reqs = tuple(_requirement(k, rt[k], source, Path(str(camp.scenario)).stem) for k in KINDS if k in rt)
    objective = get_string(doc, "objective", file=source, where="")
    if objective not in rt or objective in ("certified", "guaranteed"):
        raise ConfigError(f"expected one of the requirements with a value to minimise "
                          f"({', '.join(k for k in rt if k not in ('certified', 'guaranteed'))}), found "
                          f"{objective!r}", file=source, key="objective")  # fmt: skip
    pf = _limited(doc, "pass_fraction", "pass_fraction", file=source, where="") if "pass_fraction" in doc else 0.95
    st = doc.get("search", {})
    check_keys(st, file=source, where="search", optional=SECTIONS["search"][1])
    defaults = Search()

    def whole(key: str) -> int:
        lo, hi = LIMITS[f"search.{key}"]
        return _int(st, key, file=source, where="search", low=int(lo), high=int(hi), default=getattr(defaults, key))

    exclude = st.get("exclude", [])
    kinds = [q.kind for q in reqs]
    if (not isinstance(exclude, list) or any(not isinstance(k, str) or k not in kinds for k in exclude)
            or objective in exclude or len(set(exclude)) < len(exclude)):  # fmt: skip
        raise ConfigError(f"expected a list of this file's requirements other than the objective "
                          f"({', '.join(k for k in kinds if k != objective)}), found {describe(exclude)}",
                          file=source, key="search.exclude")  # fmt: skip
    search = Search(
        runs=whole("runs"), seed=whole("seed"), popsize=whole("popsize"), maxiter=whole("maxiter"),
        validation_runs=whole("validation_runs"), validation_seed=whole("validation_seed"),
        margin=_limited(st, "margin", "search.margin", file=source, where="search") if "margin" in st
        else defaults.margin, exclude=tuple(exclude),
    )  # fmt: skip
    if search.validation_seed in (search.seed, camp.seed):
        raise ConfigError(f"expected a validation seed that neither the search ({search.seed}) nor the conditions "
                          f"({camp.seed}) use, found {search.validation_seed}", file=source,
                          key="search.validation_seed")  # fmt: skip
    variables = _variables(doc["variables"], base, source)
    return Requirements(
        name=get_string(about, "name", file=source, where="about", default=Path(source).stem),
        description=get_string(about, "description", file=source, where="about"), source=source,
        sha256=hashlib.sha256(raw).hexdigest(), conditions=camp, base=base, requirements=reqs, objective=objective,
        pass_fraction=pf, search=search, variables=variables, text=raw.decode("utf-8"),
    )  # fmt: skip


# the requirement functions ------------------------------------------------------------------------------------
