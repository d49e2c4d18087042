"""Recursive rigid-body dynamics of a serial chain in casadi: RNEA, ABA, and M by unit accelerations.

The symbolic derivation (:mod:`exo_design.model.derive`) expands M, C and G by the Lagrangian in exact
arithmetic: the ground truth for the audit and the ``links`` form, and an expression that grows with the
chain (about 200 000 operations for the seven-joint second arm's closed loop). The loop, the sampled
controller, campaigns, check, tune and the C export need the same functions at O(n) operations per call.
This module builds them from the chain (:class:`~exo_design.model.chain.Chain`) directly, without sympy.

Spatial algebra (Featherstone, *Rigid Body Dynamics Algorithms*, 2008), in body coordinates. A motion
vector is (omega, v), a force (n, f). Body i's frame follows its parent's by the fixed transform (R0, p0)
and the joint's motion about (revolute) or along (prismatic) the unit axis a; with E = R^T the rotation
from the parent's coordinates into the body's and p the body origin in the parent's coordinates,
``X = [[E, 0], [-E [p]x, E]]`` maps parent motion vectors into the body's, and X^T body forces into the
parent's. The motion subspace is S = (a, 0) or (0, a). The spatial inertia about the body origin, of mass m,
centre of mass c and rotational inertia Ic about it, is ``[[Ic + m [c]x [c]x^T, m [c]x], [m [c]x^T, m 1]]``.
Gravity enters as the base's acceleration -g. A rotor's reflected inertia Jm G^2 (the armature) adds
to the joint's diagonal of M.

* RNEA (inverse dynamics): ``tau = M(q) qdd + C(q, qd) qd + G(q)``, one forward and one backward pass.
* ABA (forward dynamics): ``qdd`` from tau, three passes, O(n); no matrix is inverted.
* M(q): n RNEA passes with unit accelerations, no velocity and no gravity; G(q) = RNEA(q, 0, 0).
* C(q, qd) = (1/2) d(C qd)/d qd (casadi's forward derivative): h = C qd is quadratic in qd,
  h_i = sum_jk c_ijk qd_j qd_k with the Christoffel symbols c_ijk symmetric in (j, k), so this is
  exactly the Christoffel matrix of eq. (1), with M' - 2 C skew-symmetric.
* Energy: qd^T M qd / 2 and V = -sum_i m_i g . p_ci (the centres of mass in the base frame).

Bodies on fixed joints (and joints locked by the reader) are first merged into the moving body they ride
on (the parallel-axis theorem, in float64), so that each pass runs over the moving joints only; bodies
before the first moving joint do not move and do not enter.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from types import MappingProxyType
from typing import Any

import casadi as ca
import numpy as np

from .chain import IDENTITY, Chain, compose_bodies, matmul, matvec

__all__ = ["RigidBody", "moving_bodies", "recursive_functions", "RECURSIVE_VERSION", "BODY_PARAMETERS",
           "body_parameters", "spatial_inertia"]

#: Bumped whenever the construction below changes (part of the functions' key).
RECURSIVE_VERSION = "2"


@dataclass(frozen=True)
class RigidBody:
    """One moving joint and everything rigidly attached to its body (float64, SI units).

    ``R0`` (3 x 3) and ``p0`` (m) place the joint frame in the parent body's frame; ``axis`` is the unit
    axis; ``mass`` (kg), ``com`` (m, body frame) and ``Ic`` (kg m^2, about the centre of mass, body axes)
    describe the merged body; ``armature`` is Jm G^2 (kg m^2, or kg for a prismatic joint).
    """

    kind: str
    R0: np.ndarray
    p0: np.ndarray
    axis: np.ndarray
    mass: float
    com: np.ndarray
    Ic: np.ndarray
    armature: float


def _floats(v: Any) -> np.ndarray:
    return np.array([[float(x) for x in row] for row in v] if isinstance(v[0], tuple) else [float(x) for x in v])


def _tensor(i6: Any) -> np.ndarray:
    ixx, iyy, izz, ixy, iyz, ixz = (float(x) for x in i6)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def moving_bodies(chain: Chain) -> tuple[RigidBody, ...]:
    """The chain's moving joints with every fixed body merged into the moving body it rides on.

    The fixed transforms and the composition (:func:`~exo_design.model.chain.compose_bodies`) are exact, in the
    chain's fractions, as the URDF reader's lumping is; the bodies are rounded to float64 once, at the end.
    """
    zero = (Fraction(0),) * 3
    groups: list[tuple[Any, list[tuple], tuple, tuple]] = []  # (moving body, its parts, R0, p0)
    # the fixed transform accumulated since the last moving body (its frame -> the next joint frame)
    R_acc, p_acc = IDENTITY, zero
    for b in chain.bodies:
        R_b = matmul(R_acc, b.rotation)
        p_b = tuple(a + d for a, d in zip(p_acc, matvec(R_acc, b.origin), strict=True))
        if b.joint == "fixed":
            R_acc, p_acc = R_b, p_b
            if groups and (b.mass > 0 or any(b.inertia)):
                groups[-1][1].append((b.mass, b.com, b.inertia, R_acc, p_acc))
            continue
        groups.append((b, [(b.mass, b.com, b.inertia, IDENTITY, zero)], R_b, p_b))
        R_acc, p_acc = IDENTITY, zero
    out = []
    for b, parts, R0, p0 in groups:
        mass, com, i6 = compose_bodies(parts) if len(parts) > 1 else (b.mass, b.com, b.inertia)
        out.append(RigidBody(kind=b.joint, R0=_floats(R0), p0=_floats(p0), axis=_floats(b.axis), mass=float(mass),
                             com=_floats(com), Ic=_tensor(i6), armature=float(b.motor_inertia * b.gear_ratio**2)))
    return tuple(out)


def _skew(v: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def _rot(axis: np.ndarray, q: ca.SX) -> ca.SX:
    """Rodrigues: c I + s [a]x + (1 - c) a a^T."""
    a = ca.DM(axis)
    c, s = ca.cos(q), ca.sin(q)
    return c * ca.DM.eye(3) + s * _skew(a) + (1 - c) * ca.mtimes(a, a.T)


class _Motion:
    """A spatial motion vector (w, v), and forces (n, f) in the same shape."""

    __slots__ = ("a", "b")

    def __init__(self, a: ca.SX, b: ca.SX) -> None:
        self.a, self.b = a, b

    def __add__(self, o: _Motion) -> _Motion:
        return _Motion(self.a + o.a, self.b + o.b)


def _cross_motion(v: _Motion, m: _Motion) -> _Motion:
    """v x m for motion vectors: (w x mw, w x mv + vv x mw)."""
    return _Motion(ca.cross(v.a, m.a), ca.cross(v.a, m.b) + ca.cross(v.b, m.a))


def _cross_force(v: _Motion, f: _Motion) -> _Motion:
    """v x* f for a force f = (n, f): (w x n + vv x f, w x f)."""
    return _Motion(ca.cross(v.a, f.a) + ca.cross(v.b, f.b), ca.cross(v.a, f.b))


class _Transform:
    """X = [[E, 0], [-E [p]x, E]]: E rotates parent coordinates into the body's, p the body origin (parent)."""

    __slots__ = ("E", "p")

    def __init__(self, E: ca.SX, p: ca.SX) -> None:
        self.E, self.p = E, p

    def motion(self, m: _Motion) -> _Motion:
        """X m."""
        return _Motion(ca.mtimes(self.E, m.a), ca.mtimes(self.E, m.b - ca.cross(self.p, m.a)))

    def force_back(self, f: _Motion) -> _Motion:
        """X^T f: a body force in the parent's coordinates."""
        fa, fb = ca.mtimes(self.E.T, f.a), ca.mtimes(self.E.T, f.b)
        return _Motion(fa + ca.cross(self.p, fb), fb)


class _Inertia:
    """The spatial inertia of a body about its origin, applied to motion vectors."""

    __slots__ = ("I", "c", "m")

    def __init__(self, body: RigidBody) -> None:
        c = body.com
        self.m = body.mass
        self.c = ca.DM(c)
        self.I = ca.DM(body.Ic + body.mass * (float(c @ c) * np.eye(3) - np.outer(c, c)))  # about the origin

    def __call__(self, v: _Motion) -> _Motion:
        # (I_o w + m c x v, m v - m c x w)
        return _Motion(ca.mtimes(self.I, v.a) + self.m * ca.cross(self.c, v.b),
                       self.m * v.b - self.m * ca.cross(self.c, v.a))  # fmt: skip

#: A body's inertial parameters, ten per moving body: the mass (kg), the first moment m c in the body's frame (kg m)
#: and the inertia about the body's origin (kg m^2). The dynamics are linear in them.
BODY_PARAMETERS = ("m", "hx", "hy", "hz", "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz")


def body_parameters(bodies: tuple[RigidBody, ...]) -> np.ndarray:
    """The bodies' :data:`BODY_PARAMETERS`, body by body (10 n)."""
    out = []
    for b in bodies:
        c = b.com
        Io = b.Ic + b.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))
        out.append([b.mass, *(b.mass * c), Io[0, 0], Io[1, 1], Io[2, 2], Io[0, 1], Io[1, 2], Io[0, 2]])
    return np.array(out, dtype=float).reshape(-1)


def spatial_inertia(pi: ca.SX) -> Any:
    """The spatial inertia of parameters pi (:data:`BODY_PARAMETERS`): a motion v to (I_o w + h x v, m v - h x w),
    for :func:`rnea`'s ``inertia``."""
    m, h = pi[0], pi[1:4]
    I = ca.vertcat(ca.horzcat(pi[4], pi[7], pi[9]), ca.horzcat(pi[7], pi[5], pi[8]), ca.horzcat(pi[9], pi[8], pi[6]))
    return lambda v: _Motion(ca.mtimes(I, v.a) + ca.cross(h, v.b), m * v.b - ca.cross(h, v.a))


def _transforms(bodies: tuple[RigidBody, ...], q: ca.SX) -> list[_Transform]:
    out = []
    for i, b in enumerate(bodies):
        if b.kind == "revolute":
            R = ca.mtimes(ca.DM(b.R0), _rot(b.axis, q[i]))
            p = ca.DM(b.p0)
        else:
            R = ca.DM(b.R0)
            p = ca.DM(b.p0) + ca.mtimes(ca.DM(b.R0), ca.DM(b.axis)) * q[i]
        out.append(_Transform(R.T, p))
    return out


def _subspace(b: RigidBody, x: ca.SX) -> _Motion:
    a = ca.DM(b.axis) * x
    z = ca.SX.zeros(3, 1)
    return _Motion(a, z) if b.kind == "revolute" else _Motion(z, a)


def _project(b: RigidBody, f: _Motion) -> ca.SX:
    """S^T f."""
    return ca.dot(ca.DM(b.axis), f.a if b.kind == "revolute" else f.b)


def rnea(bodies: tuple[RigidBody, ...], gravity: np.ndarray, q: ca.SX, qd: ca.SX, qdd: ca.SX,
         *, with_gravity: bool = True, inertia: Any = None) -> ca.SX:  # fmt: skip
    """Inverse dynamics, tau = M qdd + C qd + G (N m), by the recursive Newton-Euler algorithm.

    ``inertia``, when given, holds per body the map of a motion to its momentum (the body's spatial inertia), in
    place of the body's own numbers: symbolic inertial parameters (:mod:`exo_design.patient.wearer`).
    """
    n = len(bodies)
    X = _transforms(bodies, q)
    zero = ca.SX.zeros(3, 1)
    v = _Motion(zero, zero)
    a = _Motion(zero, -ca.DM(gravity) if with_gravity else zero)
    forces = []
    for i, b in enumerate(bodies):
        vJ = _subspace(b, qd[i])
        v = X[i].motion(v) + vJ
        a = X[i].motion(a) + _subspace(b, qdd[i]) + _cross_motion(v, vJ)
        inert = _Inertia(b) if inertia is None else inertia[i]
        forces.append(inert(a) + _cross_force(v, inert(v)))
    tau = [None] * n
    for i in range(n - 1, -1, -1):
        tau[i] = _project(bodies[i], forces[i]) + bodies[i].armature * qdd[i]
        if i > 0:
            forces[i - 1] = forces[i - 1] + X[i].force_back(forces[i])
    return ca.vertcat(*tau)


def _sym6(I: ca.SX) -> ca.SX:
    return 0.5 * (I + I.T)


def aba(bodies: tuple[RigidBody, ...], gravity: np.ndarray, q: ca.SX, qd: ca.SX, tau: ca.SX) -> ca.SX:
    """Forward dynamics, qdd = M^-1 (tau - C qd - G) (rad/s^2), by the articulated-body algorithm."""
    n = len(bodies)
    X = _transforms(bodies, q)
    zero = ca.SX.zeros(3, 1)
    # 6 x 6 forms for the articulated inertias: motion vectors stacked as (w; v)
    Xm, S, IA, pA, c = [], [], [], [], []
    v = _Motion(zero, zero)
    for i, b in enumerate(bodies):
        E, p = X[i].E, X[i].p
        Xm.append(ca.vertcat(ca.horzcat(E, ca.SX.zeros(3, 3)), ca.horzcat(-ca.mtimes(E, _skew(p)), E)))
        s = ca.vertcat(ca.DM(b.axis), ca.DM.zeros(3)) if b.kind == "revolute" else ca.vertcat(ca.DM.zeros(3),
                                                                                                 ca.DM(b.axis))
        S.append(s)
        vJ = _subspace(b, qd[i])
        v = X[i].motion(v) + vJ
        cm = _cross_motion(v, vJ)
        c.append(ca.vertcat(cm.a, cm.b))
        inert = _Inertia(b)
        mc = inert.m * _skew(inert.c)
        IA.append(ca.SX(ca.vertcat(ca.horzcat(inert.I, mc), ca.horzcat(mc.T, inert.m * ca.DM.eye(3)))))
        pf = _cross_force(v, inert(v))
        pA.append(ca.vertcat(pf.a, pf.b))
    U, D, u = [None] * n, [None] * n, [None] * n
    for i in range(n - 1, -1, -1):
        U[i] = ca.mtimes(IA[i], S[i])
        D[i] = ca.dot(S[i], U[i]) + bodies[i].armature
        u[i] = tau[i] - ca.dot(S[i], pA[i])
        if i > 0:
            Ia = IA[i] - ca.mtimes(U[i], U[i].T) / D[i]
            pa = pA[i] + ca.mtimes(Ia, c[i]) + U[i] * (u[i] / D[i])
            IA[i - 1] = _sym6(IA[i - 1] + ca.mtimes(ca.mtimes(Xm[i].T, Ia), Xm[i]))
            pA[i - 1] = pA[i - 1] + ca.mtimes(Xm[i].T, pa)
    a = ca.vertcat(ca.DM.zeros(3), -ca.DM(gravity))
    qdd = [None] * n
    for i in range(n):
        ap = ca.mtimes(Xm[i], a) + c[i]
        qdd[i] = (u[i] - ca.dot(U[i], ap)) / D[i]
        a = ap + S[i] * qdd[i]
    return ca.vertcat(*qdd)


def _potential(bodies: tuple[RigidBody, ...], gravity: np.ndarray, q: ca.SX, moments: Any = None) -> ca.SX:
    """V = -sum g . (m_i p_i + R_i h_i) (J): the bodies' origins p_i and rotations R_i in the base frame, their
    masses m_i and first moments h_i = m_i c_i in their frames (``moments``: per body (m_i, h_i), else the body's
    own numbers)."""
    R, p = ca.DM.eye(3), ca.DM.zeros(3)
    V = 0
    for i, b in enumerate(bodies):
        Xi = _transforms((b,), q[i : i + 1])[0]
        p = p + ca.mtimes(R, Xi.p)
        R = ca.mtimes(R, Xi.E.T)
        m, h = (b.mass, ca.DM(b.mass * b.com)) if moments is None else moments[i]
        V = V - ca.dot(ca.DM(gravity), m * p + ca.mtimes(R, h))
    return V


_built: dict[str, Mapping[str, ca.Function]] = {}


def _functions(chain: Chain) -> Mapping[str, ca.Function]:
    bodies = moving_bodies(chain)
    n = len(bodies)
    g = np.array([float(x) for x in chain.gravity])
    q, qd, qdd, tau = (ca.SX.sym(name, n) for name in ("q", "qd", "qdd", "tau"))
    p = ca.SX.sym("p", 0)
    zero = ca.SX.zeros(n, 1)
    tau_id = rnea(bodies, g, q, qd, qdd)
    G = rnea(bodies, g, q, zero, zero)
    h = rnea(bodies, g, q, qd, zero)
    cols = [rnea(bodies, g, q, zero, ca.DM.eye(n)[:, j], with_gravity=False) for j in range(n)]
    M = ca.horzcat(*cols)
    M = 0.5 * (M + M.T)
    C = 0.5 * ca.jacobian(h - G, qd)
    kinetic = 0.5 * ca.dot(qd, ca.mtimes(M, qd))
    V = _potential(bodies, g, q)
    # dense outputs: the evaluators read every entry (a structural zero, as of a locked AKB joint, stays a 0.0)
    M, C, G, tau_id, kinetic, V = (ca.densify(x) for x in (M, C, G, tau_id, kinetic, V))
    qdd_fd = ca.densify(aba(bodies, g, q, qd, tau))
    opts = {"cse": True}
    f = {
        "inertia": ca.Function("inertia", [q, p], [M], ["q", "p"], ["M"], opts),
        "coriolis": ca.Function("coriolis", [q, qd, p], [C], ["q", "qd", "p"], ["C"], opts),
        "gravload": ca.Function("gravload", [q, p], [G], ["q", "p"], ["G"], opts),
        "fdyn": ca.Function("fdyn", [q, qd, tau, p], [qdd_fd], ["q", "qd", "tau", "p"],
                            ["qdd"], opts),
        "rnea": ca.Function("rnea", [q, qd, qdd, p], [tau_id], ["q", "qd", "qdd", "p"], ["tau"], opts),
        "kinetic": ca.Function("kinetic", [q, qd, p], [kinetic], ["q", "qd", "p"], ["T"], opts),
        "potential": ca.Function("potential", [q, p], [V], ["q", "p"], ["V"], opts),
        "energy": ca.Function("energy", [q, qd, p], [kinetic + V], ["q", "qd", "p"], ["E"], opts),
    }
    return MappingProxyType(f)


def recursive_functions(chain: Chain) -> tuple[str, Mapping[str, ca.Function]]:
    """The key and the casadi Functions of a chain by the recursive algorithms (module docstring).

    The same names and inputs as a compiled symbolic model (:data:`~exo_design.model.compiled.FUNCTION_INPUTS`,
    ``p`` empty), and ``rnea`` (q, qd, qdd, p) -> tau. The key hashes the chain's numbers, this module's
    version and casadi's.
    """
    fp = chain.fingerprint()
    key = hashlib.sha256(f"recursive:{RECURSIVE_VERSION}:{ca.__version__}:{fp}".encode()).hexdigest()
    if key not in _built:
        if len(_built) > 32:
            _built.clear()
        _built[key] = _functions(chain)
    return key, _built[key]
