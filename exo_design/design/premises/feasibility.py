"""What the actuators must deliver before any Lyapunov function: the torque that holding a reference needs.

On the plant M(q) qdd + h(q, qd) + G(q) + tau_f = rho tau (eq. 1 with the actuator fault), following the
reference exactly (q = q_d, and its rate and acceleration) takes the command

    tau = (tau_ff + tau_f) / rho,        tau_ff = M(q_d) qdd_d + h(q_d, qd_d) + G(q_d),

whatever the controller. So over the region (q_d in the box, ||qd_d|| <= qd_max, ||qdd_d|| <= qdd_max), the
plant set (constants in their Table 1-2 box, |tau_f,i| <= friction) and the fault set (rho in
[rho_min, rho_max]), joint i needs at most

    need_i = (sup |tau_ff,i| + friction) / rho_min,

and no controller can track every reference of the region within a limit below the need of some state. Two
numbers bracket the supremum:

* a sound upper bound (:func:`holding_need`): on each cell of the grid (:class:`~.grid._Grid`),
  |M_i,: qdd_d| <= || M_i,: || qdd_max, |qd_d^T H_i qd_d| <= ||H_i||_2 qd_max^2 and |G_i|, each entry
  bounded over the cell and the constants' box at once (node value, first-order steps and the second-order
  remainder of the signed sum, :meth:`~.grid._Grid.abs_pieces`), the three summed per cell, not as separate
  suprema;
* a witness: an explicit state of the region, plant of the box and rho = rho_min at which the need is
  attained (the cell of the largest bound, the acceleration along M_i,:, the rate along the top
  eigenvector of H_i, the constants at the vertex that adds to |tau_ff,i|, the friction with it). Anyone
  can evaluate it with the model (:func:`check_witness`).

If the upper bound is within the limit on every joint, the limits are feasible; if a witness exceeds it,
they are not for this fault set, and the smallest rho_min the drives allow lies in
[max_i witness_i / limit_i, max_i bound_i / limit_i] (the numerators before the division by rho_min).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .grid import _Grid, _unit_pieces, _Values
from .tables import _Table

__all__ = ["holding_need", "check_witness", "feasibility_section", "feasibility_words", "WITNESS_RTOL"]

#: A witness's torque recomputed by the model must agree with its record this closely (relative).
WITNESS_RTOL = 1e-7


def _rows(tab: _Table, i: int, width: int) -> _Table:
    """The entries of row i (``width`` entries per row) of a table."""
    return _Table(exps=tab.exps, coef=tab.coef[:, i * width:(i + 1) * width, :])


def _term(acc: np.ndarray, rem: float, shape: tuple[int, ...], r: float, box: np.ndarray | None) -> np.ndarray:
    """Per node, sup |F x| (a row, x the acceleration) or sup |x^T F x| (a matrix, x the rate) over ||x|| <= r
    and, when given, |x_j| <= box_j: the smaller of the norm route (||F|| r or ||F||_2 r^2) and the box route
    (|F| box or box^T |F| box), each with the remainder (its Frobenius bound times r or r^2)."""
    P = acc.shape[0]
    if len(shape) == 2:
        A = acc.reshape(P, *shape)
        norm = np.linalg.norm(A, 2, axis=(-2, -1)) * r**2
        return np.minimum(norm, np.einsum("a,pab,b->p", box, A, box)) + rem * r**2 if box is not None else \
            norm + rem * r**2
    norm = np.sqrt((acc**2).sum(axis=1)) * r
    return (np.minimum(norm, acc @ box) if box is not None else norm) + rem * r


def holding_need(grid: _Grid, T: Mapping[str, _Table], w0: np.ndarray, dK: np.ndarray, *, qd_max: float,
                 qdd_max: float, friction: float, names: Sequence[str], K0: np.ndarray,
                 qd_joint: Sequence[float] | None = None,
                 qdd_joint: Sequence[float] | None = None) -> list[dict[str, Any]]:  # fmt: skip
    """Per joint: the sound bound of sup |tau_ff,i| + friction (N m, before the division by rho) and a witness.

    Parameters
    ----------
    grid : _Grid
        The cells over the region's q box.
    T : mapping
        The plant form's tables ``M``, ``G``, ``H`` (:func:`~.tables._tables`).
    w0, dK : ndarray
        The nominal weights (1, K0) and the constants' half-widths.
    qd_max, qdd_max : float
        The region's bounds on ||qd_d|| (rad/s) and ||qdd_d|| (rad/s^2).
    friction : float
        |tau_f,i| <= friction (N m).
    names, K0 : sequence of str, ndarray
        The constants' names and nominal values (for the witness's record).
    qd_joint, qdd_joint : sequence of float, optional
        Per-joint bounds |qd_d,j| (rad/s) and |qdd_d,j| (rad/s^2), beside the norms.

    Returns
    -------
    list of dict
        ``{"bound": N m, "witness": {"q", "qd", "qdd", "constants", "friction", "tau_ff", "torque"}}`` per
        joint; ``torque`` is |tau_ff,i| + the friction's push, the witness's numerator.
    """
    n = grid.Q.shape[1]
    b = None if qd_joint is None else np.minimum(np.asarray(qd_joint, dtype=float), qd_max)
    a = None if qdd_joint is None else np.minimum(np.asarray(qdd_joint, dtype=float), qdd_max)
    out = []
    for i in range(n):
        parts = {}
        for key, width in (("M", n), ("H", n * n), ("G", 1)):
            tab = _rows(T[key], i, width)
            parts[key] = grid.abs_pieces([(tab, w0), *_unit_pieces(tab, dK)])
        acc_g, rem_g, _ = parts["G"]
        per_node = (_term(parts["M"][0], parts["M"][1], (n,), qdd_max, a)
                    + _term(parts["H"][0], parts["H"][1], (n, n), qd_max, b) + acc_g[:, 0] + rem_g)  # fmt: skip
        p = int(np.argmax(per_node))
        bound = float(per_node[p]) + friction
        wit = _witness(grid.Q[p], {k: v[2] for k, v in parts.items()}, p, dK, names, K0, n=n, joint=i,
                       qd_set=(qd_max, b), qdd_set=(qdd_max, a), friction=friction)  # fmt: skip
        out.append({"bound": bound, "witness": wit})
    return out


def _best_linear(m: np.ndarray, r: float, box: np.ndarray | None) -> np.ndarray:
    """An x with ||x|| <= r (and |x_j| <= box_j) and a large m . x: the better of the norm's and the box's
    vertex, each shrunk into the other set."""
    nm = float(np.linalg.norm(m))
    cands = [r * m / nm if nm > 0 else np.zeros_like(m)]
    if box is not None:
        cands = [np.clip(cands[0], -box, box)]
        v = box * np.sign(m)
        nv = float(np.linalg.norm(v))
        cands.append(v * min(1.0, r / nv) if nv > 0 else v)
    return max(cands, key=lambda x: float(m @ x))


def _best_quadratic(H: np.ndarray, r: float, box: np.ndarray | None) -> np.ndarray:
    """An x with ||x|| <= r (and |x_j| <= box_j) and a large x^T H x: the top eigenvector (clipped into the box),
    or a vertex of the box shrunk into the ball."""
    _, vec = np.linalg.eigh(0.5 * (H + H.T))
    cands = [r * vec[:, -1]]
    if box is not None:
        cands = [np.clip(cands[0], -box, box)]
        n = box.size
        for signs in itertools.product((1.0, -1.0), repeat=n - 1):
            v = box * np.array((1.0, *signs))
            nv = float(np.linalg.norm(v))
            cands.append(v * min(1.0, r / nv) if nv > 0 else v)
    return max(cands, key=lambda x: float(x @ H @ x))


def _witness(q: np.ndarray, parts: Mapping[str, list[_Values]], p: int, dK: np.ndarray, names: Sequence[str],
             K0: np.ndarray, *, n: int, joint: int, qd_set: tuple[float, np.ndarray | None],
             qdd_set: tuple[float, np.ndarray | None], friction: float) -> dict[str, Any]:  # fmt: skip
    """An explicit state and plant at node ``p`` whose |tau_ff,i| is large: directions and constants' vertex
    chosen in turn (tau_ff is linear in the constants, so each vertex choice is exact for given directions)."""
    vals = {k: [v.at(p) for v in parts[k]] for k in parts}  # per piece: the entries at the node
    active = [j for j in range(dK.size) if dK[j] > 0]
    best: dict[str, Any] | None = None

    def at(key: str, s: np.ndarray) -> np.ndarray:
        v = vals[key]
        return v[0] + sum(sj * vj for sj, vj in zip(s, v[1:], strict=True))

    def directions(s: np.ndarray, sign: float) -> tuple[np.ndarray, np.ndarray]:
        m, H = at("M", s), at("H", s).reshape(n, n)
        return _best_quadratic(sign * H, *qd_set), _best_linear(sign * m, *qdd_set)

    for sign in (1.0, -1.0):
        s = np.zeros(len(active))
        for _ in range(3):
            qd, qdd = directions(s, sign)
            # each constant's piece at these directions: its contribution to tau_ff,i, the vertex by its sign
            contrib = np.array([float(vm @ qdd + qd @ vh.reshape(n, n) @ qd + vg[0])
                                for vm, vh, vg in zip(vals["M"][1:], vals["H"][1:], vals["G"][1:], strict=True)])
            s = sign * np.sign(contrib)
        qd, qdd = directions(s, sign)
        tau = float(at("M", s) @ qdd + qd @ at("H", s).reshape(n, n) @ qd + at("G", s)[0])
        if best is None or abs(tau) > abs(best["tau_ff"]):
            K = K0.copy()
            for sj, j in zip(s, active, strict=True):
                K[j] = K0[j] + sj * dK[j]
            push = math.copysign(friction, tau) if tau != 0 else friction
            best = {"q": [float(x) for x in q], "qd": [float(x) for x in qd], "qdd": [float(x) for x in qdd],
                    "constants": {nm_: float(x) for nm_, x in zip(names, K, strict=True)},
                    "friction": [push if k == joint else 0.0 for k in range(n)], "tau_ff": tau,
                    "torque": abs(tau) + friction}  # fmt: skip
    assert best is not None
    return best


def check_witness(witness: Mapping[str, Any], *, joint: int, plant: str, region: Mapping[str, Any] | None = None,
                  tolerance: float | None = None, friction: float | None = None,
                  shift: Mapping[str, Any] | None = None) -> str | None:  # fmt: skip
    """Re-evaluate a witness with the model's own numeric functions (casadi, not the bounds' tables).

    Returns None when tau_ff,i = (M qdd + C qd + G)_i at the witness's state and constants agrees with its record
    to :data:`WITNESS_RTOL` and, when given, the state lies in the region, the constants in the plant set's box
    (widened by ``shift``, per constant the wearers' change [low, high], :mod:`.wearers`) and the friction within its
    level; otherwise what fails.
    """
    from ...model.core import build_model
    from ...parameters import load_parameters

    table = load_parameters(which="corrected")
    try:
        q, qd, qdd = (np.asarray(witness[k], dtype=float) for k in ("q", "qd", "qdd"))
        if not isinstance(witness["constants"], Mapping):
            raise TypeError(f"constants: expected an object of names and values, found {type(witness['constants'])}")
        consts = {str(k): float(v) for k, v in witness["constants"].items()}
        tau_rec, fr = float(witness["tau_ff"]), np.asarray(witness["friction"], dtype=float)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:  # a value of the wrong type is refused, not a bug
        return f"the witness is incomplete or of the wrong type ({exc})"
    if set(consts) - set(table.names):
        return f"the witness names unknown constants ({sorted(set(consts) - set(table.names))[0]})"
    model = build_model(plant)
    n = model.n_joints
    if any(x.shape != (n,) or not np.isfinite(x).all() for x in (q, qd, qdd, fr)) or not all(
            math.isfinite(x) for x in (tau_rec, *consts.values())):  # fmt: skip
        return f"the witness's state is not {n} finite numbers per vector"
    if not 0 <= joint < n:
        return f"no joint {joint + 1} in a {n}-joint model"
    slack = 1e-9
    if region is not None:
        lo, hi = np.asarray(region["q_min"]), np.asarray(region["q_max"])
        if not ((q >= lo - slack).all() and (q <= hi + slack).all()):
            return "the witness's q is outside the region's box"
        if (np.linalg.norm(qd) > region["qd_max"] * (1 + slack)
                or np.linalg.norm(qdd) > region["qdd_max"] * (1 + slack)):
            return "the witness's rate or acceleration is outside the region"
        for x, key in ((qd, "qd_joint_max"), (qdd, "qdd_joint_max")):
            if region.get(key) is not None and (np.abs(x) > np.asarray(region[key]) * (1 + slack) + 1e-15).any():
                return f"the witness's {'rate' if key == 'qd_joint_max' else 'acceleration'} exceeds {key}"
    if tolerance is not None:
        for name, x in consts.items():
            w = tolerance * table.tolerance[name] * (1 + slack) + 1e-12
            lo, hi = _shift_of(shift, name)
            if not table.nominal[name] - w + lo <= x <= table.nominal[name] + w + hi:
                return f"the witness's constant {name} is outside the plant set's box"
    if friction is not None and np.abs(fr).max(initial=0.0) > friction * (1 + slack):
        return "the witness's friction exceeds the plant set's level"
    model = model.with_params(table.replace(**consts))
    tau = model.inertia(q) @ qdd + model.coriolis(q, qd) @ qd + model.gravload(q)
    if not math.isclose(float(tau[joint]), tau_rec, rel_tol=WITNESS_RTOL, abs_tol=1e-9):
        return f"tau_ff = {float(tau[joint])!r} at the witness, recorded {tau_rec!r}"
    torque = witness.get("torque")
    if not (isinstance(torque, (int, float)) and math.isclose(float(torque), abs(tau_rec) + abs(float(fr[joint])),
                                                              rel_tol=WITNESS_RTOL)):  # fmt: skip
        return f"the witness's torque {torque!r} is not |tau_ff| + its friction"
    return None


def _shift_of(shift: Mapping[str, Any] | None, name: str) -> tuple[float, float]:
    """A constant's change [low, high] in ``shift`` (0, 0 without one), read defensively (a certificate's field)."""
    if shift is None or name not in shift:
        return 0.0, 0.0
    v = shift[name]
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        return math.inf, -math.inf  # an unreadable change admits no constant
    return (lo, hi) if math.isfinite(lo) and math.isfinite(hi) and lo <= hi else (math.inf, -math.inf)


def feasibility_section(needs: Sequence[Mapping[str, Any]], *, limits: Sequence[float] | None, rho_min: float,
                        rho_max: float) -> dict[str, Any]:
    """The certificate's ``feasibility`` section: per joint the need against the limit, and the verdict.

    ``needs`` are :func:`holding_need`'s numerators (N m, before the division by rho). ``holds`` is True when
    every joint's sound need is within its limit, False when some witness exceeds its limit (no controller meets
    the limits on this fault set), None when neither (the bracket straddles a limit) or without limits.
    """
    joints, reasons = [], []
    for i, nd in enumerate(needs):
        w = nd["witness"]
        need, low = nd["bound"] / rho_min, w["torque"] / rho_min
        lim = None if limits is None else float(limits[i])
        entry: dict[str, Any] = {"joint": i + 1, "need": need, "witness_need": low, "limit": lim,
                                 "margin": None if lim is None else lim - need, "witness": dict(w)}  # fmt: skip
        joints.append(entry)
    if limits is None:
        return {"holds": None, "joints": joints, "rho_min": rho_min, "rho_min_allowed": None,
                "rho_min_witness": None, "reasons": ["the design states no torque limits: nothing to compare"],
                "claim": _CLAIM}  # fmt: skip
    allowed = max(nd["bound"] / lim for nd, lim in zip(needs, limits, strict=True))
    witness = max(nd["witness"]["torque"] / lim for nd, lim in zip(needs, limits, strict=True))
    short = [e for e in joints if e["witness_need"] > e["limit"]]
    open_ = [e for e in joints if e["need"] > e["limit"] >= e["witness_need"]]
    if short:
        holds: bool | None = False
        for e in short:
            reasons.append(f"no controller meets these limits for this fault set: joint {e['joint']} needs "
                           f"{e['witness_need']:.4g} N m at a state of the region (limit {e['limit']:.4g}, short by "
                           f"{e['witness_need'] - e['limit']:.4g})")  # fmt: skip
    elif open_:
        holds = None
        for e in open_:
            reasons.append(f"joint {e['joint']}: the need lies in [{e['witness_need']:.4g}, {e['need']:.4g}] N m, "
                           f"about its limit {e['limit']:.4g}: feasibility is not decided")  # fmt: skip
    else:
        holds = True
    if holds is not True:
        where = (f"rho_min >= {allowed:.4g}" if allowed <= rho_max else
                 f"no fault set: even rho = {rho_max:g} needs rho >= {allowed:.4g}")  # fmt: skip
        reasons.append(f"the drives allow {where} (a witness needs rho_min >= {witness:.4g})")
    return {"holds": holds, "joints": joints, "rho_min": rho_min, "rho_min_allowed": allowed,
            "rho_min_witness": witness, "reasons": reasons, "claim": _CLAIM}  # fmt: skip


#: What the wearers' feasibility claims (``feasibility.wearers``).
CLAIM_WEARERS = ("per joint, (sup |tau_ff,i| + friction) / rho_min over the same references and fault set, for every "
                 "plant of the plant set carrying any wearer of the population (the box of constants widened by the "
                 "wearers' change of them, exo_design.design.premises.wearers): what any controller must deliver "
                 "for them")
_CLAIM = ("per joint, (sup |tau_ff,i| + friction) / rho_min, tau_ff = M qdd_d + C qd_d + G over the region's "
          "references, the plant set and the fault set, against the torque limit: what any controller must deliver")


def feasibility_words(section: Mapping[str, Any] | None) -> str:
    """One line: whether the limits can hold the region's references, joint by joint (need against limit)."""
    if not section:
        return "-"
    joints = "; ".join(f"joint {e['joint']} needs {e['witness_need']:.3g}-{e['need']:.3g}"
                       + ("" if e["limit"] is None else f" of {e['limit']:.3g}") + " N m"
                       for e in section["joints"])  # fmt: skip
    head = {True: "holds", False: "does not hold", None: "undecided"}[section["holds"]]
    tail = ("" if section["rho_min_allowed"] is None
            else f"; the drives allow rho_min >= {section['rho_min_allowed']:.4g}")  # fmt: skip
    out = f"{head} at rho_min = {section['rho_min']:g} ({joints}){tail}"
    w = section.get("wearers")
    if isinstance(w, Mapping):
        pop = w.get("population", {})
        who = f"{pop.get('body_mass', ['?', '?'])[0]:g}-{pop.get('body_mass', ['?', '?'])[1]:g} kg"
        worst = max(w["joints"], key=lambda e: e["need"] / e["limit"] if e["limit"] else 0.0)
        wh = {True: "holds", False: "does not hold", None: "undecided"}[w["holds"]]
        out += (f"; with the wearers ({who}, spread {pop.get('spread', 0):g}) it {wh} (joint {worst['joint']} needs "
                f"{worst['witness_need']:.3g}-{worst['need']:.3g} of {worst['limit']:.3g} N m)")  # fmt: skip
    return out
