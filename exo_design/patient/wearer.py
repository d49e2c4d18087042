"""The wearer on the links: the patient's segments composed into the arm, and every model form made to carry them.

A segment is a rigid body strapped to one link (the arm's ``[[wearer]]`` rows, :class:`~exo_design.model.links.Cuff`):
its frame has the flexion axis f, the transverse axis t = l x f and the long axis l (columns of R), its origin
at the proximal joint centre p, its centre of mass at ``com`` along l and its inertia diagonal in (f, t, l).

* :func:`worn` composes the segments into the links exactly (:func:`~exo_design.model.chain.compose_bodies`, the
  parallel-axis theorem in fractions, as the URDF reader lumps bodies): the loaded arm as a chain, for the
  recursive engine, the derivation, the URDF and the C export.
* :func:`wearer_only` is the arm's kinematics carrying the segments alone (links and rotors massless).
  M, C qd and G are linear in the bodies' inertial parameters, so the loaded arm's are the arm's plus the
  wearer-only chain's. :func:`wearing` makes any model form (``full``, ``paper``, ``printed``, a sampled plant)
  carry them: as changes of the form's own constants where its structure holds the wearer exactly (``full``),
  else added to its functions.
"""

from __future__ import annotations

import dataclasses
import hashlib
from fractions import Fraction
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..model.chain import Chain, chain_of, compose_bodies, exact
from ..model.links import Cuff, LinkTable
from .anthropometry import Patient, Segment, segments

__all__ = ["worn", "wearer_only", "wearing", "segment_parts", "wearer_parameters"]

_IDENTITY = ((Fraction(1), Fraction(0), Fraction(0)), (Fraction(0), Fraction(1), Fraction(0)),
             (Fraction(0), Fraction(0), Fraction(1)))  # fmt: skip
_ZERO3 = (Fraction(0),) * 3


def _cross(a: tuple, b: tuple) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _part(seg: Segment, cuff: Cuff) -> tuple:
    """The segment as a part (m, com, I6, R, p) of its link's body, in the link's frame (module docstring)."""
    f, ll = cuff.flexion, cuff.along
    t = _cross(ll, f)
    R = tuple(tuple((f[i], t[i], ll[i])[j] for j in range(3)) for i in range(3))  # columns f, t, l
    i_f, i_t, i_l = (exact(v) for v in seg.inertia)
    zero = Fraction(0)
    return (exact(seg.mass), (zero, zero, exact(seg.com)), (i_f, i_t, i_l, zero, zero, zero), R, cuff.proximal)


def _cuffs(chain: Chain, where: str) -> dict[int, list[Cuff]]:
    if not chain.wearer:
        raise ConfigError(f"the arm {chain.name!r} ({chain.source}) says nowhere where a wearer is strapped: its "
                          "link table needs [[wearer]] rows (segment, link, proximal, along, flexion)",
                          key=where)  # fmt: skip
    by_body: dict[int, list[Cuff]] = {}
    for c in chain.wearer:
        if not 1 <= c.link <= len(chain.bodies):
            raise ConfigError(f"the wearer's {c.segment} is strapped to link {c.link}, which the arm does not have "
                              f"(links 1 to {len(chain.bodies)})", key=where)  # fmt: skip
        by_body.setdefault(c.link - 1, []).append(c)
    return by_body


def segment_parts(table: LinkTable | Chain, patient: Patient, *, where: str = "patient") -> dict[int, list[tuple]]:
    """Per body index of the arm's chain, its segments as parts (m, com, I6, R, p) in the body's frame."""
    chain = chain_of(table)
    by_name = {s.name: s for s in segments(patient)}
    return {i: [_part(by_name[c.segment], c) for c in cs] for i, cs in _cuffs(chain, where).items()}


def worn(table: LinkTable | Chain, patient: Patient, *, where: str = "patient") -> Chain:
    """The arm with the patient's segments composed into its links, exactly (module docstring).

    Raises
    ------
    ConfigError
        When the arm has no wearer mapping, or maps a segment to a link it does not have (naming ``where``).
    """
    chain = chain_of(table)
    parts = segment_parts(chain, patient, where=where)
    bodies = []
    for i, b in enumerate(chain.bodies):
        if i not in parts:
            bodies.append(b)
            continue
        mass, com, i6 = compose_bodies([(b.mass, b.com, b.inertia, _IDENTITY, _ZERO3), *parts[i]])
        bodies.append(dataclasses.replace(b, mass=mass, com=com, inertia=i6))
    note = f"worn by a patient: {patient.label()}"
    return dataclasses.replace(chain, bodies=tuple(bodies), name=f"{chain.name}, worn ({patient.label()})",
                               notes=(*chain.notes, note))  # fmt: skip


def wearer_only(table: LinkTable | Chain, patient: Patient, *, where: str = "patient") -> Chain:
    """The arm's kinematics carrying the patient's segments alone: links and rotors massless (module docstring)."""
    chain = chain_of(table)
    parts = segment_parts(chain, patient, where=where)
    zero = Fraction(0)
    bodies = []
    for i, b in enumerate(chain.bodies):
        mass, com, i6 = compose_bodies(parts[i]) if i in parts else (zero, _ZERO3, (zero,) * 6)
        bodies.append(dataclasses.replace(b, mass=mass, com=com, inertia=i6, motor_inertia=zero))
    return dataclasses.replace(chain, bodies=tuple(bodies), name=f"the wearer alone ({patient.label()})",
                               notes=())  # fmt: skip


def wearer_parameters(chain: Chain) -> np.ndarray:
    """The wearer-only chain's :data:`~exo_design.model.recursive.BODY_PARAMETERS`, moving body by moving body
    (fixed bodies lumped)."""
    from ..model.recursive import body_parameters, moving_bodies

    return body_parameters(moving_bodies(chain))


def _rnea(bodies: tuple, g: np.ndarray, q: ca.SX, qd: ca.SX, qdd: ca.SX, pi: ca.SX, *, gravity: bool = True) -> ca.SX:
    """tau = M qdd + C qd + G of bodies whose inertial parameters are the symbols pi (10 per body; the wearer-only
    chain has no rotors): :func:`exo_design.model.recursive.rnea` with their spatial inertias."""
    from ..model.recursive import rnea, spatial_inertia

    return rnea(bodies, g, q, qd, qdd, with_gravity=gravity,
                inertia=[spatial_inertia(pi[10 * i : 10 * i + 10]) for i in range(len(bodies))])


def _potential(bodies: tuple, g: np.ndarray, q: ca.SX, pi: ca.SX) -> ca.SX:
    """V (J) of the bodies with the symbolic parameters pi (:func:`exo_design.model.recursive._potential`)."""
    from ..model.recursive import _potential as potential

    return potential(bodies, g, q, moments=[(pi[10 * i], pi[10 * i + 1 : 10 * i + 4]) for i in range(len(bodies))])


_built: dict[str, dict[str, ca.Function]] = {}


def _cholesky_solve(M: ca.SX, b: ca.SX) -> ca.SX:
    """x with M x = b for a symmetric positive definite M, by the Cholesky factor L L^T = M written out (a few
    dozen operations for five joints, against the symbolic QR's hundreds)."""
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        d = M[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), ca.SX(0))
        L[j][j] = ca.sqrt(d)
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] for k in range(j)), ca.SX(0))) / L[j][j]
    y = [None] * n
    for i in range(n):
        y[i] = (b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0))) / L[i][i]
    x = [None] * n
    for i in range(n - 1, -1, -1):
        x[i] = (y[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0))) / L[i][i]
    return ca.vertcat(*x)


def _functions(base: Any, bodies: tuple, g: np.ndarray, mask: tuple[bool, ...]) -> dict[str, ca.Function]:
    """The carrying model's functions: ``base``'s constants, then the wearer's parameters, as the input ``p``.

    ``mask`` marks the wearer's parameters that are not structurally zero (on the shipped arm, those of the three
    loaded bodies along their cuffs' axes); the others enter as zeros, so that the expressions carry only what a
    wearer can change.
    """
    n = len(bodies)
    q, qd, qdd, tau = (ca.SX.sym(s, n) for s in ("q", "qd", "qdd", "tau"))
    nb, nw = base.p.size, int(sum(mask))
    p = ca.SX.sym("p", nb + nw)
    pb = p[:nb]
    it = iter(range(nb, nb + nw))
    pi = ca.vertcat(*(p[next(it)] if m else ca.SX(0) for m in mask))
    zero = ca.SX.zeros(n, 1)
    Mw = ca.horzcat(*(_rnea(bodies, g, q, zero, ca.DM.eye(n)[:, j], pi, gravity=False) for j in range(n)))
    Gw = _rnea(bodies, g, q, zero, zero, pi)
    hw = _rnea(bodies, g, q, qd, zero, pi)  # C qd + G of the wearer, one pass
    Cw = 0.5 * ca.jacobian(hw - Gw, qd)
    Cb, Gb = base.function("coriolis")(q, qd, pb), base.function("gravload")(q, pb)
    M = base.function("inertia")(q, pb) + 0.5 * (Mw + Mw.T)
    C, G = Cb + Cw, Gb + Gw
    h = ca.mtimes(Cb, qd) + Gb + hw
    kinetic = 0.5 * ca.dot(qd, ca.mtimes(M, qd))
    opts = {"cse": True}
    M, C, G = (ca.densify(x) for x in (M, C, G))
    f = {
        "inertia": ca.Function("inertia", [q, p], [M], ["q", "p"], ["M"], opts),
        "coriolis": ca.Function("coriolis", [q, qd, p], [C], ["q", "qd", "p"], ["C"], opts),
        "gravload": ca.Function("gravload", [q, p], [G], ["q", "p"], ["G"], opts),
        "fdyn": ca.Function("fdyn", [q, qd, tau, p], [ca.densify(_cholesky_solve(M, tau - h))],
                            ["q", "qd", "tau", "p"], ["qdd"], opts),
        "rnea": ca.Function("rnea", [q, qd, qdd, p], [ca.densify(ca.mtimes(M, qdd) + h)],
                            ["q", "qd", "qdd", "p"], ["tau"], opts),
        "kinetic": ca.Function("kinetic", [q, qd, p], [kinetic], ["q", "qd", "p"], ["T"], opts),
    }  # fmt: skip
    if base.has_potential:
        V = base.function("potential")(q, pb) + _potential(bodies, g, q, pi)
        f["potential"] = ca.Function("potential", [q, p], [V], ["q", "p"], ["V"], opts)
        f["energy"] = ca.Function("energy", [q, qd, p], [kinetic + V], ["q", "qd", "p"], ["E"], opts)
    return f


#: The states at which the constants' route is fitted and checked, and its tolerance: the largest residual of M, G
#: and C qd + G, relative to the wearer's own largest entry, that still counts as exact (a structure that does not
#: hold the wearer leaves residuals of order one).
FIT_STATES, FIT_TOLERANCE = 40, 1e-9
_regressors: dict[str, Any] = {}


def _regressor(base: Any) -> Any:
    """q -> (d vec(M) / dp, dG / dp) of a form linear in its constants (every explicit form is)."""
    if base.compiled.key not in _regressors:
        n, k = base.n_joints, base.p.size
        q, p = ca.SX.sym("q", n), ca.SX.sym("p", k)
        M, G = base.function("inertia")(q, p), base.function("gravload")(q, p)
        out = ca.vertcat(ca.jacobian(ca.vec(M), p), ca.jacobian(G, p))
        _regressors[base.compiled.key] = ca.Function("regressor", [q], [ca.substitute(out, p, ca.DM.zeros(k))])
    return _regressors[base.compiled.key]


def _as_constants(base: Any, wearer: Chain) -> np.ndarray | None:
    """The changes of ``base``'s constants that carry the wearer exactly, or None when its structure cannot.

    An explicit form is linear in its constants; when the wearer's M and G over :data:`FIT_STATES` random states
    are a combination of the form's regressor columns (least squares, residual below :data:`FIT_TOLERANCE` of the
    wearer's largest entry, checked again on C qd + G at other states), the loaded plant is the form itself with
    those constants added: no cost at run time, and the structure is the one the audit checks.
    """
    if base.p.size == 0:
        return None
    n = base.n_joints
    f, pi = _functions_wearer(wearer)
    Q, checks, A = _fit_states(base)
    Mw = np.asarray(f["inertia"].map(FIT_STATES)(Q.T, pi))  # (n, n FIT_STATES): the states' M side by side
    Gw = np.asarray(f["gravload"].map(FIT_STATES)(Q.T, pi))  # (n, FIT_STATES)
    b = np.concatenate([np.concatenate([Mw[:, i * n : (i + 1) * n].reshape(-1, order="F"), Gw[:, i]])
                        for i in range(FIT_STATES)])  # fmt: skip
    scale = float(np.abs(b).max())
    if not scale > 0:
        return np.zeros(base.p.size)
    dp = np.linalg.lstsq(A, b, rcond=None)[0]
    if float(np.abs(A @ dp - b).max()) > FIT_TOLERANCE * scale:
        return None
    moved = base.with_params(dataclasses.replace(base.params, values=tuple(np.asarray(base.params.values) + dp)))
    for q, qd in checks:
        h = moved.coriolis(q, qd) @ qd + moved.gravload(q) - (base.coriolis(q, qd) @ qd + base.gravload(q))
        hw = np.asarray(f["h"](q, qd, pi)).ravel()
        if float(np.abs(h - hw).max()) > FIT_TOLERANCE * max(scale, float(np.abs(hw).max())):
            return None
    return dp


_fits: dict[str, tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]], np.ndarray]] = {}


def _fit_states(base: Any) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]], np.ndarray]:
    """The fit's :data:`FIT_STATES` states (rows), the check's 10 states (q, qd) and the regressor stacked at the
    former (A: a form linear in its constants has a regressor free of them), drawn from one fixed seed; once per
    form."""
    key = base.compiled.key
    if key not in _fits:
        n = base.n_joints
        rng = np.random.default_rng(20261221)
        Q = np.array([rng.uniform(-np.pi, np.pi, n) for _ in range(FIT_STATES)])
        checks = [(rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n)) for _ in range(10)]
        reg = _regressor(base)
        _fits[key] = (Q, checks, np.vstack([np.asarray(reg(q)) for q in Q]))
    return _fits[key]


_wearers: dict[str, dict[str, ca.Function]] = {}


def _functions_wearer(wearer: Chain) -> tuple[dict[str, ca.Function], np.ndarray]:
    """The wearer-only chain's M (q, pi), G (q, pi) and C qd + G (q, qd, pi), with its parameters pi: the functions
    built once per arm (its kinematics), the parameters those of this wearer."""
    from ..model.recursive import moving_bodies

    bodies = moving_bodies(wearer)
    n = len(bodies)
    g = np.array([float(x) for x in wearer.gravity])
    kinematics = [[b.kind, b.R0.tolist(), b.p0.tolist(), b.axis.tolist()] for b in bodies]
    key = hashlib.sha256(f"wearer:{kinematics}:{g.tolist()}".encode()).hexdigest()
    if key not in _wearers:
        pi = ca.SX.sym("pi", 10 * n)
        q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
        zero = ca.SX.zeros(n, 1)
        M = ca.horzcat(*(_rnea(bodies, g, q, zero, ca.DM.eye(n)[:, j], pi, gravity=False) for j in range(n)))
        _wearers[key] = {
            "inertia": ca.Function("Mw", [q, pi], [0.5 * (M + M.T)]),
            "gravload": ca.Function("Gw", [q, pi], [_rnea(bodies, g, q, zero, zero, pi)]),
            "h": ca.Function("hw", [q, qd, pi], [_rnea(bodies, g, q, qd, zero, pi)]),
        }  # fmt: skip
    return _wearers[key], wearer_parameters(wearer)


def wearing(base: Any, patient: Patient, table: LinkTable | Chain | None = None, *, where: str = "patient") -> Any:
    """A model form carrying the patient (module docstring).

    Two routes, the first that holds:

    1. **In the form's constants** (:func:`_as_constants`): an explicit form whose structure holds the wearer
       (``full`` on the AKB arm: its segments lie along the directions its links' own parameters take) carries
       him as changes of its constants, fitted by least squares and accepted only when M, G and C qd + G match
       the wearer's to :data:`FIT_TOLERANCE`. Same compiled functions, no cost at run time.
    2. **Added**: otherwise ``base``'s M, C, G plus the wearer-only chain's, the wearer's inertial parameters
       (:data:`~exo_design.model.recursive.BODY_PARAMETERS` per moving body, the structural zeros of the cuffs'
       geometry left out) appended to the constants (names ``W<j>.<parameter>``, tolerance 0): one compiled model,
       and one compiled closed loop, serve every patient on that arm.

    Parameters
    ----------
    base : Model
        Any compiled model (its constants stay inputs, so a sampled plant stays parametric).
    patient : Patient
    table : LinkTable or Chain, optional
        The arm whose kinematics and wearer mapping place the segments; default: ``base``'s arm for the links
        form, the shipped AKB table (the explicit forms' arm) otherwise.

    Returns
    -------
    Model
        The same form and constants (changed, or extended), with ``inertia``, ``coriolis``, ``gravload``,
        ``fdyn``, ``kinetic`` (and ``rnea``, ``potential``, ``energy`` where the route or ``base`` has them).
    """
    from ..model.links import load_links

    memo = (base.compiled.key, base.params.values, patient) if table is None else None
    if memo is not None and memo in _worn_models:
        return _worn_models[memo]
    arm = table if table is not None else (base.links if base.links is not None else load_links())
    model = _wearing(base, patient, arm, where)
    if memo is not None:
        if len(_worn_models) > 64:
            _worn_models.clear()
        _worn_models[memo] = model
    return model


_worn_models: dict[tuple, Any] = {}


def _wearing(base: Any, patient: Patient, arm: LinkTable | Chain, where: str) -> Any:
    from ..model.compiled import CompiledModel
    from ..model.core import Model
    from ..model.recursive import BODY_PARAMETERS, moving_bodies
    from ..parameters import ParameterSet

    wearer = wearer_only(arm, patient, where=where)
    n = base.n_joints
    if wearer.n_joints != n:
        raise ConfigError(f"the wearer's arm has {wearer.n_joints} moving joints, the model {n}", key=where)
    dp = _as_constants(base, wearer) if base.form != "links" else None
    if dp is not None:
        bp = base.params
        params = dataclasses.replace(bp, values=tuple(float(v) for v in np.asarray(bp.values) + dp),
                                     source=f"{bp.source}; the wearer ({patient.label()}) in its constants")
        return base.with_params(params)
    bodies = moving_bodies(wearer)
    g = np.array([float(x) for x in wearer.gravity])
    values = wearer_parameters(wearer)
    mask = tuple(bool(v != 0.0) for v in values)  # structural zeros: the cuffs' geometry, the same for every patient
    names = tuple(f"W{j + 1}.{k}" for j in range(n) for k in BODY_PARAMETERS)
    names, values = tuple(nm for nm, m in zip(names, mask, strict=True) if m), values[np.array(mask)]
    kinematics = [[b.kind, b.R0.tolist(), b.p0.tolist(), b.axis.tolist()] for b in bodies]
    key = hashlib.sha256(f"wearing:2:{base.compiled.key}:{kinematics}:{g.tolist()}:{mask}".encode()).hexdigest()
    if key not in _built:  # the functions depend on the arm's kinematics and the cuffs, not on the patient
        if len(_built) > 16:
            _built.clear()
        _built[key] = _functions(base, bodies, g, mask)
    f = _built[key]
    bp = base.params
    params = ParameterSet(names=(*bp.names, *names), values=(*bp.values, *map(float, values)),
                          tolerances=(*bp.tolerances, *(0.0,) * values.size), which=bp.which,
                          source=f"{bp.source}; the wearer: {patient.label()}", notes=bp.notes)  # fmt: skip
    meta = {**base.meta, "n_joints": n, "has_potential": base.has_potential, "constants": list(params.names),
            "engine": base.engine, "description": f"{base.description}; worn by a patient ({patient.label()})",
            "patient": patient.label()}  # fmt: skip
    return Model(form=base.form, params=params, symbolic=None, compiled=CompiledModel(key=key, functions=f,
                 from_cache=False), links=None, meta=meta)  # fmt: skip
