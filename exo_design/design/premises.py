"""Assumption 1's premises: assumed (the design's c, v) or derived soundly for a plant set over a region.

The loop of :mod:`exo_design.sim.loop` applies the computed torque of the controller's model,
tau = Mh (qdd_d - u) + hh(q, qd_hat) + Gh (hh(q, w) = Ch(q, w) w), to the plant
M qdd + h(q, qd) + G + tau_f = rho tau. With x2 = qd_d - qd, the paper's delta = x2' - rho u is
exactly (scalar rho, D = M^-1 Mh - I)::

    delta = ((1 - rho) I - rho D) qdd_d + rho D u - M^-1 (rho hh(q, qd_hat) - h(q, qd))
            - M^-1 (rho Gh - G) + M^-1 tau_f.

Derived premises bound it in the form ``||delta|| <= c (||x1|| + ||x2||) + v + gamma ||u||`` for

* the plant set: the plant's constants K in their Table 1-2 box (nominal +- ``tolerance`` times
  the tabulated half-width), an effectiveness rho(t) in [rho_min, rho_max] (the design's, the same
  on every joint) and Coulomb friction |tau_f,i| <= ``friction`` N m;
* the region: q in a box, ||qd_d|| <= ``qd_max``, ||qdd_d|| <= ``qdd_max``, ||x2|| <= ``x2_max`` and
  ||x2 - x2_hat|| <= ``e2_max``, the torque inside its limits.

With gamma = rho_max sup ||D||, the qdd_d, gravity and friction terms go to v, and the velocity
terms, quadratic in the rates (||M^-1 h(w)|| <= eta ||w||^2, ||qd|| <= qd_max + ||x2||,
||qd_hat|| <= qd_max + e2_max + ||x2||, ||x2|| <= x2_max), split into a part linear in ||x2|| (c)
and a constant (v).

Soundness. Every supremum over the q box is a maximum over cells plus a proven remainder. The
entries of M, G and of the tensors H_i (h_i(w) = w^T H_i w) are trig polynomials, exactly, from the
model's sympy form (linear in the constants, which is checked). On the cell of half-widths h around a
grid node, F(q_g + dq) = F_g + sum_k dq_k d_k F(q_g) + R with the gradient exact at the node and
||R||_F <= (1/2) sum_kl B2_kl h_k h_l, B2_kl from the coefficients (|d_k d_l (s^a c^b)| <= deg_k deg_l);
a norm is convex and lambda_min concave in F, so over the cell each is bounded at a vertex of the
linearisation's box, then widened by the remainder (Weyl). Through M^-1, f = M0^-1 W has exact node
values and gradients, d_k f = M0^-1 (d_k W - d_k M0 f), and second derivatives bounded from
||M0^-1|| <= 1 / inf lambda_min, the first derivatives' box-local bounds and sup ||f|| itself (a fixed
point, :func:`_composite`). The constants' box enters as M = M0 + dM, M^-1 = (I + M0^-1 dM)^-1 M0^-1,
a factor 1 / (1 - sup ||M0^-1 dM||); what it adds to each term (M0^-1 dM, M0^-1 dG, M0^-1 dH, and
M0^-1 (Mh - M) for D) is bounded by the norm of the entrywise sum sum_j dK_j |M0^-1 dF/dK_j| on each
cell (:func:`_abs_sum`), so that the constants' signs never meet a triangle inequality over separate
suprema: over the whole Table 1-2 box and the clinical region, sup ||M0^-1 dM|| is bounded by 0.245
(0.14 at sampled vertices of the box). Each constant is finally inflated by 1e-6 relative, far above
the float64 rounding of the grid evaluations.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..errors import ComputationError, ConfigError
from ..fmt import fmt as _fmt

__all__ = ["Region", "PlantSet", "DerivedPremises", "PREMISE_KINDS", "parse_premises", "derive_premises",
           "derived_cached", "premises_dict", "covers_plant", "rests_on",
           "premise_bound", "premises_section", "REGION_LIMITS", "SAFETY"]  # fmt: skip

PREMISE_KINDS = ("assumed", "derived")
#: Relative inflation of every derived constant (far above the float64 rounding of the grid evaluations).
SAFETY = 1e-6
#: The weight of ||d_k M||^2 in the nodes' allocation over the joints: about 2 / lambda_min(M)^2 of the exoskeleton
#: (lambda_min ~ 0.18 kg m^2). It only spreads the nodes; every bound is sound whatever it is.
INVERSE_WEIGHT = 40.0
#: Grid nodes over the q box (at most; spread over the joints the model depends on).
GRID_NODES = 20000
#: (low, high) of the region's and the plant set's numbers ([premises] of a design).
REGION_LIMITS: dict[str, tuple[float, float]] = {
    "q": (-100.0, 100.0),  # rad
    "qd_max": (0.0, 1e3),  # rad/s
    "qdd_max": (0.0, 1e4),  # rad/s^2
    "x2_max": (0.0, 1e3),  # rad/s
    "e2_max": (0.0, 1e3),  # rad/s
    "x1_max": (0.0, 10.0),  # rad
    "initial_x1": (0.0, 10.0),  # rad, ||x1(0)||
    "initial_x2": (0.0, 1e3),  # rad/s, ||x2(0)||
    "initial_e2": (0.0, 1e3),  # rad/s, ||x2(0) - x2_hat(0)|| (the observer starts at the first measurement: e1(0) = 0)
    "tolerance": (0.0, 100.0),  # times the tabulated half-widths
    "friction": (0.0, 1e3),  # N m
    "torque_max": (0.0, 1e6),  # N m per joint
}
_KEYS = {"kind", "conditions", "plant", "controller", "q_min", "q_max", "qd_max", "qdd_max", "x1_max", "x2_max",
         "e2_max", "tolerance", "friction", "initial_x1", "initial_x2", "initial_e2", "torque_max"}  # fmt: skip
#: The model forms the premises may be derived for (the explicit five-joint forms).
PLANT_FORMS = ("full", "paper")


@dataclass(frozen=True)
class Region:
    """Where derived premises hold: q box (rad), reference rate and acceleration bounds, error bounds."""

    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    qd_max: float  # rad/s, ||qd_d||
    qdd_max: float  # rad/s^2, ||qdd_d||
    x1_max: float  # rad, ||x1|| (the guarantee's invariance is checked against it)
    x2_max: float  # rad/s, ||x2||
    e2_max: float  # rad/s, ||x2 - x2_hat||
    initial_x1: float = 0.0  # rad: the initial set, ||x1(0)|| <=
    initial_x2: float = 0.0  # rad/s: ||x2(0)|| <=
    initial_e2: float = 0.0  # rad/s: ||x2(0) - x2_hat(0)|| <= (e1(0) = 0: the observer starts at the measurement)
    torque_max: tuple[float, ...] | None = None  # N m per joint: the actuators' limits the guarantee must stay inside


@dataclass(frozen=True)
class PlantSet:
    """The plants the derived premises cover: model forms, constants' box, rho interval, friction."""

    plant: str  # the plant's model form
    controller: str  # the controller's model form (nominal constants)
    tolerance: float  # the constants in nominal +- tolerance x (Table 1-2 half-width)
    rho_min: float
    rho_max: float
    friction: float  # N m, |tau_f,i| <= friction


@dataclass(frozen=True)
class DerivedPremises:
    """The derived constants and their evidence (every number an upper bound)."""

    c: float
    v: float
    gamma: float
    terms: Mapping[str, float]  # the bounded pieces (inertia, D, eta, gravity, ...), for the record
    grid: Mapping[str, Any]


def _finite_list(v: Any, n: int, *, file: str, key: str) -> tuple[float, ...]:
    from ..config import number_list

    out = number_list(v, n, file=file, key=key)
    lo, hi = REGION_LIMITS["q"]
    for x in out:
        if not lo <= x <= hi:
            raise ConfigError(f"expected angles in [{lo:g}, {hi:g}] rad, found {x!r}", file=file, key=key)
    return out


def parse_premises(doc: Mapping[str, Any] | None, *, source: str, n: int, rho: tuple[float, float]
                   ) -> tuple[str, Region | None, PlantSet | None]:  # fmt: skip
    """The design's ``[premises]`` section: kind, and for derived premises the region and the plant set.

    ``conditions = "NAME"`` reads the shipped defaults ``exo_design/data/premises/NAME.toml``; the
    section's own keys replace them. Every field is checked: an empty or inverted box, a negative or
    non-finite bound, or a number beyond :data:`REGION_LIMITS` raises :class:`ConfigError` naming it.
    """
    from ..config import check_keys, get_range, get_string, read_data_toml, shipped_names

    if doc is None:
        return "assumed", None, None
    check_keys(doc, file=source, where="premises", optional=_KEYS)
    kind = get_string(doc, "kind", file=source, where="premises", default="assumed")
    if kind not in PREMISE_KINDS:
        raise ConfigError(f"expected one of {', '.join(repr(k) for k in PREMISE_KINDS)}, found {kind!r}",
                          file=source, key="premises.kind")  # fmt: skip
    if kind == "assumed":
        extra = sorted(set(doc) - {"kind"})
        if extra:
            raise ConfigError(f"assumed premises take no region or plant set, found {extra[0]!r}", file=source,
                              key=f"premises.{extra[0]}")  # fmt: skip
        return kind, None, None
    table: dict[str, Any] = {}
    if "conditions" in doc:
        name = get_string(doc, "conditions", file=source, where="premises")
        if name not in shipped_names("premises"):
            raise ConfigError(f"expected one of the shipped conditions ({', '.join(shipped_names('premises'))}), "
                              f"found {name!r}", file=source, key="premises.conditions")  # fmt: skip
        table.update(read_data_toml(f"premises/{name}.toml")[0])
    table.update({k: v for k, v in doc.items() if k not in ("kind", "conditions")})
    missing = [k for k in ("q_min", "q_max", "qd_max", "qdd_max", "x1_max", "x2_max", "e2_max") if k not in table]
    if missing:
        raise ConfigError("derived premises need the region: give it or name conditions", file=source,
                          key=f"premises.{missing[0]}")  # fmt: skip
    q_min = _finite_list(table["q_min"], n, file=source, key="premises.q_min")
    q_max = _finite_list(table["q_max"], n, file=source, key="premises.q_max")
    for i, (a, b) in enumerate(zip(q_min, q_max, strict=True)):
        if b < a:
            raise ConfigError(f"expected q_max >= q_min on joint {i + 1}, found [{a!r}, {b!r}] (an empty box)",
                              file=source, key="premises.q_max")  # fmt: skip

    def num(key: str, default: float | None = None) -> float:
        if key not in table and default is not None:
            return default
        lo, hi = REGION_LIMITS[key]
        return get_range(table, key, file=source, where="premises", low=lo, high=hi)

    region = Region(q_min=q_min, q_max=q_max, qd_max=num("qd_max"), qdd_max=num("qdd_max"), x1_max=num("x1_max"),
                    x2_max=num("x2_max"), e2_max=num("e2_max"), initial_x1=num("initial_x1", 0.0),
                    initial_x2=num("initial_x2", 0.0), initial_e2=num("initial_e2", 0.0),
                    torque_max=_torque_max(table, n, source))  # fmt: skip
    plant = get_string(table, "plant", file=source, where="premises", default="full")
    controller = get_string(table, "controller", file=source, where="premises", default="paper")
    for key, form in (("plant", plant), ("controller", controller)):
        if form not in PLANT_FORMS:
            raise ConfigError(f"expected one of {', '.join(repr(f) for f in PLANT_FORMS)} (the explicit five-joint "
                              f"forms), found {form!r}", file=source, key=f"premises.{key}")  # fmt: skip
    if n != 5:
        raise ConfigError(f"derived premises are for the five-joint explicit forms; the design is for {n} joints",
                          file=source, key="premises.kind")  # fmt: skip
    pset = PlantSet(plant=plant, controller=controller, tolerance=num("tolerance", 1.0), rho_min=rho[0],
                    rho_max=rho[1], friction=num("friction", 0.0))  # fmt: skip
    return kind, region, pset


def _torque_max(table: Mapping[str, Any], n: int, source: str) -> tuple[float, ...] | None:
    """``torque_max``: one positive limit per joint (N m), or absent (the actuators deliver any torque)."""
    if "torque_max" not in table:
        return None
    from ..config import number_list

    vals = number_list(table["torque_max"], n, file=source, key="premises.torque_max")
    lo, hi = REGION_LIMITS["torque_max"]
    if not all(lo < x <= hi for x in vals):
        raise ConfigError(f"expected {n} limits in ({lo:g}, {hi:g}] N m, found {list(vals)}", file=source,
                          key="premises.torque_max")  # fmt: skip
    return vals


# --- trig polynomials as numeric tables --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Table:
    """Entries e of a function of q: sum_m coef[j, e, m] phi_m(q) for constant j (0: the constant-free part,
    j >= 1: the coefficient of constant j - 1), phi_m = prod s_k^a c_k^b."""

    exps: np.ndarray  # (n_mono, 2n): exponents of (s_1, c_1, ..., s_n, c_n)
    coef: np.ndarray  # (1 + n_const, n_entries, n_mono)


def _combine(t1: _Table, w1: np.ndarray, t2: _Table, w2: np.ndarray) -> _Table:
    """The table of sum_j w1_j part_j(t1) - sum_j w2_j part_j(t2) on the union of monomials, exactly cancelled."""
    c1, c2 = np.tensordot(w1, t1.coef, axes=1), np.tensordot(w2, t2.coef, axes=1)
    keys = {tuple(r) for r in t1.exps} | {tuple(r) for r in t2.exps}
    monos = sorted(keys)
    index = {m: i for i, m in enumerate(monos)}
    coef = np.zeros((1, c1.shape[0], len(monos)))
    for tab, c, sgn in ((t1, c1, 1.0), (t2, c2, -1.0)):
        for m_i, row in enumerate(tab.exps):
            coef[0, :, index[tuple(row)]] += sgn * c[:, m_i]
    return _Table(exps=np.array(monos, dtype=float), coef=coef)


def _tables(form: str, n: int) -> dict[str, _Table]:
    """M (n x n entries), G (n) and H (n^3: h_i(w) = w^T H_i w) of a form, in its constants, exactly."""
    import sympy as sp

    from ..model.core import build_model
    from ..model.trigpoly import TrigRing, fraction

    sym = build_model(form).sym
    ring = TrigRing(["revolute"] * n, sym.constants)
    nk = ring.n_kin
    n_const = len(sym.constants)
    M = [[ring.from_expr(sym.M[i, j]) for j in range(n)] for i in range(n)]
    if sym.christoffel:
        h = ring.velocity_torque(M)
    else:
        qd = sp.Matrix(sym.qd)
        Cq = sym.C * qd
        h = tuple(ring.from_expr(sp.expand(Cq[i])) for i in range(n))
    G = [ring.from_expr(sym.G[i]) for i in range(n)]
    v_gens = [ring._v[k] for k in range(n)]

    def build(entries: list[dict[tuple[int, ...], dict[int, float]]]) -> _Table:
        monos = sorted({m for e in entries for m in e})
        index = {m: i for i, m in enumerate(monos)}
        coef = np.zeros((1 + n_const, len(entries), max(1, len(monos))))
        for ei, e in enumerate(entries):
            for m, parts in e.items():
                for j, cf in parts.items():
                    coef[j, ei, index[m]] += cf
        exps = np.array([[m[ring._s[k]] if t == 0 else m[ring._c[k]] for k in range(n) for t in (0, 1)]
                         for m in monos] or [[0] * (2 * n)], dtype=float)  # fmt: skip
        return _Table(exps=exps, coef=coef)

    def entry(p: Any, what: str, quad: tuple[int, int] | None = None) -> dict[tuple[int, ...], dict[int, float]]:
        out: dict[tuple[int, ...], dict[int, float]] = {}
        for monom, cf in p.items():
            kin, con = monom[:nk], monom[nk:]
            if sum(con) > 1:
                raise ComputationError(f"cannot bound the term {what}: it is not linear in the model's constants")
            j = 0 if sum(con) == 0 else 1 + int(np.argmax(con))
            vpart = tuple(kin[g] for g in v_gens)
            if quad is None and any(vpart):
                raise ComputationError(f"cannot bound the term {what}: it depends on the rates")
            if quad is not None:
                a, b = quad
                want = [0] * n
                want[a] += 1
                want[b] += 1
                if list(vpart) != want:
                    continue
            q_only = tuple(0 if g in v_gens else e for g, e in enumerate(kin))
            w = 1.0 if quad is None or quad[0] == quad[1] else 0.5  # w^T H w: an off-diagonal term splits in two
            out.setdefault(q_only, {})
            out[q_only][j] = out[q_only].get(j, 0.0) + w * float(fraction(cf))
        return out

    for i, hi in enumerate(h):
        for monom in hi.keys():
            if sum(monom[g] for g in v_gens) != 2:
                raise ComputationError(f"cannot bound the term C(q, qd) qd (row {i + 1}): not quadratic in the rates")
    Hent = [entry(h[i], f"C(q, qd) qd (row {i + 1})", (min(a, b), max(a, b)))
            for i in range(n) for a in range(n) for b in range(n)]  # fmt: skip
    return {"M": build([entry(M[i][j], f"M[{i + 1},{j + 1}]") for i in range(n) for j in range(n)]),
            "G": build([entry(G[i], f"G[{i + 1}]") for i in range(n)]),
            "H": build(Hent)}  # fmt: skip


# --- the derivation ----------------------------------------------------------------------------------------------


class _Grid:
    """Nodes over the q box and, per table, the monomials and their first derivatives at the nodes.

    A cell is the box of half-widths ``half`` around a node (the cells cover the box). On a cell,
    F(q_g + dq) = F_g + sum_k dq_k dF_k(q_g) + R with ||R||_F <= (1/2) sum_kl B2_kl h_k h_l, B2_kl the
    global bound of ||d_k d_l F||_F; a convex function of F (a norm) is largest, and a concave one
    (lambda_min) smallest, at a vertex of the linearisation's box.
    """

    def __init__(self, q_min: Sequence[float], q_max: Sequence[float], weights: np.ndarray, nodes: int) -> None:
        n = len(q_min)
        width = np.array(q_max, dtype=float) - np.array(q_min, dtype=float)
        self.active = [k for k in range(n) if weights[k] > 0 and width[k] > 0]
        scale = np.array([width[k] * math.sqrt(weights[k]) for k in self.active])
        counts = np.ones(n, dtype=int)
        if self.active:
            # nodes per joint in proportion to width x sqrt(curvature), their product within the budget
            f = (nodes / np.prod(np.maximum(scale, 1e-300))) ** (1.0 / len(self.active))
            for k, s in zip(self.active, scale, strict=True):
                counts[k] = max(2, int(s * f) + 1)
            while np.prod(counts) > nodes and counts.max() > 2:
                counts[int(np.argmax(counts))] -= 1
        axes, self.half = [], np.zeros(n)
        for k in range(n):
            if counts[k] > 1:
                axes.append(np.linspace(q_min[k], q_max[k], counts[k]))
                self.half[k] = 0.5 * width[k] / (counts[k] - 1)
            else:
                axes.append(np.array([0.5 * (q_min[k] + q_max[k])]))
        self.Q = np.array(list(itertools.product(*axes)))
        self.counts = counts
        self.S, self.C = np.sin(self.Q), np.cos(self.Q)
        self.h = self.half[self.active]
        self.signs = np.array(list(itertools.product((-1.0, 1.0), repeat=len(self.active))) or [[]])
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def P(self) -> int:
        return int(self.Q.shape[0])

    def basis(self, tab: _Table) -> tuple[np.ndarray, np.ndarray]:
        """phi (P, n_mono) and d phi / d q_k (n_active, P, n_mono) at the nodes."""
        hit = self._cache.get(id(tab))
        if hit is not None:
            return hit
        ex = tab.exps
        P, nm = self.P, ex.shape[0]
        factors = []  # per joint: s^a c^b at the nodes, and its derivative
        for k in range(self.S.shape[1]):
            a, b = ex[:, 2 * k], ex[:, 2 * k + 1]
            s, c = self.S[:, k : k + 1], self.C[:, k : k + 1]
            val = s**a * c**b
            der = (a * s ** np.maximum(a - 1, 0) * c ** (b + 1) - b * s ** (a + 1) * c ** np.maximum(b - 1, 0))
            factors.append((val, der))
        phi = np.ones((P, nm))
        for val, _ in factors:
            phi *= val
        dphi = np.empty((len(self.active), P, nm))
        for i, k in enumerate(self.active):
            acc = np.ones((P, nm))
            for j, (val, der) in enumerate(factors):
                acc *= der if j == k else val
            dphi[i] = acc
        self._cache[id(tab)] = (phi, dphi)
        return phi, dphi

    def taylor(self, tab: _Table, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Values F (P, E), gradients dF (n_active, P, E), and the global bounds: B2 (n_active x n_active) on
        ||d_k d_l F||_F and L1 (n_active) on ||d_k F||_F."""
        coef = np.tensordot(w, tab.coef, axes=1)  # (E, n_mono)
        phi, dphi = self.basis(tab)
        used = np.nonzero(np.abs(coef).max(axis=0) > 0)[0]  # the monomials these weights touch (exact zeros skipped)
        coef, phi, dphi = coef[:, used], phi[:, used], dphi[:, :, used]
        deg = (tab.exps[used][:, 0::2] + tab.exps[used][:, 1::2])[:, self.active]  # (n_mono, n_active)
        L2 = np.einsum("em,mk,ml->ekl", np.abs(coef), deg, deg, optimize=True)
        B2 = np.sqrt((L2**2).sum(axis=0))
        dF = dphi @ coef.T
        # sup over the box of ||d_k F||_F: its largest node value plus the second derivatives over a cell
        # (tighter than the global coefficient bound ||(|coef| deg)_e|| by the box's smallness; the smaller is kept)
        L1_global = np.linalg.norm(np.abs(coef) @ deg, axis=0)
        L1_local = np.sqrt((dF**2).sum(axis=2)).max(axis=1) + B2 @ self.h if self.active else L1_global
        return phi @ coef.T, dF, B2, np.minimum(L1_global, L1_local)

    def second(self, B2: np.ndarray) -> float:
        """(1/2) sum_kl B2_kl h_k h_l: the cell's second-order remainder."""
        return 0.5 * float(self.h @ B2 @ self.h) if self.active and B2.size else 0.0

    def vertices(self, F: np.ndarray, dF: np.ndarray) -> np.ndarray:
        """The linearisation at every vertex of every cell: (P, n_vertices, E)."""
        if not self.active:
            return F[:, None, :]
        step = np.einsum("vk,k,kpe->pve", self.signs, self.h, dF)
        return F[:, None, :] + step

    def sup_norm(self, F: np.ndarray, dF: np.ndarray, B2: np.ndarray, shape: tuple[int, ...], norm: str) -> float:
        """sup over the box of ||F(q)|| ("2": spectral norm of a matrix; "F": Frobenius / Euclidean)."""
        Vx = self.vertices(F, dF)
        if norm == "2":
            vals = np.linalg.norm(Vx.reshape(*Vx.shape[:2], *shape), 2, axis=(-2, -1))
        else:
            vals = np.sqrt((Vx**2).sum(axis=-1))
        return float(vals.max()) + self.second(B2)

    def inf_eig(self, F: np.ndarray, dF: np.ndarray, B2: np.ndarray, n: int) -> float:
        """inf over the box of lambda_min(F(q)) of a symmetric matrix field (Weyl on the remainder)."""
        Vx = self.vertices(F, dF).reshape(self.P, -1, n, n)
        Vx = 0.5 * (Vx + np.swapaxes(Vx, -1, -2))
        return float(np.linalg.eigvalsh(Vx)[..., 0].min()) - self.second(B2)


def _through(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, L1M: np.ndarray, B2M: np.ndarray, m0: float,
             W: np.ndarray, dW: np.ndarray, L1W: np.ndarray, B2W: np.ndarray,
             n: int) -> tuple[np.ndarray, np.ndarray, float, float]:  # fmt: skip
    """f = M^-1 W at the nodes (P, n, e), its gradients (n_active, P, n, e), and the second-order factors.

    At the nodes f and d_k f = M^-1 (d_k W - d_k M f) are exact; its second derivatives,
    d_kl f = M^-1 (d_kl W - d_kl M f - d_k M d_l f - d_l M d_k f), are bounded from ||M^-1|| <= m0,
    ||d_k M|| <= L1M_k, ||d_kl M|| <= B2M_kl, the same of W, and F = sup ||f||_F itself
    (||d_k f|| <= m0 (L1W_k + L1M_k F)): the cell's remainder is at most s_a + s_b F.
    """
    P = grid.P
    Wm = W.reshape(P, n, -1)
    f = np.einsum("pab,pbe->pae", Minv, Wm)
    df = np.empty((len(grid.active), P, n, Wm.shape[2]))
    for i in range(len(grid.active)):
        dMi = dM[i].reshape(P, n, n)
        df[i] = np.einsum("pab,pbe->pae", Minv, dW[i].reshape(P, n, -1) - np.einsum("pab,pbe->pae", dMi, f))
    alpha = m0 * (B2W + m0 * (np.outer(L1M, L1W) + np.outer(L1W, L1M)))
    beta = m0 * (B2M + 2.0 * m0 * np.outer(L1M, L1M))
    s_a, s_b = grid.second(alpha), grid.second(beta)
    if not s_b < 0.5:
        raise ComputationError(f"cannot bound a term through M(q)^-1 on this grid (second-order factor {s_b:.3g}); "
                               "shrink the box")  # fmt: skip
    return f, df, s_a, s_b


def _composite(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, L1M: np.ndarray, B2M: np.ndarray, m0: float,
               W: np.ndarray, dW: np.ndarray, L1W: np.ndarray, B2W: np.ndarray, shape: tuple[int, ...], norm: str,
               n: int) -> float:  # fmt: skip
    """sup over the box of ||f||, f = M^-1 W (W: n rows, trailing entries flattened).

    With the node values, gradients and the remainder s_a + s_b F of :func:`_through`, the cell bound
    reads F <= lin + s_a + s_b F, whence F <= (lin + s_a) / (1 - s_b) (s_b < 1/2).
    """
    P = grid.P
    f, df, s_a, s_b = _through(grid, Minv, dM, L1M, B2M, m0, W, dW, L1W, B2W, n)
    f = f.reshape(P, -1)
    df = df.reshape(len(grid.active), P, f.shape[1])  # no joint varies: no gradients, and the bound is the node's
    lin = grid.sup_norm(f, df, np.zeros((0, 0)), shape, norm)
    lin_F = lin if norm == "F" else grid.sup_norm(f, df, np.zeros((0, 0)), shape, "F")
    F = (lin_F + s_a) / (1.0 - s_b)
    return lin + s_a + s_b * F


def _abs_sum(grid: _Grid, Minv: np.ndarray, dM: np.ndarray, L1M: np.ndarray, B2M: np.ndarray, m0: float,
             pieces: Sequence[tuple[_Table, np.ndarray]], shape: tuple[int, ...], norm: str,
             n: int) -> float:  # fmt: skip
    """sup over the q box of || sum_i |M0^-1 F_i(q)| || (entrywise absolute values; F_i = tab_i with weights w_i).

    This bounds ||M0^-1 sum_i s_i F_i|| for every |s_i| <= 1: both norms used here (spectral and Frobenius) are
    monotone on entrywise non-negative matrices. With s_i = +-1 on the constants' pieces (F_j = dK_j dF/dK_j), it
    is the constants' box, whose signs thus never meet a triangle inequality over separate suprema. On a cell,
    |f_i(q)| <= |f_i(q_g)| + sum_k h_k |d_k f_i(q_g)| + R_i entrywise, R_i the cell's Frobenius remainder
    (:func:`_through`), and ||N_lin + E||_2 <= ||N_lin||_2 + ||E||_F.
    """
    P = grid.P
    acc = None
    rem = 0.0
    for tab, w in pieces:
        F, dF, B2, L1 = grid.taylor(tab, w)
        if not (F.any() or dF.any()):
            continue
        f, df, s_a, s_b = _through(grid, Minv, dM, L1M, B2M, m0, F, dF, L1, B2, n)
        node = np.abs(f).reshape(P, -1)
        if grid.active:
            node = node + np.einsum("k,kpe->pe", grid.h, np.abs(df).reshape(len(grid.active), P, node.shape[1]))
        F_sup = (float(np.sqrt((node**2).sum(axis=1)).max()) + s_a) / (1.0 - s_b)
        acc = node if acc is None else acc + node
        rem += s_a + s_b * F_sup
    if acc is None:
        return 0.0
    if norm == "2":
        vals = np.linalg.norm(acc.reshape(P, *shape), 2, axis=(-2, -1))
    else:
        vals = np.sqrt((acc**2).sum(axis=1))
    return float(vals.max()) + rem


def _unit_pieces(tab: _Table, dK: np.ndarray) -> list[tuple[_Table, np.ndarray]]:
    """The constants' box of a table: one piece dK_j dF/dK_j per constant with a non-zero half-width."""
    out = []
    for j in np.nonzero(dK)[0]:
        e = np.zeros(1 + dK.size)
        e[1 + j] = dK[j]
        out.append((tab, e))
    return out


def derive_premises(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES) -> DerivedPremises:
    """Constants c, v, gamma that bound ||delta|| over ``region`` for every plant of ``pset`` (module docstring).

    Raises
    ------
    ComputationError
        When a term cannot be bounded (the inertia may be singular over the box, a perturbation
        as large as the inertia itself, a non-finite bound), naming the term.
    """
    from ..model.core import build_model
    from ..parameters import load_parameters

    n = len(region.q_min)
    T = _tables(pset.plant, n)
    Th = _tables(pset.controller, n) if pset.controller != pset.plant else T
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
    P = grid.P

    M0, dM0, B2M, L1M = grid.taylor(T["M"], w0)
    lam0 = grid.inf_eig(M0, dM0, B2M, n)
    if not lam0 > 0:
        raise ComputationError("cannot bound the term M(q)^-1: lambda_min(M) is not bounded away from 0 over the "
                               f"box (bound {lam0:.4g}); shrink q_min, q_max")  # fmt: skip
    m0 = 1.0 / lam0
    Minv = np.linalg.inv(0.5 * (M0.reshape(P, n, n) + np.swapaxes(M0.reshape(P, n, n), 1, 2)))

    def through(W: np.ndarray, dW: np.ndarray, B2W: np.ndarray, L1W: np.ndarray, shape: tuple[int, ...],
                norm: str) -> float:  # fmt: skip
        """sup_q ||M0(q)^-1 W(q)|| ("2": spectral norm of the n x n result; "F": Frobenius / Euclidean)."""
        return _composite(grid, Minv, dM0, L1M, B2M, m0, W, dW, L1W, B2W, shape, norm, n)

    def box(tab: _Table, shape: tuple[int, ...], norm: str, *extra: tuple[_Table, np.ndarray]) -> float:
        """sup ||M0^-1 (dF + extra)|| over the q box and the constants' box (dF: what the box adds to F)."""
        return _abs_sum(grid, Minv, dM0, L1M, B2M, m0, [*extra, *_unit_pieces(tab, dK)], shape, norm, n)

    eps_M = box(T["M"], (n, n), "2")  # sup ||M0^-1 dM||
    if not eps_M < 1:
        raise ComputationError(f"cannot bound the term M(q)^-1 over the plant set: the constants' box moves "
                               f"M0^-1 M by {eps_M:.4g}, not below 1")  # fmt: skip
    shrink = 1.0 / (1.0 - eps_M)  # ||(I + M0^-1 dM)^-1||: M^-1 = (I + M0^-1 dM)^-1 M0^-1

    one = np.ones(1)
    Nt = _combine(Th["M"], wh, T["M"], w0)  # Mh - M0, as one trig polynomial (its terms cancel exactly)
    d0 = through(*grid.taylor(Nt, one), (n, n), "2")  # D0 = M0^-1 (Mh - M0) = M0^-1 Mh - I
    # D = M^-1 Mh - I = (I + M0^-1 dM)^-1 M0^-1 (Mh - M0 - dM): the nominal difference and the box together
    d = shrink * (min(d0 + eps_M, box(T["M"], (n, n), "2", (Nt, one))) if eps_M > 0 else d0)
    grav = max(through(*grid.taylor(_combine(Th["G"], r * wh, T["G"], w0), one), (n,), "F")
               for r in (pset.rho_min, pset.rho_max))  # rho Gh - G0: convex in rho, so its ends  # fmt: skip
    grav = shrink * (grav + box(T["G"], (n,), "F"))
    H0, dH0, B2H, L1H = grid.taylor(T["H"], w0)
    Hh, dHh, B2Hh, L1Hh = grid.taylor(Th["H"], wh)
    eta = shrink * (through(H0, dH0, B2H, L1H, (n * n * n,), "F") + box(T["H"], (n * n * n,), "F"))
    eta_h = shrink * through(Hh, dHh, B2Hh, L1Hh, (n * n * n,), "F")
    m = shrink * m0  # sup ||M^-1|| over the plant set
    r_hi = pset.rho_max
    one_minus = max(abs(1.0 - pset.rho_min), abs(1.0 - pset.rho_max))
    V, E, X2 = region.qd_max, region.e2_max, region.x2_max
    fric = m * pset.friction * math.sqrt(n)
    c = r_hi * eta_h * (2.0 * (V + E) + X2) + eta * (2.0 * V + X2)
    v = (one_minus + r_hi * d) * region.qdd_max + r_hi * eta_h * (V + E) ** 2 + eta * V**2 + grav + fric
    gamma = r_hi * d
    terms = {"lambda_min_M": lam0, "inverse_inertia": m, "D": d, "eta_plant": eta, "eta_controller": eta_h,
             "gravity": grav, "friction": fric, "inertia_box": eps_M,
             "qdd_term": (one_minus + r_hi * d) * region.qdd_max}  # fmt: skip
    # The controller's torque, per joint, for the guarantee's check against the actuators' limits:
    # |tau_i| <= sup ||Mh_i,:|| ||qdd_d - u|| + sup ||Hh_i||_F ||qd_hat||^2 + sup |Gh_i| (nominal constants, exactly)
    for name, (tab, shape) in {"Mh_row": (Th["M"], n), "Hh": (Th["H"], n * n), "Gh": (Th["G"], 1)}.items():
        F, dF, B2, _ = grid.taylor(tab, wh)
        for i in range(n):
            sel = slice(i * shape, (i + 1) * shape)
            terms[f"{name}_{i + 1}"] = grid.sup_norm(F[:, sel], dF[:, :, sel], B2, (shape,), "F")
    for name, x in {"c": c, "v": v, "gamma": gamma, **terms}.items():
        if not math.isfinite(x):
            raise ComputationError(f"cannot bound the term {name}: the bound is not finite")
    up = 1.0 + SAFETY
    info = {"nodes": int(P), "per_joint": [int(x) for x in grid.counts], "half_spacing": [float(h) for h in grid.half],
            "second_order_M": grid.second(B2M)}  # fmt: skip
    return DerivedPremises(c=c * up, v=v * up, gamma=gamma * up, terms={k: float(x) for k, x in terms.items()},
                           grid=info)  # fmt: skip


#: The derivation's method, in the cache key: raise it whenever the bounds' arithmetic changes.
METHOD = 4


def _key(region: Region, pset: PlantSet, nodes: int) -> str:
    """Everything a derivation depends on: the region, the plant set, the grid, the method, the model forms'
    expressions (their compiled keys) and the constants' table (nominal values and half-widths)."""
    from ..model.core import build_model
    from ..parameters import load_parameters
    from ..version import __version__

    table = load_parameters(which="corrected")
    forms = {f: build_model(f).compiled.key for f in {pset.plant, pset.controller}}
    from ..cache import code_key

    text = json.dumps({"region": asdict(region), "plant_set": asdict(pset), "version": __version__, "nodes": nodes,
                       "code": code_key(),
                       "safety": SAFETY, "method": METHOD, "forms": forms,
                       "constants": [list(table.names), list(table.values), list(table.tolerances)]},
                      sort_keys=True)  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()


def derived_cached(region: Region, pset: PlantSet, *, nodes: int = GRID_NODES) -> DerivedPremises:
    """:func:`derive_premises`, cached on disk (``<cache>/premises``) by the region, the plant set, the grid and the
    package version and source; a damaged entry is derived again, an unwritable cache tolerated."""
    from ..cache import build_once, cache_dir
    from ..io import atomic_write_text

    path = cache_dir() / "premises" / f"{_key(region, pset, nodes)}.json"

    def cached() -> DerivedPremises | None:
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
            out = DerivedPremises(c=float(d["c"]), v=float(d["v"]), gamma=float(d["gamma"]), terms=dict(d["terms"]),
                                  grid=dict(d["grid"]))  # fmt: skip
            if all(math.isfinite(x) and x >= 0 for x in (out.c, out.v, out.gamma)):
                return out
        except (OSError, ValueError, KeyError, TypeError):
            pass
        return None

    def compute() -> DerivedPremises:
        out = derive_premises(region, pset, nodes=nodes)
        try:
            atomic_write_text(path, json.dumps({"c": out.c, "v": out.v, "gamma": out.gamma, "terms": dict(out.terms),
                                                "grid": dict(out.grid)}, allow_nan=False))  # fmt: skip
        except ConfigError:
            pass  # a read-only cache: derive every time
        return out

    return build_once(path, cached, compute)  # another process deriving the same premises: wait for it


def premises_dict(region: Region, pset: PlantSet) -> dict[str, Any]:
    """The resolved [premises] section of a derived design (its canonical content: conditions applied)."""
    out: dict[str, Any] = {"kind": "derived", **asdict(region), **asdict(pset)}
    out["q_min"], out["q_max"] = list(region.q_min), list(region.q_max)
    if region.torque_max is None:
        del out["torque_max"]  # absent: no limits (TOML has no null)
    else:
        out["torque_max"] = list(region.torque_max)
    del out["rho_min"], out["rho_max"]  # the design's [uncertainty] interval
    return out


def premises_section(kind: str, *, c: float, v: float, region: Region | None, pset: PlantSet | None,
                     derived: DerivedPremises | None) -> dict[str, Any]:  # fmt: skip
    """The certificate's ``premises`` section: what the verdict rests on."""
    if kind == "assumed":
        return {"kind": "assumed", "c": c, "v": v, "gamma": 0.0,
                "form": "||delta|| <= c (||x1|| + ||x2||) + v (Assumption 1), typed into the design",
                "checked_against_plant": False}  # fmt: skip
    assert derived is not None and region is not None and pset is not None
    return {"kind": "derived", "c": derived.c, "v": derived.v, "gamma": derived.gamma,
            "form": "||delta|| <= c (||x1|| + ||x2||) + v + gamma ||u||, for every plant of the plant set over the "
                    "region (exo_design.design.premises)",
            "checked_against_plant": True, "region": asdict(region), "plant_set": asdict(pset),
            "evidence": {"terms": dict(derived.terms), "grid": dict(derived.grid), "safety": SAFETY}}  # fmt: skip


def covers_plant(section: Mapping[str, Any], *, plant_form: str, controller_form: str,
                 constants: Mapping[str, float]) -> bool:
    """Whether a derived premise's plant set holds this plant: the same model forms, every constant within
    nominal +- tolerance x its tabulated half-width (relative slack 1e-12). Assumed premises cover every plant."""
    if section["kind"] != "derived":
        return True
    ps = section["plant_set"]
    if plant_form != ps["plant"] or controller_form != ps["controller"]:
        return False
    from ..parameters import load_parameters

    table = load_parameters(which="corrected")
    for name, x in constants.items():
        if name not in table.nominal:
            return False
        half = float(ps["tolerance"]) * table.tolerance[name]
        if abs(x - table.nominal[name]) > half + 1e-12 * max(1.0, abs(table.nominal[name])):
            return False
    return True


def premise_bound(section: Mapping[str, Any], *, x1: np.ndarray, x2: np.ndarray, e2: np.ndarray, u: np.ndarray,
                  q: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray, rho: np.ndarray, friction: np.ndarray,
                  clipped: np.ndarray) -> np.ndarray:  # fmt: skip
    """The premise's bound on ||delta|| at each sample (rad/s^2); NaN where a derived premise does not apply.

    Arrays are (samples, n) (``clipped``: (samples,) bool, the torque at a limit). Derived premises
    apply where q is in the box, the reference's rate and acceleration and the errors within their
    bounds, rho the same on every joint and in the interval, the friction within its level and the
    torque inside its limits.
    """
    nx = np.linalg.norm(x1, axis=1) + np.linalg.norm(x2, axis=1)
    c, v, g = float(section["c"]), float(section["v"]), float(section.get("gamma", 0.0))
    bound = c * nx + v + g * np.linalg.norm(u, axis=1)
    if section["kind"] != "derived":
        return bound
    reg, ps = section["region"], section["plant_set"]
    tol = 1e-9
    inside = ((q >= np.asarray(reg["q_min"]) - tol).all(axis=1) & (q <= np.asarray(reg["q_max"]) + tol).all(axis=1)
              & (np.linalg.norm(qd_d, axis=1) <= reg["qd_max"] * (1 + tol))
              & (np.linalg.norm(qdd_d, axis=1) <= reg["qdd_max"] * (1 + tol))
              & (np.linalg.norm(x2, axis=1) <= reg["x2_max"]) & (np.linalg.norm(e2, axis=1) <= reg["e2_max"])
              & (np.ptp(rho, axis=1) <= tol) & (rho[:, 0] >= ps["rho_min"] - tol) & (rho[:, 0] <= ps["rho_max"] + tol)
              & (np.abs(friction) <= ps["friction"] + tol).all(axis=1) & ~clipped)  # fmt: skip
    return np.where(inside, bound, np.nan)


def rests_on(cert: Mapping[str, Any]) -> str:
    """One sentence: what the certificate's verdict rests on (premises) and what it guarantees (x1_bound)."""
    p, g = cert["premises"], cert.get("guarantee") or {}
    consts = f"c = {_fmt(p['c'], digits=3)}, v = {_fmt(p['v'], digits=3)}"
    if p["kind"] == "derived":
        ps = p["plant_set"]
        text = (f"premises derived for a plant set (form {ps['plant']}, constants within {_fmt(ps['tolerance'])} x "
                f"their Table 1-2 tolerance, ρ in the design's interval, friction up to {_fmt(ps['friction'])} N m) "
                f"over a region: {consts}, γ = {_fmt(p['gamma'], digits=3)}")  # fmt: skip
    else:
        text = f"premises assumed ({consts} typed into the design, not checked against a plant)"
    if g.get("x1_bound") is not None:
        text += f"; guaranteed ‖x₁‖ ≤ {_fmt(g['x1_bound'], digits=3)} rad after the last switch"
        if g.get("ratio") is not None:
            text += f" ({_fmt(g['ratio'], digits=3)} times the simulated worst case of the linear loop)"
        if g.get("invariant") is not None:
            text += "; the guaranteed set " + ("stays inside the region" if g["invariant"] else
                                               "leaves the region (no guarantee on the plant)")  # fmt: skip
    return text + "."
