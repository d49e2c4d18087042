"""The peak route: the loop about its moving equilibrium bounded in time, by the L1 norms of its impulse responses.

The invariant ellipsoids of :mod:`exo_design.design.lmi.shifted` bound a bounded input's effect by a set that holds
every direction at once, which overstates the command's peak several times. For a loop frozen at one rho, the
exact peak gain of a bounded input is the L1 norm of the impulse response; this route uses it, per joint of the
joint-space norms (every kernel below is scalar: the five joints are I_5 kron one joint's loop).

The loop. With xi~ = xi - zeta kron s(t) (:mod:`exo_design.design.lmi.shifted`), A = A_cl(rho, eps) and
b, zeta, kappa of that module,

    xi~' = (A kron I) xi~ + (b kron I) d1 - (zeta kron I) s',   ||d1|| <= c_x ||x2|| + c_e ||e2|| + g_rho ||u~|| + v_r,

where the gain's share g_rho = gamma rho / rho_max is the frozen rho's (gamma = rho_max sup ||Gamma - I||).

The transients in closed form. From rest the command starts at u = 0, a deviation u~ = s(0) from the equilibrium's;
a step of rho from rho_a to rho_b moves the equilibrium by D_s = s_a - s_b = (1/rho_a - 1/rho_b) Mh^-1 tau_ff0.
Each is a homogeneous response h = eta(t) kron w(t), eta(t) = e^{A t} zeta, with w = -s_a(t) from the start and
w = D_s(t) from the step (the step's time t_0 >= the plant set's ``step_after``); psi(t) = -kappa . eta(t) is its
command's share (psi(0) = 1). The computed torque is then a combination of equilibrium torques whose weights sum
to one:

    before the step:  tau = (1 - psi) tau_ff0 / rho_a + psi tau_ff0^ - Mh u~_p + (Hh(qd_hat) - Hh(qd_d)),
    after it:         tau = ((1 - psi) / rho_b + psi / rho_a) tau_ff0 - Mh u~_p + (...),

(Mh s_a = tau_ff0 / rho_a - tau_ff0^ exactly at every t), so that joint i carries its own holding torque, never
another joint's, and the step is charged by the weights' range, not as a deviation on top of the holding torque:
|tau_i| <= max over psi in [psi_lo, psi_hi] of |1 - psi| holding_i / rho_min + |psi| ff_i before the step, and
holding_i (1 / rho_min + over (1 / rho_min - 1 / rho_max)) after it, over = max(0, psi_hi - 1, -psi_lo).

The rest, p = xi~ - h, is driven by four bounded inputs: d1's share that p's own state does not account for (at
most r(t) ||w||, r = c_x |eta_2| + c_e |eta_4| + g_rho |kappa . eta|: a pulse), d1's share that it does, the
equilibrium's rate s' through zeta and, from h's moving w, through eta (||w'|| <= sigma from the start, 2 sigma from
the step: int_0^t c e^{A (t - s)} eta(s) ds = t c . eta(t)). For an output c of p (the command u~_p = kappa . p,
x1, x2, e1, e2, x2 - e2), sup_t |c . p| <= a_c + L1(c, b) ||d1_p||, with

    a_c = (initial state's) + pulse_c ||w|| + (L1(c, zeta) + m T1(c, zeta)) sigma,
    pulse_c = min(sup |c e^{At} b| int r, L1(c, b) sup r),   T1 = sup_t t |c . eta(t)|,   m = 1 or 2,

and ||d1_p|| <= c_x Y_x2 + c_e Y_e2 + g_rho Y_u + v_r: a rank-one small gain, g = c_x L1(x2, b) + c_e L1(e2, b) +
g_rho L1(u, b) < 1, solved in closed form. The start's p(0) = xi(0) lies in the initial set. After the step,
p = p_a + q: p_a the free continuation under rho_a of p and of the start's transient (within p's late bounds and
sup_{t >= step_after} |c . eta_a| S), q the rho_b loop's response from rest to the step's pulse, the rates, d1 and
the switch's own input (rho_b - rho_a) b u_pa, which acts with the continuation's time profile: ||u_pa(t)|| lies
below the old loop's tails (D1 int_t^inf |kappa e^{A_a s} b| ds + sigma int_t^inf |kappa e^{A_a s} zeta| ds + the
decayed rest), convolved with the new loop's kernels (:func:`~exo_design.design.kernels.switch_bound`). As t grows
the transients and the initial state decay: ||x1|| ends below the bound with a_c = L1(x1, zeta) sigma alone. The
position measurement's error (``noise``) is one more persistent input.

The late windows. Between the start and the step's earliest time the bounds contract: for t >= t_j = step_after
j / LEVELS the initial state's and the start's pulse's responses are their kernels' late sups, and d1 older than
the lag step_after / LEVELS reaches p only through the kernels' tails, so d1's bound over each window follows from
the window before (one small-gain contraction per window).

Joint by joint. Joint j's p is driven by d1_j alone, and the premises bound each row: |d1_j| <= c_x,j ||x2|| +
c_e,j ||e2|| + g_j ||u~|| + v_r,j (the rows' norms of the same parts, ``c_x_joint_j`` of
:func:`~exo_design.design.premises.shifted.shift_bounds`), the norms at most the whole route's proven bounds, so
no second small gain is needed. The start's pulse, the rates and the step are each joint's (the pulse's rates
scaled by kap_j, the largest share of the rows' constants in the whole's; S_j, sigma_j, hop_j), the switch's input
by the largest share of the continuation's terms; each bound is the smaller of the joint's and the whole's. The
section's ``joints`` lists, per joint, the extents of x1_j, x2_j, e2_j, x2_j - e2_j, the command's deviation and
the command, the ultimate x1_j and the rest's command before and after the step, and the torque's command term is
min(sup ||Mh_i,:|| ||u~_p||, sum_j sup |Mh_ij| |u~_p,j|): a joint's torque no longer carries its neighbours'
deviations through its row's norm alone.

The kernels' bounds (their L1 norms, peaks and tails at every rho of the fault interval, soundly) are
:mod:`exo_design.design.kernels`'.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ComputationError
from .kernels import LEVELS, OUTPUTS, RHO_CELLS, kernel_bounds, switch_bound

__all__ = ["peak_route", "peak_torque", "kernel_bounds", "OUTPUTS", "RHO_CELLS"]

def _solve(s: Mapping[str, np.ndarray], a: np.ndarray, cx: float, ce: float, g: float, v_r: float) -> np.ndarray | None:
    """sup |c . p| per output from a_c and the rank-one small gain (module docstring), or None when it does not
    close."""
    L = s["L1"][:, 0]
    w = np.zeros(len(OUTPUTS))
    w[OUTPUTS.index("x2")], w[OUTPUTS.index("e2")], w[OUTPUTS.index("u")] = cx, ce, g
    loop = float(w @ L)
    if not loop < 1.0:
        return None
    sw = (float(w @ a) + loop * v_r) / (1.0 - loop)
    return a + L * (sw + v_r)


def peak_route(*, k: Sequence[float], l: Sequence[float], path: Sequence[float], shift: Mapping[str, float],
               rho_min: float, rho_max: float, rho_steps: int, step_after: float, region: Any,
               terms: Mapping[str, float] | None, noise: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """The peak route's section (module docstring): its envelope, the ultimate x1 bound, the torque per joint and the
    reasons; ``envelope`` None (and one reason) where the route does not apply. ``noise`` (rad): the bound on the
    position measurement's error ||y - x1|| at every instant (0: exact measurements)."""
    from .lmi.shifted import zeta

    def unused(why: str) -> dict[str, Any]:
        return {"section": {"reasons": [why]}, "envelope": None, "torque": None, "x1": None, "reasons": [why]}

    if len(path) != 1:
        return unused(f"the peak route covers a law that does not switch (a path of one eps); this path has "
                      f"{len(path)}: not used")  # fmt: skip
    if rho_steps > 1:
        return unused(f"the peak route covers rho stepping at most once; the plant set allows {rho_steps}: not used")
    eps = float(path[0])
    cx, ce, gam, v_r0, sig = (shift[x] for x in ("c_x", "c_e", "gamma", "v_r", "sigma"))
    S, hop = shift["S"], shift["hop"]
    z = zeta(k, l, eps)
    v_r = v_r0 + ce * abs(float(z[3])) * S  # the equilibrium's e2 = zeta_4 s
    step = (1.0 / rho_min - 1.0 / rho_max) * hop if rho_steps else 0.0
    try:
        cells = kernel_bounds(k, l, eps, rho_min, rho_max, step_after, pulse=(cx, ce, gam))
    except ComputationError as exc:
        return unused(f"the peak route has no bound: {exc}")
    iu, ix1, ix2, _, ie2, ihat = range(len(OUTPUTS))
    init = np.array([region.initial_x1, region.initial_x2, 0.0, region.initial_e2])

    def a_terms(s: Mapping[str, np.ndarray], w: float, m: float, level: int | None = None, kap: float = 1.0,
                sigma: float = sig) -> np.ndarray:  # fmt: skip
        """The pulse's share (w its size, kap the share of its rates a joint's d1 carries) and the rates' (m: 1 from
        the start, 2 from the step; ``sigma`` the equilibrium's rate), over all t or (at ``level`` j) over the late
        window t >= step_after (j + 1) / LEVELS."""
        conv, tsup = (s["CONV"], s["TSUP"]) if level is None else (s["CAFTER"][level], s["TAFTER"][level])
        pulse = np.minimum(conv, np.minimum(s["SUP"][:, 0] * s["IR"], s["L1"][:, 0] * s["SR"]))
        return kap * pulse * w + (s["L1"][:, 1] + m * tsup[:, 1]) * sigma + s["L1"][:, 6] * noise

    wts = np.zeros(len(OUTPUTS))

    # before the step (rho_a in any cell): p from the initial set, the start's pulse and the rates
    p1, late, ult, zeta_sup, after = [], [], [], [], []
    U: list[tuple[np.ndarray, float]] = []
    record: list[dict[str, Any]] = []  # per cell, what the joints' bounds start from
    psi_hi, psi_lo = -math.inf, math.inf
    for a, b, s in cells:
        g = gam * b / rho_max
        wts[[ix2, ie2, iu]] = cx, ce, g
        Y = _solve(s, s["SUP"][:, 2:6] @ init + a_terms(s, S, 1.0), cx, ce, g, v_r)
        Yu = _solve(s, s["L1"][:, 1] * sig + s["L1"][:, 6] * noise, cx, ce, g, v_r)
        if Y is None or Yu is None:
            return unused(f"the peak route's small gain does not close at rho in [{a:.4g}, {b:.4g}]: not used")
        # the late windows: d1 within the lag step_after / LEVELS bounded by the window before, older d1 by the
        # global bound through the kernels' tails
        D1_all = float(wts @ Y) + v_r
        D1, Yj, D1_prev, Y_prev = D1_all, Y, D1_all, Y
        for j in range(LEVELS if step_after > 0 else 0):
            aj = s["AFTER"][j][:, 2:6] @ init + a_terms(s, S, 1.0, j) + s["TAIL"][:, 0] * D1_all
            Y_prev, Yj = Yj, np.minimum(Yj, aj + s["L1"][:, 0] * D1)
            D1_prev, D1 = D1, float(wts @ Yj) + v_r
        # the free continuation's command after a step at t0 >= step_after: d1 within the lag (at most D1_prev), older
        # d1, the rate through zeta, and the decayed rest (the initial state, the start's pulse, its transient)
        rest = (float(s["AFTER"][-1][iu, 2:6] @ init) + float(s["CAFTER"][-1][iu]) * S
                + float(s["TAFTER"][-1][iu, 1]) * sig + float(s["AFTER"][-1][iu, 1]) * S
                + float(s["L1"][iu, 6]) * noise)  # fmt: skip
        record.append({"Y": Y, "Yu": Yu, "Du": float(wts @ Yu) + v_r, "late": Yj, "late_prev": Y_prev, "g": g,
                       "D1_all": D1_all, "D1_prev": D1_prev, "rest": rest})  # fmt: skip
        lag_i = min(int(float(s["LAG"]) / float(s["H"])), len(s["TB"]) - 1)
        U.append((D1_prev * s["TB"] + sig * s["TZ"] + D1_all * float(s["TB"][lag_i]) + rest, float(s["H"])))
        p1.append(Y)
        late.append(Yj)
        ult.append(Yu)
        zeta_sup.append(s["SUP"][:, 1])
        after.append(s["AFTER"][-1][:, 1])
        psi_hi, psi_lo = max(psi_hi, -float(s["LO"][iu, 1])), min(psi_lo, -float(s["HI"][iu, 1]))
    Y1 = np.max(p1, axis=0)
    Z1 = np.max([y + zs * S for y, zs in zip(p1, zeta_sup, strict=True)], axis=0)
    # after it (rho_b in any cell): p = p_a + q, p_a the free continuation of p and of the start's transient under
    # rho_a (at most p's late bound + sup_{t >= step_after} |c . eta_a| S), q the rho_b loop's response from 0 to
    # the step's pulse, the rates, d1 and the switch's own input (rho_b - rho_a) b u_pa
    Pa = np.max(late, axis=0) + np.max(after, axis=0) * S
    Y2 = np.zeros_like(Y1)
    Z2 = np.zeros_like(Y1)
    if rho_steps:
        for (a, b, s), rec in zip(cells, record, strict=True):
            g = gam * b / rho_max
            wts[[ix2, ie2, iu]] = cx, ce, g
            jump = max(b - rho_min, rho_max - a)  # |rho_b - rho_a| over the fault interval
            sw = jump * switch_bound(cells, U, s)
            Yq = _solve(s, a_terms(s, step, 2.0) + sw, cx, ce, g, v_r + float(wts @ Pa))
            if Yq is None:
                return unused(f"the peak route's small gain does not close at rho in [{a:.4g}, {b:.4g}]: not used")
            Y2 = np.maximum(Y2, Pa + Yq)
            Z2 = np.maximum(Z2, Pa + Yq + s["SUP"][:, 1] * step)
            rec.update(Yq=Yq, Dq=float(wts @ Yq) + v_r + float(wts @ Pa), switch=sw)
    Z = np.maximum(Z1, Z2)
    x1_ult = float(np.max(ult, axis=0)[ix1]) + abs(float(z[0])) * S
    env = {"x1": float(Z[ix1]) + abs(float(z[0])) * S, "x2": float(Z[ix2]),
           "e2": float(Z[ie2]) + abs(float(z[3])) * S, "x2_hat": float(Z[ihat]) + abs(float(z[3])) * S,
           "u_dev": float(Z[iu])}  # fmt: skip
    env["u"] = env["u_dev"] + S
    over = max(0.0, psi_hi - 1.0, -psi_lo)
    section: dict[str, Any] = {
        "eps": eps, "cells": len(cells), "step_after": step_after, "psi": [psi_lo, psi_hi], "over": over,
        "x1_ultimate": x1_ult, "envelope": env,
        "p_before": {name: float(Y1[i]) for i, name in enumerate(OUTPUTS)},
        "p_late": {name: float(x) for name, x in zip(OUTPUTS, np.max(late, axis=0), strict=True)},
        "p_after": {name: float(Y2[i]) for i, name in enumerate(OUTPUTS)},
    }  # fmt: skip
    reasons = [f"in time (the peak route, L1 norms of the loop's responses at every rho of [{rho_min:g}, "
               f"{rho_max:g}], the step after t = {step_after:g} s): ||x1|| ends below {x1_ult:.4g} rad; the "
               f"command's share of the transients stays in psi in [{psi_lo:.3g}, {psi_hi:.3g}]",
               (f"the position measurement's error (||n|| <= {noise:.4g} rad: the encoder's quantum and the noise's "
                "bound) enters the route through the observer; the sampled loop's hold and delay stay outside it"
                if noise > 0 else "the route is for the continuous loop with exact measurements: the encoder's "
                "quantum, the noise and the sampled loop's hold and delay stay outside it")]  # fmt: skip
    box = getattr(region, "initial_x1_joint", None)
    joints = _joints(cells, record, shift, a_terms, init=init, box=box, S=S, sig=sig, noise=noise, step=step,
                     step_after=step_after, rho_min=rho_min, rho_max=rho_max, rho_steps=rho_steps, z=z, v_r0=v_r0,
                     norm=(Z1, Y2, Z2, Pa))  # fmt: skip
    if joints is not None:
        section["joints"] = joints
    torque = None
    if region.torque_max is not None and terms is not None:
        shift_e2 = abs(float(z[3])) * S
        u_after = float(Y2[iu]) if rho_steps else None
        rates = (float(Z1[ihat]) + shift_e2, float(Z2[ihat]) + shift_e2)
        per = None if joints is None else (joints["u_before"], joints["u_after"] if rho_steps else None)
        torque = peak_torque(terms, region, psi=(psi_lo, psi_hi), rho_min=rho_min, rho_max=rho_max,
                             u_p=(float(Y1[iu]), u_after), r=rates, u_joint=per)  # fmt: skip
        section["torque"] = torque
        listed = ", ".join(f"{t:.3g}" for t in torque)
        reasons.append("joint by joint, the computed torque is a combination of the equilibria's torques with the "
                       f"transients' weights, plus the rest's: at most {listed} N m")  # fmt: skip
    section["reasons"] = reasons
    return {"section": section, "envelope": env, "torque": torque, "x1": x1_ult, "reasons": reasons}


def peak_torque(terms: Mapping[str, float], region: Any, *, psi: tuple[float, float], rho_min: float,
                rho_max: float, u_p: tuple[float, float | None], r: tuple[float, float],
                u_joint: tuple[Sequence[float], Sequence[float] | None] | None = None) -> list[float]:  # fmt: skip
    """|tau_i| (N m) per joint over the route (module docstring): before the step max over psi of |1 - psi|
    holding_i / rho_min + |psi| ff_i (ff_i = sup ||Mh_i,:|| qdd_max + sup ||Hh_i||_F qd_max^2 + sup |Gh_i|, the
    controller's feedforward), after it holding_i (1 / rho_min + over (1 / rho_min - 1 / rho_max)); each plus the
    rest's command term, min(sup ||Mh_i,:|| ``u_p``, sum_j sup |Mh_ij| ``u_joint``_j) (the whole bound of the rest's
    command and each joint's, before and after), and the estimated rates' Coriolis term sup ||Hh_i||_F r (2 qd_max +
    r), ``r`` the bound on ||qd_hat - qd_d|| (before, after)."""
    lo, hi = psi
    over = max(0.0, hi - 1.0, -lo)
    n = len(region.torque_max)
    out = []

    def command(i: int, whole: float, joint: Sequence[float] | None) -> float:
        row = terms[f"Mh_row_{i}"] * whole
        if joint is None or f"Mh_abs_{i}_1" not in terms:
            return row
        return min(row, sum(terms[f"Mh_abs_{i}_{j}"] * float(joint[j - 1]) for j in range(1, n + 1)))

    for i in range(1, n + 1):
        hold, row, hh = terms[f"holding_{i}"], terms[f"Mh_row_{i}"], terms[f"Hh_{i}"]
        ff = row * region.qdd_max + hh * region.qd_max**2 + terms[f"Gh_{i}"]
        before = max(abs(1.0 - p) * hold / rho_min + abs(p) * ff for p in (lo, hi))
        t = before + command(i, u_p[0], u_joint and u_joint[0]) + hh * r[0] * (2.0 * region.qd_max + r[0])
        if u_p[1] is not None:
            t2 = (hold * (1.0 / rho_min + over * (1.0 / rho_min - 1.0 / rho_max))
                  + command(i, u_p[1], u_joint and u_joint[1]))  # fmt: skip
            t = max(t, t2 + hh * r[1] * (2.0 * region.qd_max + r[1]))
        out.append(t)
    return out


def _joints(cells: Sequence[tuple[float, float, Mapping[str, np.ndarray]]], record: Sequence[Mapping[str, Any]],
            shift: Mapping[str, float], a_terms: Any, *, init: np.ndarray, box: Sequence[float] | None, S: float,
            sig: float, noise: float, step: float, step_after: float, rho_min: float, rho_max: float,
            rho_steps: int, z: np.ndarray, v_r0: float,
            norm: tuple[np.ndarray, ...]) -> dict[str, Any] | None:  # fmt: skip
    """The route joint by joint, from the whole's proven bounds (module docstring, "Joint by joint"); None when the
    moving equilibrium's bounds carry no rows.

    Joint j's p is driven by d1_j alone (the kernels are I_n kron one joint's), and |d1_j| <= c_x,j ||x2|| +
    c_e,j ||e2|| + g_j ||u~|| + v_r,j with the norms at most the whole route's bounds: no second small gain. The
    equilibrium's size, rate and step are each joint's (S_j, sigma_j, hop_j), the pulse's rates scaled by the largest
    share kap_j of the rows' constants, and the continuation's command (the switch's input) by the largest share of
    its terms. Each bound is the smaller of the joint's and the whole's. ``box``: the initial set's per-joint bounds
    |x1_j(0)| (rad; None: the norm's alone); ``step``: the whole's move of the equilibrium at rho's step."""
    n = 0
    while f"c_x_joint_{n + 1}" in shift and f"S_joint_{n + 1}" in shift:
        n += 1
    if n == 0:
        return None
    Z1, Y2, Z2, Pa = norm
    iu, ix1, ix2, _, ie2, ihat = range(len(OUTPUTS))
    cx, ce, gam = shift["c_x"], shift["c_e"], shift["gamma"]
    z0, z3 = abs(float(z[0])), abs(float(z[3]))

    def share(x: float, whole: float) -> float:
        return 0.0 if x <= 0 else (x / whole if whole > 0 else math.inf)

    rows: dict[str, list[Any]] = {key: [] for key in ("x1", "x2", "e2", "x2_hat", "u_dev", "u", "x1_ultimate",
                                                       "u_before", "u_after")}  # fmt: skip
    for j in range(1, n + 1):
        start = init.copy()  # joint j's own start: |x1_j(0)| within the norm's bound and the box's
        if box is not None:
            start[0] = min(start[0], float(box[j - 1]))
        cxj, cej, gj = (min(shift[f"{key}_joint_{j}"], shift[key]) for key in ("c_x", "c_e", "gamma"))
        Sj, sj = min(shift[f"S_joint_{j}"], S), min(shift[f"sigma_joint_{j}"], sig)
        hopj = min(shift[f"hop_joint_{j}"], shift["hop"])
        kap = max(share(cxj, cx), share(cej, ce), share(gj, gam))
        v_rj = v_r0 + cej * z3 * S
        stepj = (1.0 / rho_min - 1.0 / rho_max) * hopj if rho_steps else 0.0
        y1 = np.zeros(len(OUTPUTS))
        z1, lates, afters, yu = y1.copy(), [], [], y1.copy()
        k_switch = 0.0
        for (_, b, s), rec in zip(cells, record, strict=True):
            L = s["L1"][:, 0]
            wj = np.zeros(len(OUTPUTS))
            wj[[ix2, ie2, iu]] = cxj, cej, gj * b / rho_max
            D_all = min(rec["D1_all"], float(wj @ rec["Y"]) + v_rj)
            Y = np.minimum(rec["Y"], s["SUP"][:, 2:6] @ start + a_terms(s, S, 1.0, kap=kap, sigma=sj) + L * D_all)
            Du = min(rec["Du"], float(wj @ rec["Yu"]) + v_rj)
            yu = np.maximum(yu, np.minimum(rec["Yu"], a_terms(s, 0.0, 0.0, sigma=sj) + L * Du))
            y1, z1 = np.maximum(y1, Y), np.maximum(z1, Y + s["SUP"][:, 1] * Sj)
            late, D_prev = Y, D_all
            if step_after > 0:
                D_prev = min(rec["D1_prev"], float(wj @ rec["late_prev"]) + v_rj)
                aj = s["AFTER"][-1][:, 2:6] @ start + a_terms(s, S, 1.0, LEVELS - 1, kap, sj) + s["TAIL"][:, 0] * D_all
                late = np.minimum(rec["late"], aj + L * D_prev)
            lates.append(late)
            afters.append(s["AFTER"][-1][:, 1])
            # the free continuation's command, term by term against the whole's (the switch's input)
            rest_j = (float(s["AFTER"][-1][iu, 2:6] @ start) + kap * float(s["CAFTER"][-1][iu]) * S
                      + float(s["TAFTER"][-1][iu, 1]) * sj + float(s["AFTER"][-1][iu, 1]) * Sj
                      + float(s["L1"][iu, 6]) * noise)  # fmt: skip
            k_switch = max(k_switch, share(D_prev, rec["D1_prev"]), share(sj, sig), share(D_all, rec["D1_all"]),
                           share(rest_j, rec["rest"]))  # fmt: skip
        Pj = np.minimum(Pa, np.max(lates, axis=0) + np.max(afters, axis=0) * Sj)
        y2, z2 = np.zeros(len(OUTPUTS)), np.zeros(len(OUTPUTS))
        if rho_steps:
            for (_, b, s), rec in zip(cells, record, strict=True):
                wj = np.zeros(len(OUTPUTS))
                wj[[ix2, ie2, iu]] = cxj, cej, gj * b / rho_max
                Dq = min(rec["Dq"], float(wj @ (rec["Yq"] + Pa)) + v_rj)
                q = np.minimum(rec["Yq"], a_terms(s, step, 2.0, kap=kap, sigma=sj) + k_switch * rec["switch"]
                               + s["L1"][:, 0] * Dq)  # fmt: skip
                y2, z2 = np.maximum(y2, Pj + q), np.maximum(z2, Pj + q + s["SUP"][:, 1] * stepj)
            y2, z2 = np.minimum(y2, Y2), np.minimum(z2, Z2)
        Z = np.maximum(np.minimum(z1, Z1), z2)
        rows["x1"].append(float(Z[ix1]) + z0 * Sj)
        rows["x2"].append(float(Z[ix2]))
        rows["e2"].append(float(Z[ie2]) + z3 * Sj)
        rows["x2_hat"].append(float(Z[ihat]) + z3 * Sj)
        rows["u_dev"].append(float(Z[iu]))
        rows["u"].append(float(Z[iu]) + Sj)
        rows["x1_ultimate"].append(float(yu[ix1]) + z0 * Sj)
        rows["u_before"].append(float(y1[iu]))
        rows["u_after"].append(float(y2[iu]))
    return rows
