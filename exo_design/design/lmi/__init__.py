"""The LMI side of the certificate: quadratic stability of the loop that runs, its bounds and its section.

What it proves, and from what. For the per-joint closed loop A_cl(rho, eps) of the paper's proof (eq. 3
with the observer error), a P > 0 and S-procedure multipliers such that V = xi^T P xi decreases for every
delta admitted by the premises (Assumption 1: ||delta|| <= c (||x1|| + ||x2||) + v, plus gamma ||u|| when
derived) at both rho vertices: hence for every rho(t) in [rho_min, rho_max]. Every answer of a solver is
mapped back to the original coordinates and checked in float64 by eigenvalues before it is evidence.

* :mod:`.problem`: the loop, the LMI, its solves (cvxpy with Clarabel, SCS as a fallback), the float64
  check of evidence and eps*_LMI by scan and bisection;
* :mod:`.bounds`: what verified evidence bounds (the ultimate sets of V for a bias v), and the simulated
  worst case of admissible deltas to compare them with;
* :mod:`.tight`: the guarantee's own decay-margin evidence and its tight set;
* :mod:`.section`: the certificate's ``lmi`` section, computed or re-checked from its entries.
* :mod:`.blocks`: the one float64 checker every route's evidence goes through (signs, margins, levels).
"""

from .blocks import STRICTNESS
from .problem import (
    B_DELTA,
    R_GRID,
    S_GRID,
    LmiAttempt,
    LmiEvidence,
    LmiScan,
    check_evidence,
    closed_loop,
    command_row,
    eps_star_lmi,
    solve_lmi,
)

__all__ = ["LmiEvidence", "LmiScan", "LmiAttempt", "closed_loop", "command_row", "check_evidence", "solve_lmi",
           "eps_star_lmi", "R_GRID", "S_GRID", "STRICTNESS", "B_DELTA"]  # fmt: skip
