"""The derivation of c, v and gamma for a plant set over a region, and its cache."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict
from typing import Any

import numpy as np

from ...errors import ComputationError
from .feasibility import holding_need
from .grid import _abs_sum, _composite, _Grid, _unit_pieces
from .region import GRID_NODES, INVERSE_WEIGHT, SAFETY, DerivedPremises, PlantSet, Region
from .tables import _combine, _Table, _tables


def _setup(region: Region, pset: PlantSet, nodes: int, *, bilinear: bool = False) -> dict:
    """The grid over the region's q box and the plant set's tables, weights and constants (shared by the bounds);
    with ``bilinear`` the controller's tables carry its C's bilinear form B (:func:`.tables._tables`)."""
    from ...model.core import build_model
    from ...parameters import load_parameters

    n = len(region.q_min)
    T = _tables(pset.plant, n)
    Th = _tables(pset.controller, n, bilinear=True) if bilinear else T
    if pset.controller != pset.plant and not bilinear:
        Th = _tables(pset.controller, n)
    plant_params = load_parameters(which="corrected")
    ctrl = build_model(pset.controller)
    names = [s.name for s in build_model(pset.plant).sym.constants]
    K0 = np.array([plant_params.nominal[k] for k in names])
    dK = pset.tolerance * np.array([plant_params.tolerance[k] for k in names])
    Kh = np.array([ctrl.params.nominal[k] for k in names])
    w0, wh = np.concatenate([[1.0], K0]), np.concatenate([[1.0], Kh])
    curv = np.zeros(n)
    for tab, w in ((T["M"], w0), (T["G"], w0), (T["H"], w0), (Th["M"], wh), (Th["G"], wh), (Th["H"], wh)):
        coef = np.tensordot(w, tab.coef, axes=1)
        deg = tab.exps[:, 0::2] + tab.exps[:, 1::2]
        curv = np.maximum(curv, np.linalg.norm(np.abs(coef) @ deg**2, axis=0))
        if tab is T["M"]:  # the composites through M^-1 curve like 2 ||M^-1||^2 ||d_k M||^2
            curv = np.maximum(curv, np.linalg.norm(np.abs(coef) @ deg, axis=0) ** 2 * INVERSE_WEIGHT)
    grid = _Grid(region.q_min, region.q_max, curv, nodes)
    return {"n": n, "T": T, "Th": Th, "grid": grid, "w0": w0, "wh": wh, "dK": dK, "names": names, "K0": K0,
            "curvature": curv}


def holding_bounds(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES,
                   setup: dict | None = None) -> tuple[dict, ...]:  # fmt: skip
    """Per joint, the holding torque's numerator over ``region`` and ``pset`` (:func:`.feasibility.holding_need`),
    inflated by :data:`SAFETY` like every derived bound: ``{"bound": N m, "witness": {...}}``."""
    s = setup or _setup(region, pset, nodes)
    out = holding_need(s["grid"], s["T"], s["w0"], s["dK"], qd_max=region.qd_max, qdd_max=region.qdd_max,
                       friction=pset.friction + pset.interaction, names=s["names"], K0=s["K0"],
                       qd_joint=region.qd_joint_max, qdd_joint=region.qdd_joint_max)  # fmt: skip
    return tuple({"bound": h["bound"] * (1.0 + SAFETY), "witness": h["witness"]} for h in out)


def holding_wearers(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES,
                    setup: dict | None = None) -> tuple[tuple[dict, ...], dict[str, list[float]]]:  # fmt: skip
    """:func:`holding_bounds` over the plant set's box widened by the change of the constants that carries any
    wearer of ``pset.feasibility_wearers`` (:func:`.wearers.wearer_box`), and that change per constant."""
    from .wearers import wearer_box

    s = setup or _setup(region, pset, nodes)
    box = wearer_box(pset.feasibility_wearers, plant=pset.plant)
    shift = dict(zip(box.names, zip(box.low, box.high, strict=True), strict=True))
    lo = np.array([shift[k][0] for k in s["names"]])
    hi = np.array([shift[k][1] for k in s["names"]])
    K0 = s["K0"] + 0.5 * (lo + hi)
    dK = s["dK"] + 0.5 * (hi - lo)
    out = holding_need(s["grid"], s["T"], np.concatenate([[1.0], K0]), dK, qd_max=region.qd_max,
                       qdd_max=region.qdd_max, friction=pset.friction + pset.interaction, names=s["names"], K0=K0,
                       qd_joint=region.qd_joint_max, qdd_joint=region.qdd_joint_max)  # fmt: skip
    return (tuple({"bound": h["bound"] * (1.0 + SAFETY), "witness": h["witness"]} for h in out),
            {k: [float(a), float(b)] for k, a, b in zip(s["names"], lo, hi, strict=True)})  # fmt: skip


class _Inverse:
    """M(q)^-1 over the q box and the plant set: its nominal part on the grid, ``through`` (sup ||M0^-1 W|| and its
    rows) and ``box`` (what the constants' box adds), and the factors that carry a nominal term to the whole box:
    M^-1 = (I + M0^-1 dM)^-1 M0^-1, ||(I + M0^-1 dM)^-1|| <= ``shrink`` = 1 / (1 - eps_M), and per row
    row_j((I + X)^-1 Y) = Y_j - row_j(X (I + X)^-1 Y) with ||X (I + X)^-1|| <= ``corr`` = eps_M / (1 - eps_M)."""

    def __init__(self, st: dict, known: dict | None = None) -> None:
        """``known``: this box's ``lambda_min_M`` and ``eps_M`` from :func:`_geometry` (not recomputed)."""
        n, T, grid, w0, dK = (st[k] for k in ("n", "T", "grid", "w0", "dK"))
        P = grid.P
        M0, dM0, B2M, L1M = grid.taylor(T["M"], w0)
        lam0 = known["lambda_min_M"] if known else grid.inf_eig(M0, dM0, B2M, n)
        if not lam0 > 0:
            raise ComputationError("cannot bound the term M(q)^-1: lambda_min(M) is not bounded away from 0 over the "
                                   f"box (bound {lam0:.4g}); shrink q_min, q_max")  # fmt: skip
        self.lam0, self.m0, self.B2M = lam0, 1.0 / lam0, B2M
        self._args = (grid, np.linalg.inv(0.5 * (M0.reshape(P, n, n) + np.swapaxes(M0.reshape(P, n, n), 1, 2))),
                      dM0, L1M, B2M, self.m0)  # fmt: skip
        self._n, self._dK = n, dK
        self.eps_M = known["eps_M"] if known else self.box(T["M"], (n, n), "2")[0]  # sup ||M0^-1 dM||
        if not self.eps_M < 1:
            raise ComputationError(f"cannot bound the term M(q)^-1 over the plant set: the constants' box moves "
                                   f"M0^-1 M by {self.eps_M:.4g}, not below 1")  # fmt: skip
        self.shrink = 1.0 / (1.0 - self.eps_M)
        self.corr = self.eps_M * self.shrink

    def through(self, W: np.ndarray, dW: np.ndarray, B2W: np.ndarray, L1W: np.ndarray, shape: tuple[int, ...],
                norm: str) -> tuple[float, np.ndarray]:  # fmt: skip
        """sup_q ||M0(q)^-1 W(q)|| ("2": spectral norm of the n x n result; "F": Frobenius / Euclidean) and the
        supremum of each row's Euclidean norm."""
        return _composite(*self._args, W, dW, L1W, B2W, shape, norm, self._n, rows=True)

    def box(self, tab: _Table, shape: tuple[int, ...], norm: str,
            *extra: tuple[_Table, np.ndarray]) -> tuple[float, np.ndarray]:  # fmt: skip
        """sup ||M0^-1 (dF + extra)|| over the q box and the constants' box (dF: what the box adds to F), and per
        row."""
        pieces = [*extra, *_unit_pieces(tab, self._dK)]
        return _abs_sum(*self._args, pieces, shape, norm, self._n, rows=True)


def _geometry(st: dict, inv: _Inverse) -> dict:
    """The suprema over the q box that depend on the box, the forms and the constants' box alone (not on rho, the
    region's rates, the friction or the wearers): the inertia's (D before its factors), the gravity's box, the
    velocity tensors' (plant, with its box, and controller), and the controller's torque terms. Numbers and lists
    of numbers (JSON: the cache's entry reads back bit for bit)."""
    n, T, Th, grid, w0, wh = (st[k] for k in ("n", "T", "Th", "grid", "w0", "wh"))
    one = np.ones(1)
    Nt = _combine(Th["M"], wh, T["M"], w0)  # Mh - M0, as one trig polynomial (its terms cancel exactly)
    d0, d0_rows = inv.through(*grid.taylor(Nt, one), (n, n), "2")  # D0 = M0^-1 (Mh - M0) = M0^-1 Mh - I
    # D = M^-1 Mh - I = (I + M0^-1 dM)^-1 M0^-1 (Mh - M0 - dM): the nominal difference and the box together
    if inv.eps_M > 0:
        bx, bx_rows = inv.box(T["M"], (n, n), "2", (Nt, one))
        y, y_rows = min(d0 + inv.eps_M, bx), np.minimum(d0_rows + inv.eps_M, bx_rows)
    else:
        y, y_rows = d0, d0_rows
    g_box, g_box_rows = inv.box(T["G"], (n,), "F")
    e_nom, e_nom_rows = inv.through(*grid.taylor(T["H"], w0), (n * n * n,), "F")
    e_box, e_box_rows = inv.box(T["H"], (n * n * n,), "F")
    eh, eh_rows = inv.through(*grid.taylor(Th["H"], wh), (n * n * n,), "F")
    # The controller's torque, per joint, for the guarantee's check against the actuators' limits:
    # |tau_i| <= sup ||Mh_i,:|| ||qdd_d - u|| + sup ||Hh_i||_F ||qd_hat||^2 + sup |Gh_i| (nominal constants, exactly)
    torque = {}
    for name, (tab, shape) in {"Mh_row": (Th["M"], n), "Hh": (Th["H"], n * n), "Gh": (Th["G"], 1)}.items():
        F, dF, B2, _ = grid.taylor(tab, wh)
        for i in range(n):
            sel = slice(i * shape, (i + 1) * shape)
            torque[f"{name}_{i + 1}"] = grid.sup_norm(F[:, sel], dF[:, :, sel], B2, (shape,), "F")
            if name == "Mh_row":  # and each entry: sup |Mh_ij| (the peak route's torque, joint by joint)
                for j in range(n):
                    e = slice(i * n + j, i * n + j + 1)
                    torque[f"Mh_abs_{i + 1}_{j + 1}"] = grid.sup_norm(F[:, e], dF[:, :, e], B2, (1,), "F")
    out = {"lambda_min_M": inv.lam0, "eps_M": inv.eps_M, "y": y, "g_box": g_box, "e_nom": e_nom, "e_box": e_box,
           "eh": eh, "y_rows": y_rows, "g_box_rows": g_box_rows, "e_nom_rows": e_nom_rows, "e_box_rows": e_box_rows,
           "eh_rows": eh_rows, "torque": torque}  # fmt: skip
    return {k: (np.asarray(x, dtype=float).tolist() if isinstance(x, np.ndarray) else
                {a: float(b) for a, b in x.items()} if isinstance(x, dict) else float(x))
            for k, x in out.items()}  # fmt: skip


def _geometry_cached(region: Region, pset: PlantSet, nodes: int, compute: Any) -> dict:
    """:func:`_geometry` kept on disk (``<cache>/premises/geometry-<key>.json``) under what it depends on: the q box,
    the forms, the constants' box and the grid (and :func:`_hashed`'s parts)."""
    from ...cache import cache_dir, json_entry

    key = _hashed({"q_min": list(region.q_min), "q_max": list(region.q_max), "plant": pset.plant,
                   "controller": pset.controller, "tolerance": pset.tolerance, "nodes": nodes, "part": "geometry"},
                  pset)  # fmt: skip

    def read(d: dict) -> dict | None:
        ok = all(math.isfinite(float(d[k])) for k in ("lambda_min_M", "eps_M", "y", "g_box", "e_nom", "e_box", "eh"))
        return d if ok and all(math.isfinite(float(x)) for x in d["torque"].values()) else None

    return json_entry(cache_dir() / "premises" / f"geometry-{key}.json", read, compute)


def coriolis_bilinear(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES) -> dict[str, float | list[float]]:
    """Sound suprema over the region's q box and every plant of ``pset`` of ``||M(q)^-1 Ch(q, a) b|| / (||a|| ||b||)``
    (rad^-1: Ch the controller's C at its nominal constants, M the plant's), whole (``"bound"``) and row by row
    (``"rows"``): ``|(M^-1 Ch(q, a) b)_j| = |a^T (sum_i (M^-1)_ji B_i) b| <= ||sum_i (M^-1)_ji B_i||_F ||a|| ||b||``,
    B the bilinear table of :func:`.tables._tables`. The term a law pays when it applies Ch(q, v) w with w not v
    (sliding mode's C^(q, v) qd_r); inflated by :data:`SAFETY`."""
    st = _setup(region, pset, nodes, bilinear=True)
    inv = _Inverse(st)
    n = st["n"]
    b, rows = inv.through(*st["grid"].taylor(st["Th"]["B"], st["wh"]), (n * n * n,), "F")
    whole, per_row = inv.shrink * b, rows + inv.corr * b
    if not (math.isfinite(whole) and np.isfinite(per_row).all()):
        raise ComputationError("cannot bound the term M^-1 C^(q, a) b: the bound is not finite")
    up = 1.0 + SAFETY
    return {"bound": float(whole) * up, "rows": [float(min(x, whole)) * up for x in per_row]}


def derive_premises(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES,
                    share: bool = False) -> DerivedPremises:  # fmt: skip
    """Constants c, v, gamma that bound ||delta|| over ``region`` for every plant of ``pset`` (module docstring).

    With ``share``, the suprema over the q box that neither rho nor the rates, the friction or the wearers enter
    (:func:`_geometry`) are kept on disk and read back by every derivation on the same box, forms and constants'
    box: the same numbers, bit for bit.

    Raises
    ------
    ComputationError
        When a term cannot be bounded (the inertia may be singular over the box, a perturbation
        as large as the inertia itself, a non-finite bound), naming the term.
    """

    st = _setup(region, pset, nodes)
    n, T, Th, grid, w0, wh = (st[k] for k in ("n", "T", "Th", "grid", "w0", "wh"))
    made: list[_Inverse] = []

    def geometry() -> dict:
        made.append(_Inverse(st))
        return _geometry(st, made[0])

    geo = _geometry_cached(region, pset, nodes, geometry) if share else geometry()
    inv = made[0] if made else _Inverse(st, known=geo)
    through, m0, eps_M, shrink, corr = inv.through, inv.m0, inv.eps_M, inv.shrink, inv.corr
    lam0, P = inv.lam0, grid.P
    rows = {k: np.asarray(geo[k], dtype=float) for k in ("y_rows", "g_box_rows", "e_nom_rows", "e_box_rows",
                                                          "eh_rows")}  # fmt: skip

    one = np.ones(1)
    y, y_rows = geo["y"], rows["y_rows"]
    d, d_rows = shrink * y, y_rows + corr * y
    gravs = [through(*grid.taylor(_combine(Th["G"], r * wh, T["G"], w0), one), (n,), "F")
             for r in (pset.rho_min, pset.rho_max)]  # rho Gh - G0: convex in rho, so its ends  # fmt: skip
    g_box, g_box_rows = geo["g_box"], rows["g_box_rows"]
    g_glob = max(g for g, _ in gravs) + g_box
    g_rows = np.maximum(*(r for _, r in gravs)) + g_box_rows
    grav, grav_rows = shrink * g_glob, g_rows + corr * g_glob
    e_nom, e_box, eh = geo["e_nom"], geo["e_box"], geo["eh"]
    eta, eta_rows = shrink * (e_nom + e_box), rows["e_nom_rows"] + rows["e_box_rows"] + corr * (e_nom + e_box)
    eta_h, eta_h_rows = shrink * eh, rows["eh_rows"] + corr * eh
    m = shrink * m0  # sup ||M^-1|| over the plant set
    r_hi = pset.rho_max
    one_minus = max(abs(1.0 - pset.rho_min), abs(1.0 - pset.rho_max))
    V, E, X2 = region.qd_max, region.e2_max, region.x2_max
    fric = m * pset.friction * math.sqrt(n)
    wearer = m * pset.interaction * math.sqrt(n)  # the wearer's torques: ||M^-1 tau_h|| <= m sqrt(n) interaction
    c = r_hi * eta_h * (2.0 * (V + E) + X2) + eta * (2.0 * V + X2)
    v = (one_minus + r_hi * d) * region.qdd_max + r_hi * eta_h * (V + E) ** 2 + eta * V**2 + grav + fric + wearer
    gamma = r_hi * d
    terms = {"lambda_min_M": lam0, "inverse_inertia": m, "D": d, "eta_plant": eta, "eta_controller": eta_h,
             "gravity": grav, "friction": fric, "interaction": wearer, "inertia_box": eps_M,
             "qdd_term": (one_minus + r_hi * d) * region.qdd_max}  # fmt: skip
    # The same bound joint by joint: |delta_j| <= v_j + c_j (||x1|| + ||x2||) + gamma_j ||u|| (each row's norm of
    # every term; (1 - rho) qdd_d,j by the per-joint acceleration bound when the region gives one)
    A_j = (np.minimum(region.qdd_max, np.array(region.qdd_joint_max)) if region.qdd_joint_max is not None
           else np.full(n, region.qdd_max))  # fmt: skip
    c_rows = r_hi * eta_h_rows * (2.0 * (V + E) + X2) + eta_rows * (2.0 * V + X2)
    v_rows = (one_minus * A_j + r_hi * d_rows * region.qdd_max + r_hi * eta_h_rows * (V + E) ** 2 + eta_rows * V**2
              + grav_rows + fric + wearer)  # fmt: skip
    for j in range(n):
        terms[f"v_joint_{j + 1}"] = float(min(v_rows[j], v)) * (1.0 + SAFETY)
        terms[f"c_joint_{j + 1}"] = float(min(c_rows[j], c)) * (1.0 + SAFETY)
        terms[f"gamma_joint_{j + 1}"] = float(min(r_hi * d_rows[j], gamma)) * (1.0 + SAFETY)
        # the rows of the parts themselves, for the moving equilibrium's per-joint residual (.shifted)
        terms[f"D_joint_{j + 1}"] = float(min(d_rows[j], d))
        terms[f"eta_plant_joint_{j + 1}"] = float(min(eta_rows[j], eta))
        terms[f"eta_controller_joint_{j + 1}"] = float(min(eta_h_rows[j], eta_h))
    terms.update(geo["torque"])
    holding = holding_bounds(region, pset, setup=st)
    for i, h in enumerate(holding):
        terms[f"holding_{i + 1}"] = h["bound"]
    holding_w, box = (), None
    if pset.feasibility_wearers is not None:
        holding_w, box = holding_wearers(region, pset, setup=st)
        for i, h in enumerate(holding_w):
            terms[f"holding_wearers_{i + 1}"] = h["bound"]
    for name, x in {"c": c, "v": v, "gamma": gamma, **terms}.items():
        if not math.isfinite(x):
            raise ComputationError(f"cannot bound the term {name}: the bound is not finite")
    up = 1.0 + SAFETY
    info = {"nodes": int(P), "per_joint": [int(x) for x in grid.counts], "half_spacing": [float(h) for h in grid.half],
            "second_order_M": grid.second(inv.B2M)}  # fmt: skip
    return DerivedPremises(c=c * up, v=v * up, gamma=gamma * up, terms={k: float(x) for k, x in terms.items()},
                           grid=info, holding=tuple(holding), holding_wearers=tuple(holding_w),
                           wearer_box=box)  # fmt: skip


#: The derivation's method, in the cache key: raise it whenever the bounds' arithmetic changes.
METHOD = 9


def _hashed(parts: dict, pset: PlantSet) -> str:
    """SHA-256 of ``parts`` and what every derived bound also depends on: the package's version and source, the
    safety factor, the method, the plant set's model forms (their expressions' compiled keys) and the constants'
    table (nominal values and half-widths)."""
    from ...cache import code_key
    from ...model.core import build_model
    from ...parameters import load_parameters
    from ...version import __version__

    table = load_parameters(which="corrected")
    forms = {f: build_model(f).compiled.key for f in {pset.plant, pset.controller}}
    text = json.dumps({**parts, "version": __version__, "code": code_key(), "safety": SAFETY, "method": METHOD,
                       "forms": forms, "constants": [list(table.names), list(table.values), list(table.tolerances)]},
                      sort_keys=True)  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()


def _key(region: Region, pset: PlantSet, nodes: int) -> str:
    """Everything a derivation depends on: the region, the plant set and the grid (and :func:`_hashed`'s parts)."""
    from .section import plant_set_dict

    ps = plant_set_dict(pset)  # no population in the feasibility check: the key of the premises before it existed
    ps.pop("step_after", None)  # the fault's time enters no derivation
    if not ps["interaction"]:
        del ps["interaction"]  # no wearer's torques: the key of the premises derived before they existed
    rg = asdict(region)
    rg.pop("measurement_max", None)  # the measurement's error enters no derivation
    rg.pop("initial_x1_joint", None)  # nor the initial set's per-joint bounds
    if rg["range_of_motion"] is None:
        del rg["range_of_motion"]  # no wearer's ranges: the key of the premises derived before they existed
    return _hashed({"region": rg, "plant_set": ps, "nodes": nodes}, pset)


def derived_cached(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES) -> DerivedPremises:
    """:func:`derive_premises`, cached on disk (``<cache>/premises``) by the region, the plant set, the grid and the
    package version and source; a damaged entry is derived again, an unwritable cache tolerated."""
    from ...cache import cache_dir, json_entry

    def read(d: dict) -> DerivedPremises | None:
        out = DerivedPremises(c=float(d["c"]), v=float(d["v"]), gamma=float(d["gamma"]), terms=dict(d["terms"]),
                              grid=dict(d["grid"]), holding=tuple(d["holding"]),
                              holding_wearers=tuple(d.get("holding_wearers", ())),
                              wearer_box=d.get("wearer_box"))  # fmt: skip
        return out if all(math.isfinite(x) and x >= 0 for x in (out.c, out.v, out.gamma)) else None

    def write(out: DerivedPremises) -> dict:
        return {"c": out.c, "v": out.v, "gamma": out.gamma, "terms": dict(out.terms), "grid": dict(out.grid),
                "holding": list(out.holding), "holding_wearers": list(out.holding_wearers),
                "wearer_box": out.wearer_box}  # fmt: skip

    # another process deriving the same premises: wait for it
    return json_entry(cache_dir() / "premises" / f"{_key(region, pset, nodes)}.json", read,
                      lambda: derive_premises(region, pset, nodes=nodes, share=True), write)


def bilinear_cached(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES) -> dict[str, float | list[float]]:
    """:func:`coriolis_bilinear`, cached on disk (``<cache>/premises``) under the premises' own key
    (:func:`derived_cached`'s) and the term's name."""
    from ...cache import cache_dir, json_entry

    def read(d: dict) -> dict | None:
        out = {"bound": float(d["bound"]), "rows": [float(x) for x in d["rows"]]}
        return out if all(math.isfinite(x) and x >= 0 for x in (out["bound"], *out["rows"])) else None

    return json_entry(cache_dir() / "premises" / f"{_key(region, pset, nodes)}-bilinear.json", read,
                      lambda: coriolis_bilinear(region, pset, nodes=nodes))
