"""Link tables: a serial arm in modified Denavit-Hartenberg form (Craig's convention), from TOML.

Link frame i is reached from frame i-1 by RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i)
TransZ(d_i); a revolute joint adds q_i to theta_i, a prismatic one adds q_i to d_i, a locked
joint holds q_i = 0. The shipped table (``exo_design/data/links_akb.toml``) is the PUMA 560 of
Armstrong, Khatib & Burdick (1986) with joint 6 locked. Numbers are kept exactly as written
(as decimal fractions), so that a derivation from them is exact.

Table layout (every [[link]] field required unless marked optional)::

    schema = "exo_design.links/1"        # optional
    name = "..."                         # optional
    gravity = [gx, gy, gz]               # m/s^2 in frame 0
    locked = [6]                         # optional: joint numbers held at q = 0
    [[link]]
    joint = "revolute"                   # or "prismatic"
    alpha_deg = -90.0                    # alpha_{i-1}, degrees
    a = 0.0                              # a_{i-1}, m
    d = 0.2435                           # d_i, m
    theta_deg = 0.0                      # optional joint-angle offset, degrees
    mass = 17.4                          # kg, > 0
    com = [x, y, z]                      # centre of mass in frame i, m
    inertia = [Ixx, Iyy, Izz]            # about the centre of mass, kg m^2 (or 6 tensor entries
                                         # [Ixx, Iyy, Izz, Ixy, Iyz, Ixz])
    motor_inertia = 409e-6               # rotor inertia Jm, kg m^2 (>= 0)
    gear_ratio = 107.815                 # reflected inertia Jm G^2 on the joint
    range_deg = [-45.0, 225.0]           # revolute joint range, degrees (prismatic: range, m)
    note = "..."                         # optional
    inertia_waiver = "..."               # optional: why measured principal moments that violate
                                         # the triangle inequality are accepted (the check is
                                         # waived for this row only, and the audit reports it)
    [[wearer]]                           # optional: where a wearer's segments are strapped
    segment = "upper_arm"                # upper_arm, forearm or hand (exo_design.patient)
    link = 2                             # the row (1-based, locked rows count) that carries it
    proximal = [0.0, 0.0, 0.0]           # the segment's proximal joint centre in that link's frame, m
    along = [1.0, 0.0, 0.0]              # its long axis, proximal to distal, in that frame
    flexion = [0.0, 0.0, 1.0]            # the axis of the table's sagittal radius (flexion-extension),
                                         # perpendicular to `along`
    [[wearer_joint]]                     # optional: which of the wearer's motions a joint is
    link = 2                             # the row of a moving joint
    positive = "shoulder_flexion"        # the motion of increasing q (a name of the ranges' table)
    negative = "shoulder_extension"      # of decreasing q ("" : the table gives none; the arm's limit holds)
    zero = 0.0                           # rad: the q of the anatomical zero position
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..config import check_keys, get_number, get_string, read_data_toml, read_toml
from ..errors import ConfigError

__all__ = ["Link", "LinkTable", "Cuff", "WearerJoint", "load_links", "exact", "wearer_lines", "LINKS_FILE"]

LINKS_FILE = "links_akb.toml"

_TOP_REQUIRED = frozenset({"gravity", "link"})
_TOP_OPTIONAL = frozenset({"schema", "name", "locked", "provenance", "wearer", "wearer_joint"})
_CUFF_KEYS = frozenset({"segment", "link", "proximal", "along", "flexion"})
_LINK_REQUIRED = frozenset({"joint", "alpha_deg", "a", "d", "mass", "com", "inertia", "motor_inertia", "gear_ratio"})
_LINK_OPTIONAL = frozenset({"theta_deg", "range_deg", "range", "note", "inertia_waiver"})
_JOINTS = ("revolute", "prismatic")


@dataclass(frozen=True)
class Link:
    """One row of a link table (SI units, angles in degrees as written).

    Numbers are kept as :class:`fractions.Fraction` of their decimal text, so that derivations
    are exact; :meth:`LinkTable.numeric` gives floats.
    """

    joint: str
    alpha_deg: Fraction
    a: Fraction
    d: Fraction
    theta_deg: Fraction
    mass: Fraction
    com: tuple[Fraction, Fraction, Fraction]
    inertia: tuple[Fraction, ...]  # Ixx, Iyy, Izz, Ixy, Iyz, Ixz (tensor entries)
    motor_inertia: Fraction
    gear_ratio: Fraction
    range: tuple[float, float]  # rad (revolute) or m (prismatic)
    note: str = ""
    inertia_waiver: str = ""
    triangle_violation: float = 0.0  # largest - (sum of the two smaller) principal moments, if > 0

    def inertia_tensor(self) -> np.ndarray:
        """The 3 x 3 inertia tensor about the centre of mass (kg m^2), floats."""
        ixx, iyy, izz, ixy, iyz, ixz = (float(v) for v in self.inertia)
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass(frozen=True)
class Cuff:
    """Where a wearer's segment is strapped to the arm (``[[wearer]]``; :mod:`exo_design.patient`).

    ``link`` is the row (1-based; a locked row counts) whose frame holds ``proximal`` (the segment's proximal
    joint centre, m), ``along`` (its long axis, proximal to distal) and ``flexion`` (the axis of the table's
    sagittal radius of gyration); the two axes are unit vectors, perpendicular.
    """

    segment: str
    link: int
    proximal: tuple[Fraction, Fraction, Fraction]
    along: tuple[Fraction, Fraction, Fraction]
    flexion: tuple[Fraction, Fraction, Fraction]

    def describe(self) -> str:
        """One line: the segment, its link and its placement."""
        def v(x: tuple) -> str:
            return "(" + ", ".join(f"{float(c):g}" for c in x) + ")"

        return (f"{self.segment.replace('_', ' ')} on link {self.link}: proximal joint centre at {v(self.proximal)} "
                f"m, along {v(self.along)}, flexion axis {v(self.flexion)}")


@dataclass(frozen=True)
class WearerJoint:
    """Which of the wearer's motions a moving joint is (``[[wearer_joint]]``; :mod:`exo_design.patient.ranges`):
    increasing q is ``positive``, decreasing q ``negative`` (motion names of a ranges table; "" for none), and
    the anatomical zero lies at q = ``zero`` (rad)."""

    link: int
    positive: str
    negative: str
    zero: float


@dataclass(frozen=True)
class LinkTable:
    """A serial arm: its links in order, gravity, and which joints are locked.

    Attributes
    ----------
    links : tuple of Link
        Rows in chain order (link 1 first).
    gravity : tuple of Fraction
        Gravitational acceleration in frame 0 (m/s^2).
    locked : tuple of int
        1-based numbers of the joints held at q = 0.
    name, source : str
        A label, and the file read.
    """

    links: tuple[Link, ...]
    gravity: tuple[Fraction, Fraction, Fraction]
    locked: tuple[int, ...]
    name: str
    source: str
    wearer: tuple[Cuff, ...] = ()
    wearer_joints: tuple[WearerJoint, ...] = ()

    @property
    def moving(self) -> tuple[int, ...]:
        """0-based indices of the links whose joints move: model joint k is ``links[moving[k]]``."""
        return tuple(i for i in range(len(self.links)) if i + 1 not in self.locked)

    @property
    def n_joints(self) -> int:
        """Number of moving joints (the model's dimension)."""
        return len(self.moving)

    def findings(self) -> list[str]:
        """Facts about the data a reviewer should know (waived inertia checks)."""
        out = []
        for i, ln in enumerate(self.links, 1):
            if ln.triangle_violation > 0:
                ixx, iyy, izz = (float(v) for v in ln.inertia[:3])
                out.append(
                    f"link {i}: principal moments ({ixx:g}, {iyy:g}, {izz:g}) kg m^2 violate the triangle "
                    f"inequality by {ln.triangle_violation:.4g} kg m^2; accepted: {ln.inertia_waiver}"
                )
        return out

    def wearer_lines(self) -> list[str]:
        """Where a wearer's segments are strapped (the ``[[wearer]]`` rows), one line, or none."""
        return wearer_lines(self.wearer)

    def fingerprint(self) -> str:
        """SHA-256 of every number and choice in the table (the derivation's cache key)."""
        rows = []
        for ln in self.links:
            numbers = (ln.alpha_deg, ln.a, ln.d, ln.theta_deg, ln.mass, *ln.com, *ln.inertia, ln.motor_inertia,
                       ln.gear_ratio)  # fmt: skip
            rows.append([ln.joint, *map(str, numbers)])
        doc = {"links": rows, "gravity": [str(g) for g in self.gravity], "locked": list(self.locked)}
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def wearer_lines(cuffs: tuple[Cuff, ...]) -> list[str]:
    """One line on where a wearer's segments are strapped (none without cuffs)."""
    return ["wearer: " + "; ".join(c.describe() for c in cuffs)] if cuffs else []


def exact(value: float | Fraction) -> Fraction:
    """A number as an exact fraction of its shortest decimal text (0.4318 -> 2159/5000)."""
    if isinstance(value, Fraction):
        return value
    return Fraction(repr(float(value))) if not float(value).is_integer() else Fraction(int(value))


def _numbers(table: dict[str, Any], key: str, count: tuple[int, ...], *, file: str, where: str) -> list[float]:
    dotted = f"{where}.{key}" if where else key
    if key not in table:
        raise ConfigError("missing", file=file, key=dotted)
    value = table[key]
    if not isinstance(value, list) or len(value) not in count:
        sizes = " or ".join(str(c) for c in count)
        raise ConfigError(f"expected a list of {sizes} numbers, found {value!r}", file=file, key=dotted)
    out = []
    for k, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise ConfigError(f"expected finite numbers, found {v!r} at position {k + 1}", file=file, key=dotted)
        out.append(float(v))
    return out


def _check_inertia(inertia: list[float], *, file: str, key: str, waived: bool) -> float:
    """Check positive semi-definiteness and the triangle inequality; return the violation (>= 0)."""
    ixx, iyy, izz, ixy, iyz, ixz = inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    ev = np.linalg.eigvalsh(tensor)
    scale = max(1e-300, float(np.abs(ev).max()))
    tol = 1e-9 * scale
    if ev[0] < -tol:
        raise ConfigError(
            f"inertia tensor is not positive semi-definite (eigenvalues {ev.tolist()})", file=file, key=key
        )
    a, b, c = ev
    violation = float(c - (a + b))
    if violation > tol and not waived:
        raise ConfigError(
            f"principal moments {ev.tolist()} violate the triangle inequality "
            f"(the two smaller must sum to at least the largest; add inertia_waiver = \"reason\" "
            f"to accept measured values)",
            file=file,
            key=key,
        )
    return max(0.0, violation) if violation > tol else 0.0


def _read_link(row: Any, i: int, file: str) -> Link:
    where = f"link[{i}]"
    check_keys(row, file=file, where=where, required=_LINK_REQUIRED, optional=_LINK_OPTIONAL)
    joint = get_string(row, "joint", file=file, where=where)
    if joint not in _JOINTS:
        raise ConfigError(f"expected one of {', '.join(_JOINTS)}, found {joint!r}", file=file, key=f"{where}.joint")
    num = {k: get_number(row, k, file=file, where=where) for k in ("alpha_deg", "a", "d", "mass", "motor_inertia",
                                                                      "gear_ratio")}  # fmt: skip
    num["theta_deg"] = get_number(row, "theta_deg", file=file, where=where) if "theta_deg" in row else 0.0
    if num["mass"] <= 0:
        raise ConfigError(f"expected a positive mass (kg), found {num['mass']!r}", file=file, key=f"{where}.mass")
    if num["motor_inertia"] < 0:
        raise ConfigError(f"expected a motor inertia >= 0 (kg m^2), found {num['motor_inertia']!r}", file=file,
                          key=f"{where}.motor_inertia")  # fmt: skip
    com = _numbers(row, "com", (3,), file=file, where=where)
    inertia = _numbers(row, "inertia", (3, 6), file=file, where=where)
    if len(inertia) == 3:
        inertia += [0.0, 0.0, 0.0]
    waiver = get_string(row, "inertia_waiver", file=file, where=where)
    violation = _check_inertia(inertia, file=file, key=f"{where}.inertia", waived=bool(waiver.strip()))
    range_key = "range_deg" if joint == "revolute" else "range"
    wrong = "range" if joint == "revolute" else "range_deg"
    if wrong in row:
        raise ConfigError(f"a {joint} joint takes {range_key}, not {wrong}", file=file, key=f"{where}.{wrong}")
    lo, hi = _numbers(row, range_key, (2,), file=file, where=where)
    if not lo < hi:
        raise ConfigError(f"expected [low, high] with low < high, found [{lo}, {hi}]", file=file,
                          key=f"{where}.{range_key}")  # fmt: skip
    scale = math.pi / 180 if joint == "revolute" else 1.0
    return Link(
        joint=joint,
        alpha_deg=exact(num["alpha_deg"]),
        a=exact(num["a"]),
        d=exact(num["d"]),
        theta_deg=exact(num["theta_deg"]),
        mass=exact(num["mass"]),
        com=tuple(exact(v) for v in com),  # type: ignore[arg-type]
        inertia=tuple(exact(v) for v in inertia),
        motor_inertia=exact(num["motor_inertia"]),
        gear_ratio=exact(num["gear_ratio"]),
        range=(lo * scale, hi * scale),
        note=get_string(row, "note", file=file, where=where),
        inertia_waiver=waiver,
        triangle_violation=violation,
    )


def _unit(row: Any, key: str, *, file: str, where: str) -> tuple[Fraction, Fraction, Fraction]:
    v = np.array(_numbers(row, key, (3,), file=file, where=where))
    norm = float(np.linalg.norm(v))
    if not 1e-9 < norm < 1e9:
        raise ConfigError(f"expected a non-zero direction, found {v.tolist()}", file=file, key=f"{where}.{key}")
    return tuple(exact(x) for x in v / norm)  # type: ignore[return-value]


def _read_cuffs(rows: Any, n_links: int, file: str) -> tuple[Cuff, ...]:
    from ..patient.anthropometry import SEGMENTS

    if not isinstance(rows, list):
        raise ConfigError("expected [[wearer]] tables", file=file, key="wearer")
    out: list[Cuff] = []
    for i, row in enumerate(rows, 1):
        where = f"wearer[{i}]"
        check_keys(row, file=file, where=where, required=_CUFF_KEYS)
        seg = get_string(row, "segment", file=file, where=where)
        if seg not in SEGMENTS:
            raise ConfigError(f"expected one of {', '.join(SEGMENTS)}, found {seg!r}", file=file,
                              key=f"{where}.segment")  # fmt: skip
        if any(c.segment == seg for c in out):
            raise ConfigError(f"segment {seg!r} is strapped twice", file=file, key=f"{where}.segment")
        link = row["link"]
        if isinstance(link, bool) or not isinstance(link, int) or not 1 <= link <= n_links:
            raise ConfigError(f"link {link!r} does not exist (the table has links 1 to {n_links})", file=file,
                              key=f"{where}.link")  # fmt: skip
        proximal = tuple(exact(x) for x in _numbers(row, "proximal", (3,), file=file, where=where))
        if max(abs(float(x)) for x in proximal) > 10.0:
            raise ConfigError(f"expected a joint centre within 10 m of the link's frame, found "
                              f"{[float(x) for x in proximal]}", file=file, key=f"{where}.proximal")  # fmt: skip
        along, flexion = (_unit(row, k, file=file, where=where) for k in ("along", "flexion"))
        if abs(sum(float(a) * float(b) for a, b in zip(along, flexion, strict=True))) > 1e-9:
            raise ConfigError("expected a flexion axis perpendicular to the segment's long axis (along)", file=file,
                              key=f"{where}.flexion")  # fmt: skip
        out.append(Cuff(segment=seg, link=link, proximal=proximal, along=along, flexion=flexion))  # type: ignore[arg-type]
    return tuple(out)


def _read_wearer_joints(rows: Any, links: tuple[Link, ...], locked: tuple[int, ...],
                        file: str) -> tuple[WearerJoint, ...]:  # fmt: skip
    if not isinstance(rows, list):
        raise ConfigError("expected [[wearer_joint]] tables", file=file, key="wearer_joint")
    out: list[WearerJoint] = []
    for i, row in enumerate(rows, 1):
        where = f"wearer_joint[{i}]"
        check_keys(row, file=file, where=where, required=frozenset({"link", "positive", "zero"}),
                   optional=frozenset({"negative"}))  # fmt: skip
        link = row["link"]
        if isinstance(link, bool) or not isinstance(link, int) or not 1 <= link <= len(links) or link in locked:
            raise ConfigError(f"expected the row of a moving joint (1 to {len(links)}, not locked), found {link!r}",
                              file=file, key=f"{where}.link")  # fmt: skip
        if any(m.link == link for m in out):
            raise ConfigError(f"joint {link} is given twice", file=file, key=f"{where}.link")
        zero = get_number(row, "zero", file=file, where=where)
        if abs(zero) > 100.0:
            raise ConfigError(f"expected |zero| <= 100 rad, found {zero!r}", file=file, key=f"{where}.zero")
        out.append(WearerJoint(link=link, positive=get_string(row, "positive", file=file, where=where),
                               negative=get_string(row, "negative", file=file, where=where), zero=zero))  # fmt: skip
    return tuple(out)


def load_links(path: str | Path | None = None) -> LinkTable:
    """Read and check a link table.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        A TOML link table (layout in the module docstring). Default: the shipped AKB PUMA 560
        table with joint 6 locked.

    Returns
    -------
    LinkTable

    Raises
    ------
    ConfigError
        Naming the file, the row (``link[i]``, 1-based) and the field, for a missing or unknown
        field, a non-positive mass, an inertia that is not positive semi-definite or violates the
        triangle inequality, a bad range, or a locked joint that does not exist.
    """
    if path is None:
        if _SHIPPED:  # the package's own table: read and checked once per process (a LinkTable is immutable)
            return _SHIPPED[0]
        table = _load_links(None)
        _SHIPPED.append(table)
        return table
    return _load_links(path)


_SHIPPED: list[LinkTable] = []


def _load_links(path: str | Path | None) -> LinkTable:
    if path is None:
        doc, source = read_data_toml(LINKS_FILE)
    else:
        source = str(path)
        doc = read_toml(path, what="link table TOML file (or a .urdf robot description)")
    check_keys(doc, file=source, where="", required=_TOP_REQUIRED, optional=_TOP_OPTIONAL)
    rows = doc["link"]
    if not isinstance(rows, list) or not rows:
        raise ConfigError("expected one or more [[link]] tables", file=source, key="link")
    links = tuple(_read_link(row, i + 1, source) for i, row in enumerate(rows))
    gravity = _numbers(doc, "gravity", (3,), file=source, where="")
    locked_raw = doc.get("locked", [])
    if not isinstance(locked_raw, list):
        raise ConfigError(f"expected a list of joint numbers, found {locked_raw!r}", file=source, key="locked")
    locked: list[int] = []
    for v in locked_raw:
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(f"expected joint numbers (integers), found {v!r}", file=source, key="locked")
        if not 1 <= v <= len(links):
            raise ConfigError(f"joint {v} does not exist (the table has joints 1 to {len(links)})", file=source,
                              key="locked")  # fmt: skip
        if v in locked:
            raise ConfigError(f"joint {v} is listed twice", file=source, key="locked")
        locked.append(v)
    if len(locked) == len(links):
        raise ConfigError("every joint is locked: nothing moves", file=source, key="locked")
    return LinkTable(
        links=links,
        gravity=tuple(exact(g) for g in gravity),  # type: ignore[arg-type]
        locked=tuple(sorted(locked)),
        name=get_string(doc, "name", file=source, where="", default=Path(source).stem),
        source=source,
        wearer=_read_cuffs(doc["wearer"], len(links), source) if "wearer" in doc else (),
        wearer_joints=(_read_wearer_joints(doc["wearer_joint"], links, tuple(sorted(locked)), source)
                       if "wearer_joint" in doc else ()),
    )
