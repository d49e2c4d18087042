"""The SDP solver's call: quiet, and a new solver at every solve (a certificate is a function of its design)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

__all__ = ["solve_quietly"]


def solve_quietly(prob: Any, solver: str = "CLARABEL", **opts: Any) -> str | None:
    """Solve a cvxpy problem with the libraries' warnings kept off the terminal; the name of the error it raised
    (a solver failure, a value or arithmetic error), or None. Its answer is never trusted here: the callers check
    what it returns in float64.

    Every solve starts a new solver (``warm_start=False``): cvxpy would otherwise hand a cached problem's new data
    to the solver of its previous solve (Clarabel's ``update``, which keeps the first data's equilibration), and the
    evidence of a design, and the levels a saturated controller takes from it, would depend on what the process had
    solved before (2e-5 relative on P)."""
    import cvxpy as cp

    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            prob.solve(solver=solver, **{"warm_start": False, **opts})
    except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
        return type(exc).__name__
    return None
