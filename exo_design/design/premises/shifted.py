"""Premises about the loop's moving equilibrium: the fault's term along Mh^-1 tau_ff, its rate, and the residual.

With x = q_d - q, the law tau = Mh (qdd_d - u) + Hh(qd_hat) + Gh and a scalar effectiveness rho,

    x2' = rho Gamma u + delta,   Gamma = M^-1 Mh,   delta = M^-1 (tau_ff(q, qd) - rho tau_ff^(q, qd_hat) + tau_f),

with tau_ff = M qdd_d + H(qd) + G the plant's and tau_ff^ = Mh qdd_d + Hh(.) + Gh the controller's (H(w) the
velocity torque C(q, w) w, quadratic in w). Its value at the reference rates (qd = qd_hat = qd_d, at the arm's
own q) is

    delta_0 = M^-1 (tau_ff0 - rho tau_ff0^),        tau_ff0 = M qdd_d + H(qd_d) + G,

and the loop's equilibrium for a frozen delta_0 (:mod:`exo_design.design.lmi.shifted`) is xi* = zeta kron s with

    s = (rho Gamma)^-1 delta_0 = Mh^-1 Y(rho),      Y(rho) = tau_ff0 / rho - tau_ff0^,

an exactly known direction up to the plant's constants and one uncertain scalar 1/rho. At xi*, u = -s and the
computed torque is exactly tau_ff0 / rho: each joint carries its own holding torque
(:mod:`.feasibility`), never another joint's.

This module bounds, over the region's q box, its reference bounds, every plant of the constants' box and both ends
of rho (s is affine in 1/rho, so each norm below is convex in it and largest at an end):

* ``S``: sup ||s|| (rad/s^2), the equilibrium's size;
* ``hop``: sup ||Mh^-1 tau_ff0|| (rad/s^2): a step of rho from rho_a to rho_b moves s by (1/rho_b - 1/rho_a)
  Mh^-1 tau_ff0;
* ``sigma``: sup ||s'|| (rad/s^3) while rho is constant. From Mh s = Y, s' = Mh^-1 (Y' - Mh' s) with
  Y' = sum_k d_k Y qd_k + Y_M qddd_d + 2 Y_H(qd_d, qdd_d) and ||qd|| <= qd_max + x2_max:
  ``sigma = (T_M a + T_H v^2 + T_G + T_Mh S)(v + x2) + N_M j + 2 N_H v a`` (v, a, j the bounds on ||qd_d||,
  ||qdd_d||, ||qddd_d||; N the suprema of ||Mh^-1 Y_part||; T those of the Frobenius norm of Mh^-1 times the
  Jacobian tensor [d_k Y_part]_k, from the exact derivative tables (:func:`~.tables._derivative`), and T_Mh that
  of Mh^-1 [d_k Mh]_k; the velocity tensor's T_H at first order over a cell, :func:`_jacobian_sup`);
* the residual's rates (and, from the terms' rows, each joint's: ``c_x_joint_j``, ``c_e_joint_j``,
  ``gamma_joint_j``, the rows' norms of the same parts): delta - delta_0 = M^-1 (H(qd) - H(qd_d))
  - rho M^-1 (Hh(qd_hat) - Hh(qd_d)) + M^-1 tau_f, with qd = qd_d - x2 and qd_hat = qd_d - x2 + e2, is at most
  ``c_x ||x2|| + c_e ||e2|| + v_r`` (bilinear differences H(a) - H(b) = H(a - b, a + b)); the command's gain
  perturbation rho (Gamma - I) u is at most ``gamma ||u||``.

Suprema through Mh(q)^-1 (the controller's nominal inertia) are :func:`~.grid._abs_sum`'s; the constants' box is
its signed sum, added to the nominal part's supremum (once per part, scaled by 1/rho). The velocity tensor's
Jacobian (n^4 entries) is bounded by its exact node value plus, over a cell, the first-order remainder
sum_l h_l sup ||d_k d_l f|| with ||d_k d_l f|| <= alpha_kl + beta_kl sup ||f|| (:func:`~.grid._through`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ...errors import ComputationError
from .grid import _abs_sum, _columns, _Grid, _through, _unit_pieces
from .region import GRID_NODES, SAFETY, PlantSet, Region
from .tables import _derivative, _stack, _Table


def _jacobian_sup(grid: _Grid, inv: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float], tab: _Table,
                  w: np.ndarray, n: int) -> float:  # fmt: skip
    """sup over the q box of the Frobenius norm of the tensor [d_k f]_k, f = Mh^-1 W (W = ``tab`` with weights w).

    Exact at the nodes (:func:`~.grid._through`); over a cell each d_k f moves by at most
    sum_l h_l (alpha_kl + beta_kl F), F a bound on sup ||f||_F (module docstring).
    """
    Minv, dM, L1M, B2M, m0 = inv
    idx, F, dF, B2W, L1W = grid.taylor_entries(tab, w)
    if not (F.any() or dF.any()) or not grid.active:
        return 0.0
    _, W, dW = _columns(idx, F, dF, tab.coef.shape[1], n)  # the untouched columns of f are zero: no norm's part
    f, df, s_a, s_b = _through(grid, Minv, dM, L1M, B2M, m0, W, dW, L1W, B2W, n)
    P = grid.P
    fl = f.reshape(P, -1)
    dfl = df.reshape(len(grid.active), P, -1)
    # sup ||f||_F: the node value plus h_k ||d_k f|| and the remainder s_a + s_b F (the fixed point of _composite)
    norms = np.sqrt((dfl**2).sum(axis=2))  # (n_active, P)
    lin_F = float((np.sqrt((fl**2).sum(axis=1)) + grid.h @ norms).max())
    F_sup = (lin_F + s_a) / (1.0 - s_b)
    alpha = m0 * (B2W + m0 * (np.outer(L1M, L1W) + np.outer(L1W, L1M)))
    beta = m0 * (B2M + 2.0 * m0 * np.outer(L1M, L1M))
    col = (alpha + beta * F_sup) @ grid.h  # per active k: sum_l h_l sup ||d_k d_l f||
    node = np.sqrt((norms**2).sum(axis=0)).max()
    return float(node + np.linalg.norm(col))


def shift_bounds(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES, setup: dict | None = None,
                 terms: Mapping[str, float] | None = None) -> dict[str, float]:  # fmt: skip
    """The moving equilibrium's bounds and the residual's rates (module docstring), each inflated by SAFETY.

    Parameters
    ----------
    region, pset
        The region (its ``qddd_max``, the reference's jerk bound, is required) and the plant set.
    setup
        :func:`~.derive._setup`'s grid and tables (built here when absent).
    terms
        The derived premises' terms (``eta_plant``, ``eta_controller``, ``D``, ``friction``): the residual's rates
        are drawn from them when given.

    Returns
    -------
    dict
        ``S``, ``hop`` (rad/s^2), ``sigma`` (rad/s^3), the parts ``N_M``, ``N_H``, ``N_G``, ``T_M``, ``T_H``,
        ``T_G`` at the worse end of rho, ``T_Mh``, ``lambda_min_Mh`` (kg m^2) and, with ``terms``, ``c_x``,
        ``c_e`` (1/s), ``v_r`` (rad/s^2), ``gamma`` and per joint ``c_x_joint_j``, ``c_e_joint_j``, ``gamma_joint_j``;
        always per joint ``S_joint_j``, ``sigma_joint_j``, ``hop_joint_j``.

    Raises
    ------
    ComputationError
        When the region has no jerk bound, Mh is not bounded away from singular over the box, or a bound is not
        finite.
    """
    from .derive import _setup

    if region.qddd_max is None:
        raise ComputationError("cannot bound the moving equilibrium's rate: the region gives no jerk bound "
                               "(premises.qddd_max, rad/s^3)")  # fmt: skip
    st = setup or _setup(region, pset, nodes)
    n, T, Th, grid, w0, wh, dK = (st[k] for k in ("n", "T", "Th", "grid", "w0", "wh", "dK"))
    P = grid.P
    Mh0, dMh, B2Mh, L1Mh = grid.taylor(Th["M"], wh)
    lam = grid.inf_eig(Mh0, dMh, B2Mh, n)
    if not lam > 0:
        raise ComputationError(f"cannot bound terms through Mh(q)^-1: lambda_min(Mh) is not bounded away from 0 over "
                               f"the box (bound {lam:.4g})")  # fmt: skip
    mh = 1.0 / lam
    Mhinv = np.linalg.inv(0.5 * (Mh0.reshape(P, n, n) + np.swapaxes(Mh0.reshape(P, n, n), 1, 2)))
    inv = (Mhinv, dMh, L1Mh, B2Mh, mh)
    shapes = {"M": ((n, n), "2"), "H": ((n * n * n,), "F"), "G": ((n,), "F")}

    def sup(parts: Sequence[tuple[_Table, np.ndarray]], name: str) -> np.ndarray:
        """The supremum of the norm and of each row's (n + 1 numbers: the whole first)."""
        shape, norm = shapes[name]
        whole, rows = _abs_sum(grid, Mhinv, dMh, L1Mh, B2Mh, mh, list(parts), shape, norm, n, rows=True)
        return np.concatenate([[whole], rows])

    V, A, X2, J = region.qd_max, region.qdd_max, region.x2_max, region.qddd_max
    out: dict[str, float] = {"lambda_min_Mh": lam}
    keys = ("M", "H", "G")
    weight = {"M": A, "H": V**2, "G": 1.0}  # what each part multiplies: ||qdd_d||, ||qd_d||^2, 1
    # the constants' box once per part, at its half-widths (a piece of Y(rho) is that piece / rho): the signed sum
    # through Mh^-1 and its Jacobian; every supremum below adds it to the nominal part's (the triangle inequality)
    box_N = {key: sup(_unit_pieces(T[key], dK), key) for key in keys}
    # Y(rho) = tau_ff0 / rho - tau_ff0^ per part: one table of both parts, weighted (1/rho, -1) (its basis at the
    # nodes is built once for both ends of rho)
    Y = {key: _stack(T[key], w0, Th[key], wh) for key in keys}
    # the rate's Jacobian terms: the exact derivative tables through Mh^-1 (second-order cells) for M and G; the
    # velocity tensor's (n^4 entries) at first order, its node Jacobians exact (:func:`_jacobian_sup`)
    D = {key: _derivative(Y[key], n) for key in ("M", "G")}
    dshape = {"M": ((n * n * n,), "F"), "G": ((n * n,), "F")}

    def dsup(parts: Sequence[tuple[_Table, np.ndarray]], key: str) -> np.ndarray:
        shape, norm = dshape[key]
        whole, rows = _abs_sum(grid, Mhinv, dMh, L1Mh, B2Mh, mh, list(parts), shape, norm, n, rows=True)
        return np.concatenate([[whole], rows])

    box_T = {key: dsup(_unit_pieces(_derivative(T[key], n), dK), key) for key in ("M", "G")}
    # the velocity tensor's Jacobian: its whole norm bounds every row
    box_T["H"] = np.full(n + 1, sum(_jacobian_sup(grid, inv, tab, wj, n) for tab, wj in _unit_pieces(T["H"], dK)))
    T_Mh = dsup([(_derivative(Th["M"], n), wh)], "M")  # sup ||Mh^-1 [d_k Mh]_k||_F, and per row
    out["T_Mh"] = float(T_Mh[0])
    # hop: sup ||Mh^-1 tau_ff0|| over the box (the plant's part alone: weights (1, 0))
    hop_rows = sum((sup([(Y[key], np.array([1.0, 0.0]))], key) + box_N[key]) * weight[key] for key in keys)
    out["hop"] = float(hop_rows[0])
    ends = []
    for rho in (pset.rho_min, pset.rho_max):
        part: dict[str, float] = {}
        wy = np.array([1.0 / rho, -1.0])
        for key in keys:
            part[f"N_{key}"] = sup([(Y[key], wy)], key) + box_N[key] / rho
            node = (np.full(n + 1, _jacobian_sup(grid, inv, Y[key], wy, n)) if key == "H"
                    else dsup([(D[key], wy)], key))  # fmt: skip
            part[f"T_{key}"] = node + box_T[key] / rho
        part["S"] = sum(part[f"N_{key}"] * weight[key] for key in keys)
        # s' = Mh^-1 (Y' - Mh' s): Y' = sum_k d_k Y qd_k + Y_M qddd_d + 2 Y_H(qd_d, qdd_d), ||qd|| <= V + X2 (row
        # by row, with ||s|| <= S whole)
        part["sigma"] = ((part["T_M"] * A + part["T_H"] * V**2 + part["T_G"] + T_Mh * part["S"][0]) * (V + X2)
                         + part["N_M"] * J + 2.0 * part["N_H"] * V * A)  # fmt: skip
        ends.append(part)
    worse = max(ends, key=lambda p: p["sigma"][0])  # the parts at the end of rho whose rate is the larger
    out.update({k: float(x[0]) for k, x in worse.items()})
    S_all, sig_all = np.maximum(ends[0]["S"], ends[1]["S"]), np.maximum(ends[0]["sigma"], ends[1]["sigma"])
    out["S"], out["sigma"] = float(S_all[0]), float(sig_all[0])
    for j in range(n):  # per joint: sup |s_j|, sup |s_j'| and the hop's row
        out[f"S_joint_{j + 1}"], out[f"sigma_joint_{j + 1}"] = float(S_all[1 + j]), float(sig_all[1 + j])
        out[f"hop_joint_{j + 1}"] = float(hop_rows[1 + j])
    if terms is not None:
        E, r_hi = region.e2_max, pset.rho_max
        eta, eta_h = terms["eta_plant"], terms["eta_controller"]
        out["c_e"] = r_hi * eta_h * (2.0 * V + X2 + E)
        out["c_x"] = eta * (2.0 * V + X2) + out["c_e"]
        out["v_r"] = terms["friction"] + terms.get("interaction", 0.0)
        out["gamma"] = r_hi * terms["D"]
        for j in range(1, n + 1):  # the same rates row by row (each at most the whole's), when the terms give rows
            if f"eta_plant_joint_{j}" not in terms:
                break
            ce_j = r_hi * terms[f"eta_controller_joint_{j}"] * (2.0 * V + X2 + E)
            out[f"c_e_joint_{j}"] = min(ce_j, out["c_e"])
            out[f"c_x_joint_{j}"] = min(terms[f"eta_plant_joint_{j}"] * (2.0 * V + X2) + ce_j, out["c_x"])
            out[f"gamma_joint_{j}"] = min(r_hi * terms[f"D_joint_{j}"], out["gamma"])
    for name, x in out.items():
        if not math.isfinite(x):
            raise ComputationError(f"cannot bound the term {name}: the bound is not finite")
    return {k: float(x) * (1.0 + SAFETY) for k, x in out.items()}


def shift_cached(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES,
                 terms: Mapping[str, float] | None = None) -> dict[str, float]:  # fmt: skip
    """:func:`shift_bounds`, cached on disk (``<cache>/premises``) under the derivation's key (the region, the plant
    set, the grid, the method and the package's source) and the terms it was given; a damaged entry is computed
    again, an unwritable cache tolerated."""
    import hashlib
    import json

    from ...cache import cache_dir, json_entry
    from .derive import _key

    tag = json.dumps(sorted((terms or {}).items()))
    key = hashlib.sha256((_key(region, pset, nodes) + tag).encode()).hexdigest()

    def read(d: dict) -> dict[str, float] | None:
        out = {str(k): float(v) for k, v in d.items()}
        return out if out and all(math.isfinite(v) and v >= 0 for v in out.values()) else None

    return json_entry(cache_dir() / "premises" / f"shift-{key}.json", read,
                      lambda: shift_bounds(region, pset, nodes=nodes, terms=terms))
