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
cell (:func:`.grid._abs_sum`), so that the constants' signs never meet a triangle inequality over separate
suprema, and the second-order remainder is that of the signed sum, once (its derivatives bounded entry by
entry by the pieces' sums), not one per constant. The grid gives every varying joint at least three nodes
(:data:`.grid.MIN_NODES`). Over the whole Table 1-2 box and the clinical region, sup ||M0^-1 dM|| is
bounded by 0.200 (0.148 at sampled vertices of the box) and sup ||M^-1 Mh - I|| by 0.266 (0.159).
Each constant is finally inflated by 1e-6 relative, far above
the float64 rounding of the grid evaluations.

The rooms: :mod:`.region` (the region, the plant set and the ``[premises]`` reader), :mod:`.tables` (the
model's entries as exact trig-polynomial tables), :mod:`.grid` (cells, Taylor remainders, terms through
M^-1), :mod:`.derive` (c, v, gamma and their cache) and :mod:`.section` (the certificate's section, the
plant set's cover and the premise's bound on a run).
"""

from .derive import METHOD, derive_premises, derived_cached
from .region import (
    GRID_NODES,
    PLANT_FORMS,
    PREMISE_KINDS,
    REGION_LIMITS,
    SAFETY,
    DerivedPremises,
    PlantSet,
    Region,
    parse_premises,
)
from .section import covers_plant, premise_bound, premises_dict, premises_section, rests_on

__all__ = ["Region", "PlantSet", "DerivedPremises", "PREMISE_KINDS", "PLANT_FORMS", "parse_premises",
           "derive_premises", "derived_cached", "premises_dict", "covers_plant", "rests_on", "premise_bound",
           "premises_section", "REGION_LIMITS", "SAFETY", "GRID_NODES", "METHOD"]  # fmt: skip
