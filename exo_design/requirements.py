"""Requirements: what a design must meet on the exoskeleton, under which conditions (``exo-design check``).

A requirements file (TOML; shipped example ``clinical``, addressable by name)::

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

The requirements (one function each, :func:`requirement_values`, computed from a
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
import math
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .config import check_keys, describe, get_number, get_range, get_string, read_input, shipped_names
from .design.spec import Design, apply_overrides, load_design, parse_design, set_fields
from .errors import ConfigError, ExoDesignError
from .patient.population import patient_strata

__all__ = ["Requirement", "Requirements", "Variable", "Search", "KINDS", "VARIABLES", "load_requirements",
           "shipped_requirements", "requirement_values", "evaluate_run", "check_design", "preflight", "CheckResult",
           "design_with"]  # fmt: skip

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
#: table -> (required keys, optional keys) of a requirements file ("" is the top level; ``conditions`` is a
#: campaign, :data:`exo_design.campaign.SECTIONS`); the JSON Schema (:mod:`exo_design.formats`) is built from this
#: table, :data:`LIMITS`, :data:`KINDS` and :data:`VARIABLES`.
SECTIONS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "": (frozenset({"conditions", "requirements", "objective", "variables"}),
         frozenset({"about", "pass_fraction", "design", "search"})),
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
    doc["about"] = {"name": name, "rationale": rationale}
    return parse_design(doc, source=name)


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
    doc = set_fields(doc, overrides, source=source, sections={"about", "conditions", "design", "search"},
                     top_level=True)  # fmt: skip
    check_keys(doc, file=source, where="", required=SECTIONS[""][0], optional=SECTIONS[""][1])
    about = doc.get("about", {})
    check_keys(about, file=source, where="about", optional=SECTIONS["about"][1])
    cond = doc["conditions"]
    if not isinstance(cond, Mapping):
        raise ConfigError(f"expected a table, found {describe(cond)}", file=source, key="conditions")
    try:
        camp = parse_campaign(dict(cond), source=source, base=base_dir,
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
def _window(r: Any, req: Requirement) -> np.ndarray:
    """The samples from ``settle`` on, outside the ``recovery`` seconds after each fault."""
    sel = r.t >= req.settle
    for tf in r.fault_times:
        sel &= ~((r.t >= tf) & (r.t < tf + req.recovery))
    return sel


def requirement_values(r: Any, reqs: Iterable[Requirement]) -> dict[str, dict[str, Any]]:
    """Every requirement's value, bound and margin on one run (see the module docstring).

    Parameters
    ----------
    r : SimulationResult
    reqs : Requirement
    """
    from .sim.results import certified_by

    out: dict[str, dict[str, Any]] = {}
    for req in reqs:
        if req.kind == "torque":
            peak = np.abs(r.tau).max(axis=0)
            rel = (np.array(req.bound) - peak) / np.array(req.bound)
            out["torque"] = {"value": [float(x) for x in peak], "bound": list(req.bound), "margin": float(rel.min()),
                             "worst_joint": int(np.argmin(rel)) + 1, "utilisation": float((peak / req.bound).max())}
        elif req.kind in ("tracking", "observer"):
            if req.kind == "tracking":
                norm = np.linalg.norm(r.x1, axis=1)
            else:
                norm = np.linalg.norm(np.concatenate([r.x1, r.x2], axis=1) - r.x_hat, axis=1)
            sel = _window(r, req)
            value = float(norm[sel].max()) if sel.any() else 0.0
            b = req.bound[0]
            out[req.kind] = {"value": value, "bound": b, "margin": (b - value) / b}
        elif req.kind == "certified":
            e = float(r.eps[-1])
            lo, hi = r.eps_min_sampled, r.eps_star_lmi
            inside = min(math.log10(e / lo) if lo > 0 else math.inf, math.log10(hi / e) if hi > 0 else -math.inf)
            has = "lmi" in certified_by(r)
            prem = r.metrics.get("premises") or {}
            grounded = prem.get("kind") == "derived" and bool(prem.get("holds"))
            margin = min(inside, _MARGIN_CAP) if has and grounded else min(inside, 0.0) - 1.0
            margin = max(margin, FAILED_MARGIN)  # no evidence at all (eps*_LMI = 0): the floor, never -inf
            out["certified"] = {"value": e, "bound": [lo, hi], "margin": float(margin), "evidence": has,
                                "premises": prem.get("kind"), "premises_hold": bool(prem.get("holds"))}  # fmt: skip
    return out


def with_premises(req: Requirements, design: Design) -> Design:
    """``design`` with the premises ``[requirements.guaranteed]`` names (derived for the conditions), or as it is
    without that requirement. Premises change what is proven, never what runs."""
    g = req.requirement("guaranteed")
    if g is None:
        return design
    from .design.premises import parse_premises

    kind, region, pset = parse_premises({"kind": "derived", "conditions": g.premises}, source=req.source,
                                        n=design.joints, rho=(design.rho_min, design.rho_max))  # fmt: skip
    return dataclasses.replace(design, premises_kind=kind, region=region, plant_set=pset)


def preflight(req: Requirements, design: Design) -> Design:
    """Check, in the client and before any run is sent out, everything a run of ``design`` under the conditions
    reads: the premises ``[requirements.guaranteed]`` names (derived for the design's joints), the design against
    the conditions' arm (:func:`~exo_design.sim.scenario.check_design_arm`), and the first run's variation of the
    scenario. Returns ``design`` with those premises (:func:`with_premises`).

    Raises
    ------
    ConfigError
        (exit code 2) For any of them, naming the file and the field, as a run in this process would.
    """
    from .campaign import _variant, draw
    from .sim.scenario import with_design

    d = with_premises(req, design)
    camp = req.conditions
    with_design(_variant(camp, draw(camp, 0)), d)
    return d


def envelope_note(req: Requirements, design: Design) -> str | None:
    """One warning line when the conditions' scenario (with their settings, before the runs' variations) leaves the
    envelope of ``design``'s derived premises, or when the variations reach outside it (the initial offsets, the
    faults' rho and the constants' box); None otherwise."""
    from .sim.envelope import envelope_breaches
    from .sim.scenario import load_scenario

    if design.premises_kind != "derived" or design.region is None:
        return None
    camp = req.conditions
    sc = load_scenario(camp.scenario, camp.scenario_set)
    found = envelope_breaches(sc, design)
    reg, ps = design.region, design.plant_set
    offset = camp.initial_q
    if camp.patient is not None and sc.patient is None:
        lo, hi = camp.patient.body_mass
        found.append(f"wearers drawn ({lo:g}-{hi:g} kg): the premises' plant set holds the arm's constants, no wearer")
    if camp.interaction is not None and sc.interactions:
        from .sim.envelope import interaction_peak

        peak = interaction_peak(sc.interactions, reg, max(camp.interaction))
        if peak > ps.interaction * (1 + 1e-9) + 1e-12:
            found.append(f"the wearer's torques drawn up to {peak:.3g} N m > the premises' interaction "
                         f"{ps.interaction:g} N m")  # fmt: skip
    if offset and sc.reference.start == "measured":
        offset = 0.0  # the offsets move the reference's start (measured), not x1(0): the scenario's check has it
    if offset:
        norm = float(offset) * math.sqrt(design.joints)
        if norm > reg.initial_x1 * (1 + 1e-9) + 1e-12:
            found.append(f"initial offsets up to {offset:g} rad per joint ({norm:.3g} in norm) > {reg.initial_x1:g}")
        box = reg.initial_x1_joint
        if box is not None and float(offset) > min(box) * (1 + 1e-9) + 1e-12:
            found.append(f"initial offsets up to {offset:g} rad per joint > the initial set's {min(box):g} per joint")
    rho = camp.rho
    if rho and (min(rho) < ps.rho_min - 1e-12 or max(rho) > ps.rho_max + 1e-12):
        found.append(f"fault rho in [{min(rho):g}, {max(rho):g}] outside [{ps.rho_min:g}, {ps.rho_max:g}]")
    if camp.vary_plant and ps.tolerance < 1.0:
        found.append(f"plants drawn over the Table 1-2 box, the premises' box is {ps.tolerance:g} x it")
    if camp.friction and max(camp.friction) > ps.friction + 1e-12:
        found.append(f"friction up to {max(camp.friction):g} N m > {ps.friction:g} N m")
    if not found:
        return None
    more = f" (+{len(found) - 3} more)" if len(found) > 3 else ""
    return (f"warning: the conditions of {req.name} leave the envelope design {design.name} is certified for: "
            f"{'; '.join(found[:3])}{more}")


def guaranteed_value(req: Requirement, design: Design) -> dict[str, Any]:
    """The ``guaranteed`` requirement of a design (the module docstring): value x1_bound (rad), its margin, and why.

    The margin is (bound - x1_bound) / bound when the certificate is certified for the plant set, else at most -1
    (how far the bound is, when there is one, still shows)."""
    from .design.certificate import certify_cached

    cert = certify_cached(design)
    g = cert["guarantee"] or {}
    x1 = g.get("x1_bound")
    b = req.bound[0]
    for_set = cert["premises"]["kind"] == "derived" and cert.verdict == "certified" and g.get("invariant") is True
    rel = (b - x1) / b if x1 is not None else FAILED_MARGIN
    margin = min(rel, _MARGIN_CAP) if for_set else min(rel, 0.0) - 1.0
    why = (cert["verdict_text"] if for_set else
           next((r for r in reversed(cert.reasons) if "not certified" in r or "outside" in r or "not verified" in r),
                cert["verdict_text"]))  # fmt: skip
    return {"value": x1, "bound": b, "margin": float(max(margin, FAILED_MARGIN)), "premises": req.premises,
            "certified_for_plant_set": for_set, "ratio": g.get("ratio"), "reason": why}  # fmt: skip


def _failed(reqs: Iterable[Requirement], reason: str) -> dict[str, dict[str, Any]]:
    return {q.kind: {"value": None, "bound": list(q.bound) if len(q.bound) != 1 else q.bound[0],
                     "margin": FAILED_MARGIN, "failed": reason} for q in reqs}  # fmt: skip


def evaluate_run(req: Requirements, design: Design, i: int, *, seed: int | None = None, compile_c: bool = False,
                 margin: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """Run ``i`` of the conditions (drawn with ``seed``, default the conditions') with ``design``: a JSON row of
    its inputs and of every requirement's value and margin (a failed run meets none); ``meets`` when every
    margin is at least ``margin``."""
    from .campaign import _variant, draw
    from .sim import simulate

    camp = req.conditions if seed is None else dataclasses.replace(req.conditions, seed=seed)
    design = with_premises(req, design)
    inputs = draw(camp, i)
    row: dict[str, Any] = {"run": i, "seed": [camp.seed, i], "inputs": inputs}
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            result = simulate(scenario=_variant(camp, inputs), design=design, parametric_plant=True,
                              compile_c=compile_c)  # fmt: skip
    except ExoDesignError as exc:
        row.update(status="failed", reason=f"{type(exc).__name__}: {exc}", values=_failed(req.requirements, str(exc)))
        return row
    except Exception as exc:  # recorded, never a worker's traceback
        row.update(status="failed", reason=f"internal error: {type(exc).__name__}: {exc}",
                   values=_failed(req.requirements, "internal error"))  # fmt: skip
        return row
    values = requirement_values(result, req.requirements)
    rom = result.metrics.get("range_of_motion")
    if rom:  # a run with a wearer: it must stay inside the wearer's ranges of motion (margin in rad)
        values["range_of_motion"] = {"value": rom["margin"], "bound": 0.0, "margin": rom["margin"],
                                     "worst_joint": rom["joint"]}  # fmt: skip
    g = req.requirement("guaranteed")
    if g is not None:
        values["guaranteed"] = guaranteed_value(g, design)
    row.update(status="ok", values=json.loads(json.dumps(values)), final_eps=float(result.eps[-1]),
               n_switches=len(result.switches),
               premises=json.loads(json.dumps(result.metrics.get("premises"))))  # fmt: skip
    row["meets"] = all(v["margin"] >= margin for v in values.values())
    return row


@dataclass(frozen=True)
class CheckResult:
    """The outcome of :func:`check_design`: every run's row, and per requirement the worst value and margin and
    the fraction of runs meeting it; ``fraction`` of the runs meet every requirement."""

    requirements: str
    design: str
    runs: int
    seed: int
    rows: tuple[dict[str, Any], ...]
    table: tuple[dict[str, Any], ...]
    fraction: float
    pass_fraction: float
    design_sha256: str = ""  # the design's canonical content (Design.canonical_sha256)

    @property
    def passed(self) -> bool:
        return self.fraction >= self.pass_fraction - 1e-12

    def to_dict(self) -> dict[str, Any]:
        return {"exo_design_check": 1, "requirements": self.requirements, "design": self.design, "runs": self.runs,
                "seed": self.seed, "fraction": self.fraction, "pass_fraction": self.pass_fraction,
                "passed": self.passed, "design_sha256": self.design_sha256, "table": list(self.table),
                "strata": patient_strata(self.rows), "rows": list(self.rows)}  # fmt: skip

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, source: str = "check JSON") -> CheckResult:
        """A check read back from :meth:`to_dict` (``exo-design check --json``); a malformed one exits 2."""
        try:
            if d.get("exo_design_check") != 1:
                raise KeyError("exo_design_check")
            out = cls(requirements=str(d["requirements"]), design=str(d["design"]), runs=int(d["runs"]),
                      seed=int(d["seed"]), rows=tuple(d["rows"]), table=tuple(d["table"]),
                      fraction=float(d["fraction"]), pass_fraction=float(d["pass_fraction"]),
                      design_sha256=str(d.get("design_sha256", "")))  # fmt: skip
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ConfigError(f"expected a check written by exo-design check --json ({exc})", file=source) from None
        return out


def summarise(req: Requirements, rows: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], float]:
    """Per requirement: the worst value and margin over the rows, and the fraction meeting it; the fraction of
    rows meeting every requirement."""
    table = []
    for q in req.requirements:
        margins = np.array([r["values"][q.kind]["margin"] for r in rows])
        worst = int(np.argmin(margins))
        v = rows[worst]["values"][q.kind]
        table.append({"requirement": q.kind, "bound": v["bound"], "worst_value": v["value"],
                      "worst_margin": float(margins[worst]), "worst_run": rows[worst]["run"],
                      "fraction": float((margins >= 0).mean())})  # fmt: skip
    rom = [r for r in rows if "range_of_motion" in r["values"]]
    if rom:  # runs with a wearer: the wearer's ranges of motion (margin in rad)
        margins = np.array([r["values"]["range_of_motion"]["margin"] for r in rom])
        worst = int(np.argmin(margins))
        table.append({"requirement": "range_of_motion", "bound": 0.0, "worst_value": float(margins[worst]),
                      "worst_margin": float(margins[worst]), "worst_run": rom[worst]["run"],
                      "fraction": float((margins >= 0).sum() / len(rows))})  # fmt: skip
    every = np.array([all(r["values"][q.kind]["margin"] >= 0 for q in req.requirements)
                      and r["values"].get("range_of_motion", {"margin": 0.0})["margin"] >= 0 for r in rows])
    return table, float(every.mean()) if rows else 0.0


def check_design(req: Requirements, design: Design, *, runs: int | None = None, seed: int | None = None,
                 scheduler: str | None = None, workers: int | None = None, client: Any = None,
                 progress: Callable[[int, int], None] | None = None) -> CheckResult:  # fmt: skip
    """Evaluate ``design`` on ``runs`` runs of the conditions drawn with ``seed`` (defaults: the conditions'),
    on Dask (``client``, or a cluster of ``workers`` or at ``scheduler``; ``workers`` = 0: in this process)."""
    import contextlib

    from . import signals
    from .campaign import check_run_options, dask_client

    n = req.conditions.runs if runs is None else runs
    s = req.conditions.seed if seed is None else seed
    check_run_options(workers=workers, scheduler=scheduler)
    preflight(req, design)  # a bad input is found here, before any run is sent out
    rows: list[dict[str, Any]] = []
    if client is None and workers == 0 and scheduler is None:
        for i in range(n):
            rows.append(evaluate_run(req, design, i, seed=s))
            signals.raise_if_pending()
            if progress:
                progress(len(rows), n)
    else:
        from dask.distributed import as_completed

        ctx = contextlib.nullcontext(client) if client is not None else dask_client(scheduler=scheduler,
                                                                                      workers=workers)  # fmt: skip
        with ctx as cl:
            futs = cl.map(evaluate_run, [req] * n, [design] * n, list(range(n)), seed=s, pure=False)
            index = {f.key: i for i, f in enumerate(futs)}
            for fut in as_completed(futs):
                try:
                    rows.append(fut.result())
                except ExoDesignError:
                    raise  # a bad input or a failed computation found on a worker: as in this process (exit 2, 3)
                except Exception as exc:  # a lost worker: the run is recorded as failed
                    i = index[fut.key]
                    rows.append({"run": i, "seed": [s, i], "status": "failed", "meets": False,
                                 "reason": f"the worker running it was lost ({type(exc).__name__})",
                                 "values": _failed(req.requirements, "worker lost")})  # fmt: skip
                signals.raise_if_pending()
                if progress:
                    progress(len(rows), n)
    rows.sort(key=lambda r: r["run"])
    table, frac = summarise(req, rows)
    return CheckResult(requirements=req.name, design=design.name, runs=n, seed=s, rows=tuple(rows),
                       table=tuple(table), fraction=frac, pass_fraction=req.pass_fraction,
                       design_sha256=design.canonical_sha256())  # fmt: skip


def check_text(res: CheckResult) -> str:
    """The pass/fail table of a check, as the terminal shows it."""

    def fmt(x: Any) -> str:
        if x is None:
            return "failed"
        if isinstance(x, list):
            return "[" + ", ".join(f"{v:.3g}" for v in x) + "]"
        return f"{x:.4g}"

    lines = [f"{res.design} on {res.requirements}: {res.runs} runs (seed {res.seed})",
             f"{'requirement':12s} {'bound':>36s} {'worst value':>36s} {'margin':>8s} {'runs meeting':>12s}"]
    for row in res.table:
        lines.append(f"{row['requirement']:12s} {fmt(row['bound']):>36s} {fmt(row['worst_value']):>36s} "
                     f"{row['worst_margin']:>8.3f} {100 * row['fraction']:>11.1f}%")  # fmt: skip
    g = next((r["values"]["guaranteed"] for r in res.rows if "reason" in r["values"].get("guaranteed", {})), None)
    if g is not None:  # a property of the design: one line says why it is met or not
        bound = "none" if g["value"] is None else f"{g['value']:.4g} rad"
        lines.append(f"guaranteed: the certificate with premises derived for the conditions '{g['premises']}' "
                     f"guarantees {bound}: {g['reason']}")  # fmt: skip
    cert = [r["values"]["certified"] for r in res.rows if r.get("status") == "ok" and "certified" in r["values"]]
    missed = [c for c in cert if c["margin"] < 0]
    if missed:  # why the proof-requirement is missed, in one line
        assumed = sum(c.get("premises") != "derived" for c in missed)
        unheld = sum(c.get("premises") == "derived" and not c.get("premises_hold") for c in missed)
        why = []
        if assumed:
            why.append(f"{assumed} on premises assumed (typed into the design), which no run's eps can rest on")
        if unheld:
            why.append(f"{unheld} whose derived premises do not hold on the run (the run leaves the plant set or "
                       "the region)")  # fmt: skip
        rest = len(missed) - assumed - unheld
        if rest:
            why.append(f"{rest} ending at an eps outside the certified window or without LMI evidence")
        lines.append(f"certified: missed on {len(missed)} of {len(cert)} runs: {'; '.join(why)}")
    strata = patient_strata(res.rows)
    if strata:  # the runs drew wearers: the pass fraction per stratum (every requirement, and the simulated ones)
        lines.append("per patient stratum (sex, body mass; every requirement / the simulated ones): " + "; ".join(
            f"{s['stratum']}: {100 * s['fraction']:.0f} % / {100 * s['simulated']:.0f} % of {s['runs']}"
            for s in strata))  # fmt: skip
    verdict = "pass" if res.passed else "fail"
    lines.append(f"{100 * res.fraction:.1f} % of the runs meet every requirement (required: "
                 f"{100 * res.pass_fraction:.1f} %): {verdict}")  # fmt: skip
    return "\n".join(lines) + "\n"
