"""Gains of eq. (3): K = [k1 I, k2 I], L = [l1 I, l2 I]^T, and the Hurwitz matrices A_K, A_L.

Per joint the plant is the double integrator (A1, B1) = ([[0, 1], [0, 0]], [0, 1]^T) measured
through C1 = [1, 0] (the position error; MODEL_NOTES section 7 on the printed "C = [0 I]").
Controller poles p1, p2 give A1 + B1 [k1, k2] = [[0, 1], [k1, k2]] with those eigenvalues, and
observer poles give A1 + [l1, l2]^T C1 = [[l1, 1], [l2, 0]]; both by python-control's pole
placement (``control.acker`` when the poles repeat, which ``control.place`` refuses).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, NotHurwitzError
from .spec import Design

__all__ = ["Gains", "design_gains", "plant_matrices", "N_JOINTS"]

N_JOINTS = 5
A1 = np.array([[0.0, 1.0], [0.0, 0.0]])
B1 = np.array([[0.0], [1.0]])
C1 = np.array([[1.0, 0.0]])


@dataclass(frozen=True)
class Gains:
    """k1, k2, l1, l2 and the 2n x 2n matrices of Lemma 1 (eps = 1), n the design's joints.

    Attributes
    ----------
    k1, k2, l1, l2 : float
    A, B, C : numpy.ndarray
        A = [[0, I], [0, 0]], B = [0, I]^T, C = [I, 0] (I the n x n identity; n = 5 for the paper).
    K, L : numpy.ndarray
        K = [k1 I, k2 I] (n x 2n), L = [l1 I, l2 I]^T (2n x n).
    A_K, A_L : numpy.ndarray
        A + BK and A + LC.
    """

    k1: float
    k2: float
    l1: float
    l2: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K: np.ndarray
    L: np.ndarray
    A_K: np.ndarray
    A_L: np.ndarray


def plant_matrices(n: int = N_JOINTS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, B, C of eq. (2) for n joints, with the output the position error (C = [I 0])."""
    eye = np.eye(n)
    return np.kron(A1, eye), np.kron(B1, eye), np.kron(C1, eye)


def _place(A: np.ndarray, B: np.ndarray, poles: tuple[complex, complex], *, file: str, key: str) -> np.ndarray:
    """State feedback F with eig(A - B F) = poles, by python-control.

    Raises
    ------
    ConfigError
        When python-control cannot place the poles, or the gains it returns are not finite
        (naming the file and the field).
    """
    import warnings

    from ..cache import memo_arrays

    p = np.array(poles, dtype=complex)
    method = "acker" if np.isclose(p[0], p[1]) else "place"

    def solve() -> list[np.ndarray]:
        import control

        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            return [np.atleast_2d(np.asarray(getattr(control, method)(A, B, p), dtype=float))]

    try:  # python-control's answer, kept on disk by its inputs (importing it takes a second)
        (F,) = memo_arrays(f"control-{method}", "control", [A, B, p], solve)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ConfigError(f"python-control cannot place these poles ({exc})", file=file, key=key) from None
    if not np.isfinite(F).all():
        raise ConfigError(f"pole placement gave non-finite gains {F.ravel().tolist()}", file=file, key=key)
    return F


def design_gains(design: Design) -> Gains:
    """The gains of a design (from poles or coefficients), checked Hurwitz.

    Raises
    ------
    NotHurwitzError
        When A_K or A_L is not Hurwitz; the message names the offending eigenvalues and the field.
    """
    if design.controller_poles is not None:
        F = _place(A1, B1, design.controller_poles, file=design.source, key="gains.controller_poles")  # K = -F
        k1, k2 = (-F).ravel()
    else:
        k1, k2 = design.k  # type: ignore[misc]
    if design.observer_poles is not None:
        F = _place(A1.T, C1.T, design.observer_poles, file=design.source, key="gains.observer_poles")  # L = -F^T
        l1, l2 = (-F).ravel()
    else:
        l1, l2 = design.l  # type: ignore[misc]
    n = design.joints
    A, B, C = plant_matrices(n)
    eye = np.eye(n)
    K = np.hstack([k1 * eye, k2 * eye])
    L = np.vstack([l1 * eye, l2 * eye])
    A_K, A_L = A + B @ K, A + L @ C
    k_field = "gains.controller_poles" if design.controller_poles else "gains.k1"
    l_field = "gains.observer_poles" if design.observer_poles else "gains.l1"
    for name, M, field in (("A_K = A + BK", A_K, k_field), ("A_L = A + LC", A_L, l_field)):
        ev = np.linalg.eigvals(M[np.ix_([0, n], [0, n])])  # one joint's 2 x 2 block
        bad = [complex(z) for z in ev if z.real >= 0]
        if bad:
            text = ", ".join(f"{z.real:g}{z.imag:+g}j" if z.imag else f"{z.real:g}" for z in bad)
            raise NotHurwitzError(f"{name} is not Hurwitz: eigenvalue(s) {text} with real part >= 0",
                                  file=design.source, key=field)  # fmt: skip
    return Gains(k1=float(k1), k2=float(k2), l1=float(l1), l2=float(l2), A=A, B=B, C=C, K=K, L=L, A_K=A_K, A_L=A_L)
