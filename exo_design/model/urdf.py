"""URDF in and out: a serial arm from a robot description, and a link table written as one.

Reading (:func:`read_urdf`)
    The XML is parsed by lxml with entities, DTDs and the network switched off, so that a
    malformed file is reported with its line and column. Each ``<link>`` and ``<joint>`` is then
    read by ``urdf_parser_py``, the Python URDF parser of the ROS project, which knows the format's
    elements, attributes and defaults (an absent ``<axis>`` is x, an absent ``<origin>`` the
    identity). We chose it over Pinocchio's own builder because Pinocchio is the independent check
    of the derivation in the test suite: a parser shared by both sides would hide a misreading
    from the comparison, and Pinocchio would become a run-time dependency of some 400 MB. It is
    small (lxml and PyYAML), and leaves the checks below to us, where they name the element.

    The chain runs from the root link (the one no joint moves) to the ``tip`` link, which may be
    omitted when the tree does not branch (a link of no mass and no inertia on a fixed joint, a sensor's frame, is
    not a branch). Joints: revolute, continuous (a revolute without limits), prismatic and fixed; a
    joint named in ``locked`` is held at q = 0 (``name=value``: at that value); ``mimic`` on the
    chain is refused. Each moving joint's child link needs an ``<inertial>`` whose inertia is positive
    definite; its origin (xyz, rpy) places the centre of mass and turns the tensor into the link's
    frame. A fixed joint's ``<axis>`` is ignored (the URDF standard's rule; ``0 0 0`` is fine there), a
    moving joint's must be non-zero; floating and planar joints are refused.

    Bodies off the chain are kept as rigid attachments of the chain link they hang from: children on
    fixed joints, and moving joints off the chain held at 0 (or at the value ``locked`` gives them,
    ``name=value``). Their mass, centre of mass and inertia are composed into that link exactly
    (:func:`~exo_design.model.chain.compose_bodies`, the parallel-axis theorem), and one note line lists them;
    frames (links of no mass and no inertia: a sensor's, a tool point) and links fixed to the base, which do not move,
    are listed too. A body with an inertia but no mass has dynamics and is lumped like any other, as Pinocchio does;
    every body's inertia is checked (positive semidefinite; a moving link's own, definite). This is
    Pinocchio's ``buildReducedModel`` with those joints locked, which the tests compare against.

    Two elements of the namespace ``urn:exo-design:urdf`` carry what URDF has no element for, and
    other tools skip: ``<exo:gravity xyz="0 0 -9.81"/>`` under ``<robot>`` (m/s^2 in the root
    link's frame; this is the default) and ``<exo:actuator rotor_inertia="..." gear_ratio="..."/>``
    in a ``<joint>``, whose reflected inertia Jm G^2 is added to that joint's diagonal of M.

Writing (:func:`write_urdf`)
    A link table's rows become joints ``joint1..`` between links ``base``, ``link1``, ...; a locked
    joint is written as fixed; numbers are written as their shortest decimal text, and the angles of
    the fixed rotations in radians (a multiple of 90 degrees as the double nearest it, which
    :func:`read_urdf` takes as exact again).

Every problem raises :class:`~exo_design.errors.ConfigError` naming the file and the element,
as ``joint 'elbow' (line 12)``.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..io import atomic_write_text, read_input_file
from .chain import IDENTITY, Body, Chain, chain_of, compose_bodies, exact, matmul, matvec, rpy_matrix, tidy
from .links import LinkTable

__all__ = ["read_urdf", "write_urdf", "urdf_text", "EXO_NS", "JOINT_TYPES"]

EXO_NS = "urn:exo-design:urdf"
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
DEFAULT_GRAVITY = (Fraction(0), Fraction(0), Fraction(-981, 100))
MAX_BODIES = 64  # moving joints in one chain (the derivation grows with the chain)
_TOLERATED = ("Unknown tag", "Unknown attribute")  # the URDF parser's notes on extensions (gazebo, ...)


class _Notes:
    """Collects what urdf_parser_py reports through its on_error hook, instead of stderr."""

    def __init__(self) -> None:
        self.messages: list[str] = []

    @contextlib.contextmanager
    def installed(self) -> Iterator[None]:
        from urdf_parser_py import xml_reflection as xmlr
        from urdf_parser_py.xml_reflection import core

        saved = (core.on_error, xmlr.on_error)
        core.on_error = xmlr.on_error = self.messages.append
        try:
            yield
        finally:
            core.on_error, xmlr.on_error = saved


def _where(el: Any) -> str:
    tag = el.tag if isinstance(el.tag, str) else "element"
    if tag.startswith(f"{{{EXO_NS}}}"):
        tag = "exo:" + tag.split("}", 1)[1]
    name = el.get("name")
    return f"{tag} {name!r} (line {el.sourceline})" if name else f"{tag} (line {el.sourceline})"


def _parse_xml(text: bytes, file: str) -> Any:
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False,
                             remove_comments=True, remove_pis=True)  # fmt: skip
    try:
        root = etree.fromstring(text, parser=parser)
    except etree.XMLSyntaxError as exc:
        line = exc.lineno if exc.lineno is not None else "?"
        msg = str(exc.msg).split(", line ")[0] if exc.msg else "not well-formed"
        raise ConfigError(f"malformed XML: {msg}", file=file, key=f"line {line}") from None
    if root.tag != "robot":
        raise ConfigError(f"expected a <robot> root element, found <{root.tag}>", file=file,
                          key=f"line {root.sourceline}")  # fmt: skip
    return root


def _read_element(cls: Any, el: Any, file: str) -> Any:
    """One <link> or <joint> through urdf_parser_py, its failures named by element."""
    from lxml import etree
    from urdf_parser_py.xml_reflection import core

    # The parser does not know our namespace: hand it a copy without the extension elements.
    copy = etree.fromstring(etree.tostring(el))
    for ext in copy.iter(f"{{{EXO_NS}}}*"):
        ext.getparent().remove(ext)
    notes = _Notes()
    try:
        with notes.installed():
            obj = cls.from_xml(copy, core.Path(el.tag, tree=etree.ElementTree(copy)))
    except Exception as exc:  # urdf_parser_py raises bare Exceptions, TypeErrors and ParseErrors
        detail = str(getattr(exc, "e", exc)).strip().splitlines()[-1] or type(exc).__name__
        if "NoneType" in detail or "not set" in detail:
            detail = f"a required attribute or element is missing ({detail})"
        raise ConfigError(f"cannot be read: {detail}", file=file, key=_where(el)) from None
    for m in notes.messages:
        if not m.startswith(_TOLERATED):
            raise ConfigError(f"cannot be read: {m}", file=file, key=_where(el))
    return obj


def _finite(values: Any, what: str, *, file: str, el: Any, count: int = 3) -> list[float]:
    out = [float(v) for v in values] if values is not None else []
    if len(out) != count or not all(math.isfinite(v) for v in out):
        raise ConfigError(f"expected {count} finite numbers for {what}, found {values!r}", file=file, key=_where(el))
    return out


def _pose(origin: Any, *, file: str, el: Any) -> tuple[tuple[Fraction, ...], tuple[tuple[Fraction, ...], ...]]:
    """(xyz, R) of an <origin>; the identity when there is none."""
    if origin is None:
        return (Fraction(0),) * 3, rpy_matrix((0.0, 0.0, 0.0))
    xyz = _finite(origin.xyz if origin.xyz is not None else [0, 0, 0], "origin xyz", file=file, el=el)
    rpy = _finite(origin.rpy if origin.rpy is not None else [0, 0, 0], "origin rpy", file=file, el=el)
    for v in (*xyz, *rpy):
        if abs(v) > 1e6:
            raise ConfigError(f"expected |origin| <= 1e6 (m, rad), found {v!r}", file=file, key=_where(el))
    return tuple(exact(v) for v in xyz), rpy_matrix(tuple(rpy))  # type: ignore[arg-type]


def _axis(axis: Any, *, file: str, el: Any) -> tuple[Fraction, Fraction, Fraction]:
    a = _finite(axis if axis is not None else [1.0, 0.0, 0.0], "axis xyz", file=file, el=el)
    ex = [exact(v) for v in a]
    norm2 = sum(x * x for x in ex)
    if norm2 == 1:
        return tuple(ex)  # type: ignore[return-value]
    norm = math.sqrt(sum(v * v for v in a))
    if not norm > 1e-12 or not math.isfinite(norm):
        raise ConfigError(f"expected a non-zero axis, found {a}", file=file, key=_where(el))
    return tuple(Fraction(v / norm) for v in a)  # type: ignore[return-value]


def _inertial(link: Any, el: Any, *, moving: bool, file: str) -> tuple[Fraction, tuple, tuple, list[str]]:
    """(mass, com, inertia 6-tuple in the link frame, notes) of a link."""
    zero = Fraction(0)
    inert = link.inertial
    if inert is None:
        if moving:
            raise ConfigError("a link moved by a joint needs an <inertial> (mass and inertia)", file=file,
                              key=_where(el))  # fmt: skip
        return zero, (zero,) * 3, (zero,) * 6, []
    where = el.find("inertial")
    where = where if where is not None else el
    at = _where(el) if where is el else f"{_where(el)}: inertial (line {where.sourceline})"  # names the link
    mass = float(inert.mass) if inert.mass is not None else math.nan
    if not math.isfinite(mass) or mass < 0 or mass > 1e6:
        raise ConfigError(f"expected a mass in [0, 1e6] kg, found {inert.mass!r}", file=file, key=at)
    if inert.inertia is None:
        raise ConfigError("an <inertial> needs an <inertia>", file=file, key=at)
    I = np.array(inert.inertia.to_matrix(), dtype=float)
    if not np.all(np.isfinite(I)) or np.abs(I).max() > 1e6:
        raise ConfigError(f"expected finite inertia entries within 1e6 kg m^2, found {I.tolist()}", file=file,
                          key=at)  # fmt: skip
    ev = np.linalg.eigvalsh(I)
    notes: list[str] = []
    if moving and mass <= 0:
        raise ConfigError("a link moved by a joint needs a positive mass (kg)", file=file, key=at)
    # Every body's tensor is checked, whatever it carries or weighs: a body carried rigidly may be a point mass
    # (semidefinite), a moving link's own must be definite.
    scale = 1e-12 * max(1.0, float(ev[-1]))
    if (not ev[0] > scale) if moving else ev[0] < -scale:
        word = "positive definite" if moving else "positive semidefinite"
        raise ConfigError(f"the inertia tensor is not {word} (eigenvalues {ev.tolist()} kg m^2)",
                          file=file, key=at)  # fmt: skip
    if ev[2] > 0 and ev[2] - (ev[0] + ev[1]) > 1e-9 * ev[2]:
        notes.append(f"link {link.name!r}: principal moments {ev.tolist()} kg m^2 violate the triangle "
                     "inequality (accepted as given)")  # fmt: skip
    if mass == 0 and ev[2] > 0:
        notes.append(f"link {link.name!r}: no mass but a rotational inertia (principal moments {ev.tolist()} kg "
                     "m^2), which has dynamics and is kept as given (as Pinocchio does)")  # fmt: skip
    xyz, R = _pose(inert.origin, file=file, el=where)
    ixx, ixy, ixz = (exact(v) for v in I[0])
    iyy, iyz = exact(I[1, 1]), exact(I[1, 2])
    izz = exact(I[2, 2])
    Ic = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]
    # The tensor in the link frame: R Ic R^T (exact when R is).
    RI = [[sum((R[i][k] * Ic[k][j] for k in range(3)), zero) for j in range(3)] for i in range(3)]
    IL = [[sum((RI[i][k] * R[j][k] for k in range(3)), zero) for j in range(3)] for i in range(3)]
    inertia = (IL[0][0], IL[1][1], IL[2][2], IL[0][1], IL[1][2], IL[0][2])
    return exact(mass), xyz, inertia, notes


def _actuator(el: Any, file: str) -> tuple[Fraction, Fraction]:
    ext = el.find(f"{{{EXO_NS}}}actuator")
    if ext is None:
        return Fraction(0), Fraction(1)
    out = []
    for key, default, what in (("rotor_inertia", "0", "a number in [0, 1e6] (kg m^2)"),
                               ("gear_ratio", "1", "a non-zero number within 1e6 (its sign is the direction)")):
        text = ext.get(key, default)
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        bad = v < 0 if key == "rotor_inertia" else v == 0
        if not math.isfinite(v) or bad or abs(v) > 1e6:
            raise ConfigError(f"expected {key} {what}, found {text!r}", file=file, key=_where(ext))
        out.append(exact(v))
    return out[0], out[1]


def _gravity(root: Any, file: str) -> tuple[Fraction, Fraction, Fraction]:
    ext = root.find(f"{{{EXO_NS}}}gravity")
    if ext is None:
        return DEFAULT_GRAVITY
    try:
        g = [float(v) for v in ext.get("xyz", "").split()]
    except ValueError:
        g = []
    if len(g) != 3 or not all(math.isfinite(v) and abs(v) <= 1e3 for v in g):
        raise ConfigError(f"expected xyz = three numbers within 1e3 m/s^2, found {ext.get('xyz')!r}", file=file,
                          key=_where(ext))  # fmt: skip
    return tuple(exact(v) for v in g)  # type: ignore[return-value]


def _named(root: Any, tag: str, file: str) -> dict[str, Any]:
    """The ``<tag>`` elements of the robot by name, each named once."""
    out: dict[str, Any] = {}
    for el in root.findall(tag):
        name = el.get("name")
        if not name:
            raise ConfigError(f"a <{tag}> needs a name", file=file, key=_where(el))
        if name in out:
            raise ConfigError(f"{tag} {name!r} is defined twice (first at line {out[name].sourceline})", file=file,
                              key=_where(el))  # fmt: skip
        out[name] = el
    return out


def _rotation(axis: Any, angle: float) -> tuple:
    """Rot(axis, angle) by Rodrigues, c I + s [a]x + (1 - c) a a^T (exact at multiples of pi/2)."""
    from .chain import trig_rad

    c, s_ = trig_rad(angle)
    x, y, z = axis
    K = ((0, -z, y), (z, 0, -x), (-y, x, 0))
    return tuple(tuple(tidy(c * (i == j) + s_ * K[i][j] + (1 - c) * axis[i] * axis[j]) for j in range(3))
                 for i in range(3))  # fmt: skip


def _locked_pose(xyz: Any, R: Any, axis: Any, jtype: str, value: float) -> tuple[tuple, tuple]:
    """The fixed transform of a joint held at ``value`` (rad or m): (R0, p0) . motion(axis, value)."""
    if value == 0:
        return tuple(xyz), R
    if jtype == "prismatic":
        step = matvec(R, tuple(a * exact(value) for a in axis))
        return tuple(tidy(p + d) for p, d in zip(xyz, step, strict=True)), R
    return tuple(xyz), tuple(tuple(tidy(x) for x in row) for row in matmul(R, _rotation(axis, value)))


def _lock_values(locked: Any, joints: dict[str, tuple[Any, Any]], file: str) -> dict[str, float]:
    """``locked`` entries, "name" (held at 0) or "name=value" (rad or m), as {name: value}."""
    out: dict[str, float] = {}
    for entry in locked:
        name, _, text = str(entry).partition("=")
        name = name.strip()
        if name not in joints:
            raise ConfigError(f"joint {name!r} is not defined (joints: {', '.join(joints)})", file=file, key="locked")
        if name in out:  # as the link table refuses a joint locked twice: no last value wins in silence
            raise ConfigError(f"joint {name!r} is locked twice (give each joint once, with its value)", file=file,
                              key="locked")  # fmt: skip
        value = 0.0
        if text:
            try:
                value = float(text)
            except ValueError:
                value = math.nan
            if not math.isfinite(value) or abs(value) > 1e6:
                raise ConfigError(f"expected {name}=VALUE with a finite value within 1e6 (rad or m), found "
                                  f"{text.strip()!r}", file=file, key="locked")  # fmt: skip
            j = joints[name][1]
            if j.type in ("revolute", "prismatic") and j.limit is not None:
                lo, hi = float(j.limit.lower), float(j.limit.upper)
                if not lo <= value <= hi:
                    raise ConfigError(f"joint {name!r} locked at {value!r}, outside its limits [{lo!r}, {hi!r}]",
                                      file=file, key="locked")  # fmt: skip
        out[name] = value
    return out


def _limits(j: Any, el: Any, file: str) -> tuple[float, float]:
    lo, hi = -math.inf, math.inf
    if j.type in ("revolute", "prismatic"):
        if j.limit is None:
            raise ConfigError(f"a {j.type} joint needs a <limit> with lower and upper", file=file, key=_where(el))
        lo, hi = float(j.limit.lower), float(j.limit.upper)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ConfigError(f"expected <limit> lower < upper, found lower={lo!r}, upper={hi!r}", file=file,
                              key=_where(el))  # fmt: skip
    return lo, hi


def _subtree(link: str, children: dict[str, list[str]], joints: dict[str, tuple[Any, Any]],
             on_path: set[str]) -> list[str]:  # fmt: skip
    """The links below ``link`` off the chain."""
    out: list[str] = []
    for jn in children[link]:
        child = joints[jn][1].child
        if child not in on_path:
            out += [child, *_subtree(child, children, joints, set())]
    return out


def _attachments(link: str, children: dict[str, list[str]], joints: dict[str, tuple[Any, Any]], on_path: set[str],
                 link_els: dict[str, Any], lock_at: dict[str, float], file: str, urdf_model: Any) -> list[tuple]:
    """The bodies off the chain that ``link`` carries: (name, mass, com, inertia, R, p, notes) with (R, p) their frame
    in ``link``'s frame; moving joints among them held at their ``lock_at`` value (0 unless given)."""
    out: list[tuple] = []
    stack = [(jn, IDENTITY, (Fraction(0),) * 3) for jn in children[link] if joints[jn][1].child not in on_path]
    while stack:
        jn, R_up, p_up = stack.pop()
        el, j = joints[jn]
        xyz, R = _pose(j.origin, file=file, el=el)
        if j.type != "fixed":
            xyz, R = _locked_pose(xyz, R, _axis(j.axis, file=file, el=el), j.type, lock_at.get(jn, 0.0))
        R_c = tuple(tuple(tidy(x) for x in row) for row in matmul(R_up, R))
        p_c = tuple(tidy(a + b) for a, b in zip(p_up, matvec(R_up, xyz), strict=True))
        child_el = link_els[j.child]
        mass, com, inertia, notes = _inertial(_read_element(urdf_model.Link, child_el, file), child_el, moving=False,
                                              file=file)  # fmt: skip
        out.append((j.child, mass, com, inertia, R_c, p_c, notes))
        stack += [(k, R_c, p_c) for k in children[j.child]]
    return out


def _has_dynamics(link_el: Any) -> bool:
    """Has this ``<link>`` a mass or an inertia (read from the XML; unreadable numbers count, and reading the link
    reports them)? Otherwise it is a frame."""
    inertial = link_el.find("inertial")
    if inertial is None:
        return False
    mass, inertia = inertial.find("mass"), inertial.find("inertia")
    values = [mass.get("value", "0")] if mass is not None else []
    if inertia is not None:
        values += [inertia.get(k, "0") for k in ("ixx", "iyy", "izz", "ixy", "iyz", "ixz")]
    try:
        return any(float(v) != 0 for v in values)
    except ValueError:
        return True


def _positive_definite(i6: tuple) -> bool:
    ixx, iyy, izz, ixy, iyz, ixz = (float(x) for x in i6)
    ev = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
    return bool(ev[0] > 1e-12 * max(1.0, float(ev[-1])))


def read_urdf(path: str | Path, *, tip: str | None = None, locked: tuple[str, ...] = ()) -> Chain:
    """Read a serial arm from a URDF file (the rules in the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
    tip : str, optional
        The link the chain ends at; needed when the tree branches.
    locked : tuple of str
        Names of moving joints on the chain held at q = 0.

    Returns
    -------
    Chain

    Raises
    ------
    ConfigError
        Naming the file and the element: malformed XML (with its line), a branching tree without
        a tip, a closed chain, an unknown joint type, ``mimic``, a missing inertial on a moving
        link, a non-positive-definite inertia, an unknown tip or locked joint.
    """
    from urdf_parser_py import urdf as urdf_model

    file = str(path)
    root = _parse_xml(read_input_file(path, what="URDF robot description", limit="urdf"), file)
    link_els = _named(root, "link", file)
    if not link_els:
        raise ConfigError("the robot has no <link>", file=file, key=_where(root))
    joints: dict[str, tuple[Any, Any]] = {}
    parent_of: dict[str, str] = {}  # child link -> joint name
    children: dict[str, list[str]] = {n: [] for n in link_els}  # link -> joint names
    for name, el in _named(root, "joint", file).items():
        jtype = el.get("type")
        if jtype in ("floating", "planar"):
            raise ConfigError(f"unknown or unsupported joint type {jtype!r}: a {jtype} joint has no place in a "
                              f"fixed-base serial arm (expected one of: {', '.join(JOINT_TYPES)})", file=file,
                              key=_where(el))  # fmt: skip
        if jtype not in JOINT_TYPES:
            raise ConfigError(f"unknown or unsupported joint type {jtype!r} (expected one of: "
                              f"{', '.join(JOINT_TYPES)})", file=file, key=_where(el))  # fmt: skip
        j = _read_element(urdf_model.Joint, el, file)
        for end in ("parent", "child"):
            if getattr(j, end) not in link_els:
                raise ConfigError(f"its {end} link {getattr(j, end)!r} is not defined", file=file, key=_where(el))
        if j.child in parent_of:
            first = parent_of[j.child]
            raise ConfigError(f"closed chain: link {j.child!r} is the child of joint {first!r} too; a link has one "
                              "parent joint", file=file, key=_where(el))  # fmt: skip
        parent_of[j.child] = name
        children[j.parent].append(name)
        joints[name] = (el, j)
    roots = [n for n in link_els if n not in parent_of]
    if not roots:
        raise ConfigError("closed chain: every link is some joint's child, so there is no base link", file=file,
                          key=_where(root))  # fmt: skip
    if len(roots) > 1:
        raise ConfigError(f"the links {', '.join(repr(r) for r in roots)} are not joined: expected one tree with "
                          "one base link", file=file, key=_where(link_els[roots[1]]))  # fmt: skip
    base = roots[0]
    # Walk down from the base: every link reachable once (a cycle would leave links unreached).
    reached, stack = {base}, [base]
    while stack:
        for jn in children[stack.pop()]:
            child = joints[jn][1].child
            reached.add(child)
            stack.append(child)
    lost = [n for n in link_els if n not in reached]
    if lost:
        raise ConfigError(f"closed chain: links {', '.join(repr(n) for n in lost)} form a loop not joined to the "
                          f"base link {base!r}", file=file, key=_where(link_els[lost[0]]))  # fmt: skip
    def counts(jn: str) -> bool:
        """Does this joint lead to anything but frames (links of no mass and no inertia, such as a sensor's) on
        fixed joints?"""
        j = joints[jn][1]
        if j.type != "fixed":
            return True
        return _has_dynamics(link_els[j.child]) or any(counts(k) for k in children[j.child])

    if tip is None:
        for n in link_els:
            branches = [jn for jn in children[n] if counts(jn)]
            if len(branches) > 1:
                names = ", ".join(repr(jn) for jn in branches)
                raise ConfigError(f"the tree branches at link {n!r} (joints {names}): name the tip link "
                                  "(tip = \"...\", or --tip)", file=file, key=_where(link_els[n]))  # fmt: skip
        at = base
        while True:  # down the one branch that counts, to its end
            ahead = [jn for jn in children[at] if counts(jn)]
            if not ahead:
                break
            at = joints[ahead[0]][1].child
        tip = at
    elif tip not in link_els:
        raise ConfigError(f"tip link {tip!r} is not defined (links: {', '.join(link_els)})", file=file, key="tip")
    path_joints: list[str] = []
    at = tip
    while at != base:
        path_joints.append(parent_of[at])
        at = joints[parent_of[at]][1].parent
    path_joints.reverse()
    on_path = {joints[jn][1].child for jn in path_joints} | {base}
    lock_at = _lock_values(locked, joints, file)
    for name in lock_at:
        if joints[name][1].type == "fixed":
            raise ConfigError(f"joint {name!r} is fixed: only a moving joint can be locked", file=file, key="locked")
    notes: list[str] = []
    lumped: list[str] = []
    frames: list[str] = []
    static = sorted(_subtree(base, children, joints, on_path))
    bodies = []
    for jn in path_joints:
        el, j = joints[jn]
        if j.mimic is not None:
            raise ConfigError("mimic joints are not supported (each joint of the model is its own coordinate)",
                              file=file, key=_where(el))  # fmt: skip
        kind = {"continuous": "revolute"}.get(j.type, j.type)
        moving = kind != "fixed"
        lo, hi = _limits(j, el, file)
        xyz, R = _pose(j.origin, file=file, el=el)
        axis = _axis(j.axis, file=file, el=el) if moving else (Fraction(1), Fraction(0), Fraction(0))
        if jn in lock_at:
            kind = "fixed"
            xyz, R = _locked_pose(xyz, R, axis, j.type, lock_at[jn])
        link_el = link_els[j.child]
        link = _read_element(urdf_model.Link, link_el, file)
        attached = _attachments(j.child, children, joints, on_path, link_els, lock_at, file, urdf_model)
        own = _inertial(link, link_el, moving=moving and not any(m > 0 for _, m, *_ in attached), file=file)
        mass, com, inertia, more = own
        notes += more
        if attached:
            mass, com, inertia = compose_bodies([(mass, com, inertia, IDENTITY, (Fraction(0),) * 3),
                                           *((m, c, i, Ra, pa) for _, m, c, i, Ra, pa, _ in attached)])  # fmt: skip
            # One rule for every body, Pinocchio's: a body has dynamics, and is lumped, unless both its mass and
            # its inertia are zero (then it is a frame).
            heavy = [name for name, m, _, i, *_ in attached if m > 0 or any(i)]
            frames += [name for name, m, _, i, *_ in attached if m == 0 and not any(i)]
            notes += [n for *_, more_notes in attached for n in more_notes]
            if heavy:
                lumped.append(f"{', '.join(heavy)} into {j.child!r}")
            if moving and not _positive_definite(inertia):
                raise ConfigError("the inertia of the link with the bodies it carries is not positive definite",
                                  file=file, key=_where(link_el))  # fmt: skip
        jm, gear = _actuator(el, file)
        bodies.append(Body(name=j.child, joint_name=jn, joint=kind, rotation=R, origin=xyz,  # type: ignore[arg-type]
                           axis=axis, mass=mass, com=com, inertia=inertia,
                           motor_inertia=jm, gear_ratio=gear, range=(lo, hi)))  # fmt: skip
    off_locked = sorted(n for n in lock_at if n not in path_joints)
    if lumped:
        given = ", ".join(f"{n} at {lock_at[n]:g}" for n in off_locked if lock_at[n] != 0)
        at = f"0, {given} as given" if given else "0"
        notes.append(f"bodies off the chain {base!r} to {tip!r}, lumped rigidly into the chain link they hang from "
                     f"(joints off the chain locked at {at}): {'; '.join(lumped)}")  # fmt: skip
    if frames:
        notes.append(f"frames off the chain (no mass and no inertia: no dynamics): {', '.join(sorted(frames))}")
    if static:
        notes.append(f"links fixed to the base {base!r} off the chain (they do not move): {', '.join(static)}")
    chain = Chain(bodies=tuple(bodies), gravity=_gravity(root, file), name=root.get("name") or Path(file).stem,
                  source=file, base=base, notes=tuple(notes))  # fmt: skip
    if chain.n_joints == 0:
        raise ConfigError(f"no joint moves between {base!r} and {tip!r}", file=file, key="tip")
    if chain.n_joints > MAX_BODIES:
        raise ConfigError(f"expected at most {MAX_BODIES} moving joints, found {chain.n_joints}", file=file)
    return chain


# ----------------------------------------------------------------------------------------------
# Writing


def _num(x: Fraction | float) -> str:
    v = float(x)
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def _rpy(R: Any) -> tuple[float, float, float]:
    """Roll, pitch, yaw of a rotation matrix, R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = [[float(x) for x in row] for row in R]
    if abs(r[2][0]) >= 1.0 - 1e-15:  # pitch = -+ 90 degrees: roll and yaw share one axis; take yaw = 0
        pitch = -math.copysign(math.pi / 2, r[2][0])
        return math.atan2(-r[1][2], r[1][1]), pitch, 0.0
    return math.atan2(r[2][1], r[2][2]), math.asin(-r[2][0]), math.atan2(r[1][0], r[0][0])


def urdf_text(table: LinkTable | Chain) -> str:
    """The URDF text of a link table or chain (:func:`write_urdf`)."""
    from xml.sax.saxutils import quoteattr

    chain = chain_of(table)
    lines = ['<?xml version="1.0"?>',
             f"<!-- Written by exo-design from {Path(chain.source).name}. Rotor inertia and gear ratio are in",
             "     <exo:actuator>, gravity in <exo:gravity> (urn:exo-design:urdf); the table has no effort or",
             "     velocity limits, so <limit> carries zeros for them. -->",
             f'<robot name={quoteattr(chain.name)} xmlns:exo="{EXO_NS}">',
             f'  <exo:gravity xyz="{" ".join(_num(g) for g in chain.gravity)}"/>',
             f"  <link name={quoteattr(chain.base)}/>"]  # fmt: skip
    parent = chain.base
    for b in chain.bodies:
        lines.append(f"  <link name={quoteattr(b.name)}>")
        if b.mass != 0 or any(b.inertia):
            ixx, iyy, izz, ixy, iyz, ixz = (_num(v) for v in b.inertia)
            lines += ["    <inertial>",
                      f'      <origin xyz="{" ".join(_num(c) for c in b.com)}" rpy="0 0 0"/>',
                      f'      <mass value="{_num(b.mass)}"/>',
                      f'      <inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>',
                      "    </inertial>"]  # fmt: skip
        lines.append("  </link>")
        kind = b.joint
        if kind == "revolute" and not all(math.isfinite(v) for v in b.range):
            kind = "continuous"
        lines += [f"  <joint name={quoteattr(b.joint_name)} type=\"{kind}\">",
                  f"    <parent link={quoteattr(parent)}/>",
                  f"    <child link={quoteattr(b.name)}/>",
                  f'    <origin xyz="{" ".join(_num(x) for x in b.origin)}" '
                  f'rpy="{" ".join(_num(a) for a in _rpy(b.rotation))}"/>',
                  f'    <axis xyz="{" ".join(_num(a) for a in b.axis)}"/>']  # fmt: skip
        if kind in ("revolute", "prismatic"):
            lines.append(f'    <limit lower="{_num(b.range[0])}" upper="{_num(b.range[1])}" effort="0" velocity="0"/>')
        if b.motor_inertia != 0 or b.gear_ratio != 1:
            lines.append(f'    <exo:actuator rotor_inertia="{_num(b.motor_inertia)}" '
                         f'gear_ratio="{_num(b.gear_ratio)}"/>')
        lines.append("  </joint>")
        parent = b.name
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def write_urdf(table: LinkTable | Chain, out: str | Path) -> Path:
    """Write a link table (or chain) as URDF, atomically (complete or not at all).

    A locked joint of the table is written as a fixed joint at its q = 0 pose, so that the file
    alone gives the table's model (:func:`read_urdf` derives the same M, C and G).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    out = Path(out)
    atomic_write_text(out, urdf_text(table))
    return out
