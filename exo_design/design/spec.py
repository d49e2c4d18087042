"""Design files: the gains, uncertainty bounds, Lyapunov weight and switching law of a controller.

Layout (TOML; ``exo-design schema design`` prints its JSON Schema, and the docs' design-file page
has every field with its units and range)::

    [about]        name = "..."  rationale = "..."                       # optional
    [gains]        controller_poles = [p1, p2]   or  k1 = ..  k2 = ..       # A_K per joint
                   observer_poles   = [p1, p2]   or  l1 = ..  l2 = ..       # A_L per joint
    [uncertainty]  c = ..  v = ..  rho_min = ..  rho_max = ..               # Assumptions 1 and 2
    [lyapunov]     d = <number> or "optimize"   d_bounds = [lo, hi]
    [switching]    eps0 = ..  a = ..  mu = ..
    [check]        eps = ..   by = "lmi" | "lemma1"                        # optional operating eps;
                                                                           # the proof that decides
    [implementation]  sample_rate = ..  delay = ..  observer = "exact" | "euler"   # optional: the
                   controller on the device (Hz, whole samples of delay, observer discretisation)
    [premises]     kind = "assumed" | "derived"  conditions = "clinical"  (region and plant set: see
                   exo_design.design.premises)   # optional: what Assumption 1 rests on (default assumed)
    [arm]          links = "second_arm" | "arm.urdf"  tip = ..  locked = [..]   or  joints = 7   # optional:
                   the arm the design is for; its number of joints n enters sigma and T(eps) (default 5)
    [controller]   dead_zone = ..  eps_min = ..  saturation = {u = .., estimates = "auto"}   # optional:
                   observer_start = "zero" | "measured"   track_bound = ..  mu_track = ..
                   the supervisor's dead zone w (rad) and floor of eps, the anti-peaking levels, the
                   observer's initial state (the paper's zero, or the first measurement with the arm at
                   rest), and the tracking supervisor's bound on ||x1|| (rad) and rate; when given they replace the
                   scenario's (a scenario describes the conditions)

Every number has a documented range (:data:`~exo_design.design.sections.LIMITS`), checked on load: beyond it the
certificate's arithmetic overflows or underflows (eps* falls like 1/d, so d = 1e308 would
round "almost nothing is certified" into "everything is"), and a number outside it is refused
naming the field and the range.

Poles are real numbers or a complex-conjugate pair written as [re, im] pairs
(``observer_poles = [[-3.0, 2.0], [-3.0, -2.0]]``). A shipped design is addressable by name
(``paper``). Every invalid field raises :class:`~exo_design.errors.ConfigError` naming the file and
the field.
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config import (
    check_keys,
    get_number,
    get_range,
    get_string,
    read_input,
    shipped_names,
)
from ..errors import ConfigError
from .sections import (
    _finite,
    _implementation,
    _joints,
    _limit,
    _pair,
    _positive,
    _uncertainty,
    parse_saturation,
)

__all__ = ["Design", "PROOFS", "SECTIONS", "REQUIRED_SECTIONS", "OPTIONAL_SECTIONS", "load_design", "parse_design",
           "parse_design_text", "shipped_designs", "apply_overrides", "set_fields"]

#: Each section's (required, optional) keys: what the loader accepts, and the JSON Schema's properties
#: (:mod:`exo_design.design.schema`).
SECTIONS: dict[str, tuple[set[str], set[str]]] = {
    "about": (set(), {"name", "rationale"}),
    "gains": (set(), {"controller_poles", "k1", "k2", "observer_poles", "l1", "l2"}),
    "uncertainty": ({"c", "v", "rho_min", "rho_max"}, set()),
    "lyapunov": ({"d"}, {"d_bounds"}),
    "switching": ({"eps0", "a", "mu"}, set()),
    "check": (set(), {"eps", "by"}),
    "implementation": (set(), {"sample_rate", "delay", "observer"}),
    "controller": (set(), {"dead_zone", "eps_min", "saturation", "observer_start", "track_bound", "mu_track"}),
    "arm": (set(), {"links", "tip", "locked", "joints"}),
    "premises": (set(), {"kind", "conditions", "plant", "controller", "q_min", "q_max", "qd_max", "qdd_max", "x1_max",
                         "x2_max", "e2_max", "tolerance", "friction", "initial_x1", "initial_x2", "initial_e2",
                         "torque_max", "qd_joint_max", "qdd_joint_max", "qddd_max", "rho_steps", "interaction",
                         "range_of_motion", "feasibility_wearers", "step_after", "measurement_max",
                         "initial_x1_joint"}),
    "patient": ({"body_mass"}, {"stature", "sex", "table"}),
}
#: The sections a design must have, and those it may have.
REQUIRED_SECTIONS = frozenset({"gains", "uncertainty", "lyapunov", "switching"})
OPTIONAL_SECTIONS = frozenset({"about", "check", "implementation", "controller", "arm", "premises", "patient"})
#: The proofs a certificate can rest on (``[check] by``); the first is the default.
PROOFS: tuple[str, ...] = ("lmi", "lemma1")


@dataclass(frozen=True)
class Design:
    """A parsed, checked design.

    Attributes
    ----------
    name, rationale : str
        From ``[about]`` (the file stem when absent).
    controller_poles, observer_poles : tuple of complex or None
        Per-joint poles of A_K and A_L, when given as poles.
    k, l : tuple of float or None
        (k1, k2) and (l1, l2), when given as coefficients.
    c, v : float
        Assumption 1: ||delta|| <= c (||x1|| + ||x2||) + v.
    rho_min, rho_max : float
        Assumption 2 and the fault model: rho(t) in [rho_min, rho_max], rho_min > 0.
    d : float or None
        Weight of the observer's Lyapunov function (None: optimise within ``d_bounds``).
    d_bounds : tuple of float or None
    eps0, a, mu : float
        Switching law: initial gain, growth factor of the thresholds T_i, rate of theta.
    eps : float or None
        An operating gain to certify (``[check]``).
    by : str
        The proof that decides the verdict (``[check] by``): "lmi" (default) or "lemma1".
    sample_rate, delay, observer : float, int, str or None
        ``[implementation]``: the controller's rate (Hz), its computation delay (whole samples) and
        the observer's discretisation ("exact" or "euler"); None where not declared (the
        certificate's sampled check then uses 1 kHz, one sample and "exact", and says so).
    dead_zone, eps_min : float or None
        ``[controller]``: the supervisor's dead zone w (rad, replacing 2 M varsigma eps) and the floor of
        eps (the switching never goes below it); None: the scenario's.
    saturation : tuple or None
        ``[controller] saturation``: (levels on u in rad/s^2 per joint or None, estimates held in the
        certified region); None: the scenario's.
    observer_start : str or None
        ``[controller] observer_start``: "measured" starts the observer at the first measurement (x1_hat(0) =
        q_d(0) - q(0), x2_hat(0) = qd_d(0): the arm at rest), "zero" at x_hat(0) = 0; None: the scenario's.
    track_bound : float or None
        ``[controller] track_bound``: the tracking supervisor's bound on ||x1|| (rad; theta also grows while
        ||x1|| exceeds it) and ``mu_track`` its rate; None: the scenario's supervisor.
    source : str
        The file (or "certificate", or a shipped name).
    sha256 : str
        SHA-256 of the input bytes as read.
    """

    name: str
    rationale: str
    controller_poles: tuple[complex, complex] | None
    k: tuple[float, float] | None
    observer_poles: tuple[complex, complex] | None
    l: tuple[float, float] | None
    c: float
    v: float
    rho_min: float
    rho_max: float
    d: float | None
    d_bounds: tuple[float, float] | None
    eps0: float | None  # None for a baseline law's design (its gains are its [law]'s), as a, mu and the poles
    a: float | None
    mu: float | None
    eps: float | None
    source: str
    sha256: str
    input_text: str = ""
    overrides: tuple[str, ...] = ()
    by: str = PROOFS[0]
    sample_rate: float | None = None
    delay: int | None = None
    observer: str | None = None
    dead_zone: float | None = None
    eps_min: float | None = None
    saturation: tuple[tuple[float, ...] | None, bool] | None = None
    observer_start: str | None = None
    track_bound: float | None = None
    mu_track: float | None = None
    joints: int = 5
    arm: tuple[str | None, str | None, tuple[str, ...]] | None = None  # [arm] links (resolved path), tip, locked
    premises_kind: str = "assumed"
    region: Any = None  # exo_design.design.premises.Region, for derived premises
    plant_set: Any = None  # exo_design.design.premises.PlantSet, for derived premises
    #: ``[patient]``: the wearer the controller's model is fitted to (exo_design.patient.Patient, de Leva's means),
    #: in place of the scenario's (issue 41); None: the scenario's entered wearer
    patient: Any = None
    #: ``[law]``: a baseline law (:mod:`exo_design.control`) in place of the paper's; None: the paper's law
    law: Any = None

    def canonical_sha256(self) -> str:
        """SHA-256 of the design's content (:meth:`to_dict` as canonical JSON): what the numbers depend on."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """The design in the layout of its TOML file (JSON-ready; poles as numbers or [re, im])."""

        def poles(p: tuple[complex, complex]) -> list[Any]:
            return [z.real if z.imag == 0 else [z.real, z.imag] for z in p]

        if self.law is not None:
            from .baseline_design import baseline_dict

            return baseline_dict(self)

        gains: dict[str, Any] = {}
        if self.controller_poles is not None:
            gains["controller_poles"] = poles(self.controller_poles)
        else:
            gains["k1"], gains["k2"] = self.k  # type: ignore[misc]
        if self.observer_poles is not None:
            gains["observer_poles"] = poles(self.observer_poles)
        else:
            gains["l1"], gains["l2"] = self.l  # type: ignore[misc]
        lyap: dict[str, Any] = {"d": "optimize" if self.d is None else self.d}
        if self.d_bounds is not None:
            lyap["d_bounds"] = list(self.d_bounds)
        out: dict[str, Any] = {
            "about": {"name": self.name, "rationale": self.rationale},
            "gains": gains,
            "uncertainty": {"c": self.c, "v": self.v, "rho_min": self.rho_min, "rho_max": self.rho_max},
            "lyapunov": lyap,
            "switching": {"eps0": self.eps0, "a": self.a, "mu": self.mu},
        }
        check: dict[str, Any] = {}
        if self.eps is not None:
            check["eps"] = self.eps
        if self.by != PROOFS[0]:  # the default is left out, so the canonical content does not depend on it
            check["by"] = self.by
        if check:
            out["check"] = check
        self._implementation_dict(out)
        pairs = (("dead_zone", self.dead_zone), ("eps_min", self.eps_min), ("observer_start", self.observer_start),
                 ("track_bound", self.track_bound), ("mu_track", self.mu_track))
        ctrl: dict[str, Any] = {k: v for k, v in pairs if v is not None}
        if self.saturation is not None:
            u, auto = self.saturation
            sat: dict[str, Any] = {} if u is None else {"u": list(u)}
            if auto:
                sat["estimates"] = "auto"
            ctrl["saturation"] = sat
        if ctrl:
            out["controller"] = ctrl
        return self._shared_dict(out)

    def _implementation_dict(self, out: dict[str, Any]) -> None:
        impl = {k: v for k, v in (("sample_rate", self.sample_rate), ("delay", self.delay),
                                  ("observer", self.observer)) if v is not None}  # fmt: skip
        if impl:
            out["implementation"] = impl

    def _shared_dict(self, out: dict[str, Any]) -> dict[str, Any]:
        """``out`` with the sections of every design, whatever its law: [arm], [premises], [patient]."""
        if self.joints != 5:  # left out for the paper's five, so that their canonical content is unchanged
            out["arm"] = {"joints": self.joints}
        if self.premises_kind != "assumed":  # left out for assumed premises (the default), likewise
            from .premises import premises_dict

            out["premises"] = premises_dict(self.region, self.plant_set)
        if self.patient is not None:  # left out without one, likewise
            p = self.patient
            out["patient"] = {"body_mass": p.body_mass, "stature": p.stature, "sex": p.sex, "table": p.table}
        return out


def shipped_designs() -> tuple[str, ...]:
    """Names of the designs shipped in ``exo_design/data/designs``."""
    return shipped_names("designs")


def _shared_fields(doc: Mapping[str, Any], source: str, joints: int, rho: tuple[float, float]) -> dict[str, Any]:
    """The fields of every design, whatever its law: [about], [premises] (for the joints and rho's interval) and
    [patient]."""
    from .premises import parse_premises

    premises_kind, region, plant_set = parse_premises(doc.get("premises"), source=source, n=joints, rho=rho)
    patient = None
    if "patient" in doc:
        from ..patient import parse_patient

        patient = parse_patient(doc["patient"], file=source, where="patient")
    about = doc.get("about", {})
    return {"name": get_string(about, "name", file=source, where="about", default=Path(source).stem),
            "rationale": get_string(about, "rationale", file=source, where="about"), "premises_kind": premises_kind,
            "region": region, "plant_set": plant_set, "patient": patient}


def parse_design(doc: Mapping[str, Any], *, source: str, sha256: str = "", input_text: str = "",
                 overrides: tuple[str, ...] = ()) -> Design:  # fmt: skip
    """Check a parsed design document and return the :class:`Design`.

    Raises
    ------
    ConfigError
        Naming ``source`` and the field, for every invalid or missing entry.
    """
    law = doc.get("law")
    if law is not None and not (isinstance(law, Mapping) and law.get("name") == "paper" and len(law) == 1):
        from .baseline_design import parse_baseline_design

        return parse_baseline_design(doc, source=source, sha256=sha256, input_text=input_text, overrides=overrides)
    check_keys(doc, file=source, where="", required=REQUIRED_SECTIONS, optional=OPTIONAL_SECTIONS | {"law"})
    for section, (req, opt) in SECTIONS.items():
        if section in doc:
            check_keys(doc[section], file=source, where=section, required=req, optional=opt)
    g = doc["gains"]
    cpoles, k = _pair(g, ("k1", "k2"), "controller_poles", file=source)
    opoles, l_ = _pair(g, ("l1", "l2"), "observer_poles", file=source)
    c, v, rho_min, rho_max = _uncertainty(doc["uncertainty"], source)
    ly = doc["lyapunov"]
    d_raw = ly["d"]
    d_bounds = None
    if "d_bounds" in ly:
        b = ly["d_bounds"]
        if not (isinstance(b, list) and len(b) == 2):
            raise ConfigError(f"expected [lo, hi], found {b!r}", file=source, key="lyapunov.d_bounds")
        lo, hi = (_finite(x, file=source, key="lyapunov.d_bounds", what="bound") for x in b)
        if not (0 < lo < hi):
            raise ConfigError(f"expected 0 < lo < hi, found [{lo!r}, {hi!r}]", file=source, key="lyapunov.d_bounds")
        for x in (lo, hi):
            _limit(x, "lyapunov.d", file=source, key="lyapunov.d_bounds", what="bound")
        d_bounds = (lo, hi)
    if isinstance(d_raw, str):
        if d_raw != "optimize":
            raise ConfigError(f'expected a number > 0 or "optimize", found {d_raw!r}', file=source, key="lyapunov.d")
        if d_bounds is None:
            raise ConfigError('d = "optimize" needs d_bounds = [lo, hi]', file=source, key="lyapunov.d_bounds")
        d = None
    else:
        d = _positive(ly, "d", "lyapunov", source)
    sw = doc["switching"]
    eps0 = _positive(sw, "eps0", "switching", source)
    a = get_number(sw, "a", file=source, where="switching")
    if a <= 1:
        raise ConfigError(f"expected a > 1, found {a!r}", file=source, key="switching.a")
    _limit(a, "switching.a", file=source, key="switching.a")
    mu = _positive(sw, "mu", "switching", source)
    eps = _positive(doc["check"], "eps", "check", source) if "check" in doc and "eps" in doc["check"] else None
    by = get_string(doc.get("check", {}), "by", file=source, where="check", default=PROOFS[0])
    if by not in PROOFS:
        raise ConfigError(f"expected one of {', '.join(repr(p) for p in PROOFS)}, found {by!r}", file=source,
                          key="check.by")  # fmt: skip
    rate, delay, observer = _implementation(doc.get("implementation", {}), source)
    ct = doc.get("controller", {})
    dead_zone = (get_range(ct, "dead_zone", file=source, where="controller", low=0.0, high=1e9, unit="rad")
                 if "dead_zone" in ct else None)  # fmt: skip
    eps_min = (get_range(ct, "eps_min", file=source, where="controller", low=1e-9, high=1e3)
               if "eps_min" in ct else None)  # fmt: skip
    track_bound = (get_range(ct, "track_bound", file=source, where="controller", low=0.0, high=1e9, low_open=True,
                             unit="rad") if "track_bound" in ct else None)  # fmt: skip
    mu_track = (get_range(ct, "mu_track", file=source, where="controller", low=0.0, high=1e9, low_open=True)
                if "mu_track" in ct else None)  # fmt: skip
    observer_start = get_string(ct, "observer_start", file=source, where="controller", default="") or None
    if observer_start not in (None, "zero", "measured"):
        raise ConfigError(f"expected 'zero' or 'measured', found {observer_start!r}", file=source,
                          key="controller.observer_start")  # fmt: skip
    joints, arm = _joints(doc.get("arm", {}), source)
    saturation = None
    if "saturation" in ct:
        saturation = parse_saturation(ct["saturation"], source, n=joints)
    return Design(
        **_shared_fields(doc, source, joints, (rho_min, rho_max)),
        controller_poles=cpoles, k=k, observer_poles=opoles, l=l_,  # type: ignore[arg-type]
        c=c, v=v, rho_min=rho_min, rho_max=rho_max, d=d, d_bounds=d_bounds, eps0=eps0, a=a, mu=mu, eps=eps,
        by=by, sample_rate=rate, delay=delay, observer=observer, dead_zone=dead_zone, eps_min=eps_min,
        saturation=saturation, observer_start=observer_start, track_bound=track_bound, mu_track=mu_track,
        joints=joints, arm=arm, source=source,
        sha256=sha256,
        input_text=input_text, overrides=tuple(overrides),
    )  # fmt: skip


_GAIN_PARTNERS = {"controller_poles": ("k1", "k2"), "k1": ("controller_poles",), "k2": ("controller_poles",),
                  "observer_poles": ("l1", "l2"), "l1": ("observer_poles",), "l2": ("observer_poles",)}  # fmt: skip


def set_fields(
    doc: Mapping[str, Any],
    overrides: Iterable[str],
    *,
    source: str,
    sections: Iterable[str],
    top_level: bool = False,
    partners: Mapping[str, tuple[str, ...]] | None = None,
) -> dict[str, Any]:
    """Apply ``section.key=value`` overrides to a parsed TOML document (a copy is returned).

    Values are read as TOML values (``[1, 2]``, ``true``, ``"text"``); a bare word that is not
    valid TOML is taken as text. ``sections`` are the tables that may be set; with ``top_level``
    a plain ``key=value`` sets a top-level key. ``partners`` lists keys that replace others of
    the same table (``controller_poles`` replaces ``k1``, ``k2``). Nothing is evaluated.
    """
    out = copy.deepcopy(dict(doc))  # TOML data (dates and times included) copies as is
    allowed = set(sections)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"expected section.key=value, found {item!r}", file=source, key="--set")
        path, text = item.split("=", 1)
        parts = path.strip().split(".")
        if not all(parts) or len(parts) > 2 or (len(parts) == 1 and not top_level):
            raise ConfigError(f"expected section.key=value, found {item!r}", file=source, key="--set")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        if len(parts) == 1:
            out[parts[0]] = value
            continue
        section, key = parts
        if section not in allowed:
            raise ConfigError(f"unknown section {section!r} (expected one of: {', '.join(sorted(allowed))})",
                              file=source, key=f"--set {path}")  # fmt: skip
        table = out.setdefault(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{section} is not a table", file=source, key=f"--set {path}")
        for p in (partners or {}).get(key, ()):
            table.pop(p, None)
        table[key] = value
    return out


def apply_overrides(doc: Mapping[str, Any], overrides: Iterable[str], *, source: str) -> dict[str, Any]:
    """:func:`set_fields` for design files (the sections of the design layout; a baseline law's design also its
    ``[law]``, ``law.kp=[...]``)."""
    sections = {*SECTIONS, "law"} if "law" in doc else SECTIONS
    return set_fields(doc, overrides, source=source, sections=sections, partners=_GAIN_PARTNERS)


def load_design(design: str | Path, overrides: Iterable[str] = ()) -> Design:
    """Load a design file, or a shipped design by name, with optional ``section.key=value`` overrides.

    Raises
    ------
    ConfigError
        For a missing file or unknown name (listing the shipped ones), malformed TOML, or any
        invalid field (naming the file and the field).
    """
    doc, raw, source, _ = read_input(design, "designs", "design")
    overrides = tuple(overrides)
    doc = apply_overrides(doc, overrides, source=source)
    return parse_design(doc, source=source, sha256=hashlib.sha256(raw).hexdigest(),
                        input_text=raw.decode("utf-8"), overrides=overrides)  # fmt: skip


def parse_design_text(text: str, overrides: Iterable[str] = (), *, source: str) -> Design:
    """A design from the text of its TOML file and the ``--set`` overrides that were applied to it.

    ``verify`` uses it to rebuild the design a certificate embeds from the input it records.
    """
    from ..config import parse_toml

    overrides = tuple(overrides)
    doc = apply_overrides(parse_toml(text, source), overrides, source=source)
    return parse_design(doc, source=source, sha256=hashlib.sha256(text.encode("utf-8")).hexdigest(),
                        input_text=text, overrides=overrides)  # fmt: skip
