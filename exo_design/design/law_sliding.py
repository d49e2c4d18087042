"""Sliding mode's certificate (issue 43, item 2): the reaching condition K_j >= F_j + eta_j with F_j from the derived
premises' rows, and then the boundary layer's bound (Slotine and Sastry 1983; Slotine and Li 1991, ch. 7).

The derivation (plain text; ``|.|`` is an absolute value, ``||.||`` a Euclidean norm)::

    The law (:mod:`exo_design.control.sliding_mode`) applies tau = Mh (qdd_d - u) + Ch(q, v) qd_r + Gh with
    u = -(Lambda x2_hat + K sat(s_hat / Phi)), x2_hat = qd_d - v the velocity source's estimate of x2 = qd_d - qd,
    s_hat = x2_hat + Lambda x1 and qd_r - v = s_hat. That is the computed torque the derived premises describe
    (:mod:`exo_design.design.premises`: x2' = rho u + delta, delta = delta_0 + rho D u with D = M^-1 Mh - I and
    |delta_0,j| <= v_j + c_j (||x1|| + ||x2||)) plus the torque Ch(q, v) s_hat, so with s = x2 + Lambda x1 and
    e2 = x2 - x2_hat (s_hat = s - e2):

        s' = -rho (I + D) K sat(s_hat / Phi) + F,
        F = (1 - rho) Lambda x2 - rho D Lambda x2 + rho (I + D) Lambda e2 + delta_0 - rho M^-1 Ch(q, v) s_hat.

    Row by row, with ||D_j|| <= D_joint_j (the premises' rows), |e2_j| <= ||e2|| <= E, ||v|| <= V + ||x2|| + E and
    |(M^-1 Ch(q, a) b)_j| <= b_j ||a|| ||b|| (:func:`~.premises.derive.coriolis_bilinear`, the controller's own C):

        |F_j| <= F_j^max = |1 - rho|max lambda_j X2_j + rho_max D_j ||Lambda X2||
                 + rho_max (lambda_j + D_j lambda_max) E + v_j + c_j (||X1|| + ||X2||)
                 + rho_max b_j (V + ||X2|| + E) (||S|| + E)

    on the set |s_j| <= S_j, |x1_j| <= X1_j, |x2_j| <= X2_j below. Where |s_j| >= L_j = Phi_j + E, s_hat_j has s_j's
    sign and |s_hat_j| >= Phi_j, so sat gives sign(s_j), and ((I + D) K sat)_j sign(s_j) >= K_j - D_joint_j ||K||
    (Cauchy-Schwarz on D's row): with a_j = rho_min (K_j - D_joint_j ||K||) > 0,

        s_j s_j' <= -(a_j - F_j^max) |s_j| = -eta_j |s_j|.

    If eta_j > 0 on every joint (the reaching condition), |s_j| never exceeds S_j = max(|s_j(0)|, L_j) and reaches
    the layer |s_j| <= L_j within (S_j - L_j) / eta_j; e_j' = -lambda_j e_j + s_j then keeps |x1_j| <= X1_j =
    max(|x1_j(0)|, S_j / lambda_j), so |x2_j| <= X2_j = S_j + lambda_j X1_j, and ultimately |x1_j| <= L_j / lambda_j.
    The bounds assume the run inside the premises' region, and are a certificate only when they lie in it
    (||X1|| <= x1_max, ||X2|| <= x2_max): then the run cannot leave it first.
    |s_j(0)| <= lambda_j |x1_j(0)| + ||x2(0)||. E is the region's e2_max for a filtered or observed rate and 0 for
    the measured one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .law_routes import Route

__all__ = ["sliding_mode", "layer_bounds", "STRICT"]

#: the reaching margin eta_j must exceed this fraction of a_j (a float64 margin far above the bounds' rounding)
STRICT = 1e-9


def layer_bounds(lam: np.ndarray, phi: np.ndarray, E: float, x1_0: np.ndarray, x2_0: float) -> dict[str, np.ndarray]:
    """The invariant box of the module docstring, per joint: the layer L (rad/s), S (rad/s), X1 (rad), X2 (rad/s)
    and the ultimate bound L / lambda (rad), from lambda (1/s), Phi (rad/s), the rate's error E (rad/s) and the
    initial set ``|x1_j(0)| <= x1_0_j`` (rad), ``||x2(0)|| <= x2_0`` (rad/s)."""
    L = phi + E
    S = np.maximum(lam * x1_0 + x2_0, L)
    X1 = np.maximum(x1_0, S / lam)
    return {"L": L, "S": S, "X1": X1, "X2": S + lam * X1, "ultimate": L / lam}


def _uncertainty(lam: np.ndarray, bd: dict[str, np.ndarray], E: float, V: float, rho: tuple[float, float],
                 rows: dict[str, np.ndarray]) -> np.ndarray:  # fmt: skip
    """F_j^max of the module docstring (rad/s^2)."""
    om, r_hi = max(abs(1.0 - rho[0]), abs(1.0 - rho[1])), rho[1]
    D, X2 = rows["D"], bd["X2"]
    nX1, nX2, nS = (float(np.linalg.norm(bd[k])) for k in ("X1", "X2", "S"))
    return (om * lam * X2 + r_hi * D * float(np.linalg.norm(lam * X2)) + r_hi * (lam + D * float(lam.max())) * E
            + rows["v"] + rows["c"] * (nX1 + nX2) + r_hi * rows["b"] * (V + nX2 + E) * (nS + E))  # fmt: skip


def sliding_mode(design: Any) -> Route:
    """Sliding mode's claims on derived premises (module docstring): the tracking bound ``||x1(t)|| <= ||X1||`` (per
    joint X1_j) when the reaching condition holds on every joint and the invariant box lies in the region."""
    from .law_routes import not_covered

    if design.premises_kind != "derived":
        return {"tracking": not_covered("the reaching condition needs derived premises: F_j is bounded by their "
                                        "per-joint rows over a region ([premises] kind = \"derived\")")}, None, None
    from .premises import derived_cached
    from .premises.derive import bilinear_cached
    from .premises.section import premises_section

    region, pset, n = design.region, design.plant_set, design.joints
    dp = derived_cached(region, pset)
    bil = bilinear_cached(region, pset)
    law = design.law
    lam, K, phi = (np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy() for x in (law.lam, law.k, law.phi))
    measured = law.velocity.source == "measured"
    E = 0.0 if measured else region.e2_max
    x1_0 = np.full(n, region.initial_x1)
    if region.initial_x1_joint is not None:
        x1_0 = np.minimum(x1_0, np.asarray(region.initial_x1_joint, dtype=float))
    bd = layer_bounds(lam, phi, E, x1_0, region.initial_x2)
    rows = {"D": np.array([dp.terms[f"D_joint_{j + 1}"] for j in range(n)]),
            "v": np.array([dp.terms[f"v_joint_{j + 1}"] for j in range(n)]),
            "c": np.array([dp.terms[f"c_joint_{j + 1}"] for j in range(n)]), "b": np.asarray(bil["rows"])}
    rho = (pset.rho_min, pset.rho_max)
    F = _uncertainty(lam, bd, E, region.qd_max, rho, rows)
    a = rho[0] * (K - rows["D"] * float(np.linalg.norm(K)))
    eta = a - F
    nX1, nX2 = float(np.linalg.norm(bd["X1"])), float(np.linalg.norm(bd["X2"]))
    reach = np.where(bd["S"] > bd["L"], (bd["S"] - bd["L"]) / np.where(eta > 0, eta, np.inf), 0.0)
    evidence = {"lam": lam.tolist(), "k": K.tolist(), "phi": phi.tolist(), "E": E, "initial_x1": x1_0.tolist(),
                "initial_x2": region.initial_x2, "rho": list(rho), "qd_max": region.qd_max,
                "D_joint": rows["D"].tolist(), "v_joint": rows["v"].tolist(), "c_joint": rows["c"].tolist(),
                "bilinear": bil["rows"], "bilinear_bound": bil["bound"],
                **{k: v.tolist() for k, v in bd.items()}, "F": F.tolist(), "margin": a.tolist(),
                "eta": eta.tolist(), "reach_time": reach.tolist()}  # fmt: skip
    rests = ["the derived premises' rows (v_j, c_j, D_joint_j) for the plant set over the region",
             "the bound b_j of M^-1 C^(q, a) b over the region, the controller's C",
             f"the velocity source's error ||x2 - x2_hat|| <= {E:g} rad/s at every instant",
             "the torque inside the drives' limits at every instant (no clipping)", "the continuous-time loop",
             f"|x1_j(0)| <= {x1_0.max():.4g} rad and ||x2(0)|| <= {region.initial_x2:g} rad/s"]  # fmt: skip
    worst = int(np.argmin(eta))
    claim: dict[str, Any] = {"verdict": "not certified", "bound": None, "unit": "rad", "rests_on": rests}
    if not all(math.isfinite(x) for x in (*F, *a, nX1, nX2)):
        claim["reason"] = "a bound of the reaching condition is not finite"
    elif a[worst] <= 0 or not eta[worst] > STRICT * abs(a[worst]):
        if a[worst] <= 0:
            why = (f"on joint {worst + 1} the model error's coupling D_joint ||K|| = "
                   f"{rows['D'][worst] * np.linalg.norm(K):.4g} rad/s^2 reaches its own gain K = {K[worst]:.4g}: no "
                   "reaching condition can be shown, whatever the uncertainty's bound")  # fmt: skip
        else:
            why = (f"the reaching condition fails on joint {worst + 1}: the switching margin rho_min (K_j - D_joint_j "
                   f"||K||) = {a[worst]:.4g} rad/s^2 does not exceed the uncertainty's bound F_j = {F[worst]:.4g}")
        claim["reason"] = why
    elif nX1 > region.x1_max or nX2 > region.x2_max:
        claim.update(bound=nX1, reason=f"the invariant box leaves the premises' region (||x1|| <= {nX1:.3g} against "
                                       f"x1_max {region.x1_max:g}, ||x2|| <= {nX2:.3g} against x2_max "
                                       f"{region.x2_max:g})")  # fmt: skip
    else:
        ult = float(np.linalg.norm(bd["ultimate"]))
        when = f"within {float(reach.max()):.3g} s" if reach.max() > 0 else "from the start (s starts in its layer)"
        claim.update(verdict="certified", bound=nX1, ultimate=ult, joint_bounds=bd["X1"].tolist(),
                     reason=f"the reaching condition holds on every joint (margin eta_j >= {eta.min():.4g} rad/s^2): "
                            f"|x1_j(t)| <= X1_j, ||x1(t)|| <= {nX1:.3g} rad for every t, and |x1_j| <= (Phi_j + E) / "
                            f"lambda_j ({ult:.3g} rad in norm) {when}")  # fmt: skip
    premises = premises_section("derived", c=dp.c, v=dp.v, region=region, pset=pset, derived=dp)
    return {"tracking": claim}, evidence, premises
