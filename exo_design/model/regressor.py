"""The model linear in its parameters: Y(q, qd, qd_r, qdd_r) pi + k = M(q) qdd_r + C(q, qd) qd_r + G(q).

Slotine and Li's adaptive law (:mod:`exo_design.control.slotine_li`) needs the dynamics as a regressor Y (N m per
unit of each parameter) times a parameter vector pi, with the reference velocity qd_r and acceleration qdd_r in
place of qd and qdd. Two routes, by the model's kind:

* an explicit form (``full``, ``paper``, ``printed``, and a wearer carried by one) is linear in its constants ``p``
  (the Armstrong-Khatib-Burdick constants I1 ... g5, and a wearer's inertial parameters): Y = d(M qdd_r + C qd_r
  + G)/dp (casadi's exact Jacobian), pi = p, and k = 0. A form that is not linear in p is refused;
* a chain by the recursive algorithms (``links``, a URDF) is linear in each moving body's ten inertial
  parameters (:data:`~exo_design.model.recursive.BODY_PARAMETERS`: m, the first moment m c in the body's frame,
  the inertia about its origin): the recursive Newton-Euler pass on symbolic parameters gives M qdd_r + G and
  h = C(q, qd) qd, and C(q, qd) qd_r = (1/2) dh/dqd . qd_r (h is quadratic in qd with symmetric Christoffel
  symbols, :mod:`exo_design.model.recursive`); Y is their Jacobian in pi, and k = J_m G^2 qdd_r holds the
  rotors' reflected inertia (a known constant, not a body parameter).

Y is exact, not fitted: M qdd_r + C qd_r + G - (Y pi + k) is zero to rounding (tests/test_control.py checks it, and
compares the chain's Y with Pinocchio's ``computeJointTorqueRegressor``).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from ..errors import ModelError

__all__ = ["regressor", "regressor_products"]

_built: dict[Any, tuple[ca.Function, np.ndarray, ca.Function]] = {}


def regressor(model: Any) -> tuple[ca.Function, np.ndarray]:
    """(Y, pi) of ``model`` (the module docstring).

    Returns
    -------
    Y : casadi.Function
        (q, qd, qd_r, qdd_r) -> (Y, k): Y (n x len(pi), N m per unit parameter) and k (n, N m).
    pi : numpy.ndarray
        The model's own parameters (its constants, or the bodies' inertial parameters).
    """
    f, pi, _ = _build(model)
    return f, pi


def regressor_products(model: Any) -> tuple[ca.Function, np.ndarray]:
    """The products an adaptive law needs, without forming Y: (q, qd, qd_r, qdd_r, p, s) -> (Y p + k, Y^T s).

    Y p + k is the dynamics with the parameters p (the model is linear in them), and Y^T s the gradient of
    s . (Y p + k) in p (reverse mode, one sweep): the same numbers as :func:`regressor`'s Y, at the cost of a few
    evaluations of the dynamics rather than of its whole Jacobian. ``pi`` as :func:`regressor`'s.
    """
    _, pi, g = _build(model)
    return g, pi


def _build(model: Any) -> tuple[ca.Function, np.ndarray, ca.Function]:
    key = (model.compiled.key, tuple(np.asarray(model.p, dtype=float)), id(model.links))
    hit = _built.get(key)
    if hit is None:
        hit = _chain(model) if model.p.size == 0 and model.links is not None else _explicit(model)
        if len(_built) > 16:
            _built.clear()
        _built[key] = hit
    return hit


def _products(q: Any, qd: Any, qd_r: Any, qdd_r: Any, p: Any, tau: Any) -> ca.Function:
    s = ca.SX.sym("s", q.shape[0])
    return ca.Function("regressor_products", [q, qd, qd_r, qdd_r, p, s], [tau, ca.gradient(ca.dot(s, tau), p)],
                       ["q", "qd", "qd_r", "qdd_r", "p", "s"], ["Ypk", "YTs"], {"cse": True})  # fmt: skip


def _explicit(model: Any) -> tuple[ca.Function, np.ndarray, ca.Function]:
    n, k = model.n_joints, model.p.size
    q, qd, qd_r, qdd_r = (ca.SX.sym(s, n) for s in ("q", "qd", "qd_r", "qdd_r"))
    p = ca.SX.sym("p", k)
    tau = (ca.mtimes(model.function("inertia")(q, p), qdd_r) + ca.mtimes(model.function("coriolis")(q, qd, p), qd_r)
           + model.function("gravload")(q, p))  # fmt: skip
    Y = ca.jacobian(tau, p)
    if k == 0 or ca.depends_on(Y, p):
        raise ModelError(f"model form {model.form!r} is not linear in its constants: it has no regressor (expected "
                         "an explicit form, or an arm by the recursive algorithms)")  # fmt: skip
    known = ca.substitute(tau, p, ca.DM.zeros(k))
    f = ca.Function("regressor", [q, qd, qd_r, qdd_r], [ca.densify(Y), ca.densify(known)],
                    ["q", "qd", "qd_r", "qdd_r"], ["Y", "k"], {"cse": True})  # fmt: skip
    return f, np.asarray(model.p, dtype=float).copy(), _products(q, qd, qd_r, qdd_r, p, tau)


def _chain(model: Any) -> tuple[ca.Function, np.ndarray, ca.Function]:
    from .chain import chain_of
    from .recursive import body_parameters, moving_bodies, rnea, spatial_inertia

    chain = chain_of(model.links)
    bodies = moving_bodies(chain)
    n, g = len(bodies), np.array([float(x) for x in chain.gravity])
    q, qd, qd_r, qdd_r = (ca.SX.sym(s, n) for s in ("q", "qd", "qd_r", "qdd_r"))
    pi = ca.SX.sym("pi", 10 * n)
    inertia = [spatial_inertia(pi[10 * i : 10 * i + 10]) for i in range(n)]
    zero = ca.SX.zeros(n, 1)
    mg = rnea(bodies, g, q, zero, qdd_r, inertia=inertia)  # M qdd_r + G, with the rotors' J_m G^2 qdd_r
    h = rnea(bodies, g, q, qd, zero, with_gravity=False, inertia=inertia)  # C(q, qd) qd
    tau = mg + 0.5 * ca.jtimes(h, qd, qd_r)  # + C(q, qd) qd_r
    Y = ca.jacobian(tau, pi)
    known = ca.substitute(tau, pi, ca.DM.zeros(10 * n))  # the rotors' term
    f = ca.Function("regressor", [q, qd, qd_r, qdd_r], [ca.densify(Y), ca.densify(known)],
                    ["q", "qd", "qd_r", "qdd_r"], ["Y", "k"], {"cse": True})  # fmt: skip
    return f, body_parameters(bodies), _products(q, qd, qd_r, qdd_r, pi, tau)
