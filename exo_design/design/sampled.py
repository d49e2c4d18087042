"""The sampled-data linear check: the loop as it runs on the device, at a fixed rate, one joint.

The controller runs every h = 1/sample_rate seconds. Per joint, in the error coordinates of the
paper (x1 = q_d - q, x2 = qd_d - qd; y = x1), with the law u = K(eps) x_hat of eq. (3)::

    plant (zero-order hold):  x[k+1] = Phi_p x[k] + Gamma_p rho u_a[k],
                              Phi_p = e^{A h}, Gamma_p = int_0^h e^{A s} ds B
    observer:                 x_hat[k+1] = Phi_o x_hat[k] + Gamma_u u_a[k] + Gamma_y y[k]
    control:                  u[k] = K(eps) x_hat[k],   applied as u_a[k] = u[k - delay] (held over the sample)

with A = [[0, 1], [0, 0]], B = (0, 1), C = (1, 0). The observer x_hat' = (A + L C) x_hat + B u - L y
of eq. (3) is discretised either

* ``"exact"``: with u and y held over the sample, Phi_o = e^{(A + L C) h} and
  [Gamma_u, Gamma_y] = int_0^h e^{(A + L C) s} ds [B, -L] (recomputed at each eps: stable at every
  eps, since A + L(eps) C is Hurwitz), or
* ``"euler"``: Phi_o = I + h (A + L C), Gamma_u = h B, Gamma_y = -h L (forward Euler: unstable once
  h |l2| / eps^2 or h |l1| / eps is large).

The observer is fed the input actually applied (u_a), which the controller knows. The state of
the sampled loop is (x, x_hat, u[k-1], ..., u[k-delay]); it is stable when the spectral radius of
its transition matrix is below 1, for each rho vertex (the uncertainty-free loop, c = 0: any
certificate of the class needs at least this). As eps falls the loop's poles grow like 1/eps and
the sampled loop loses stability: eps_min(sample_rate) is the smallest eps of a log scan down from
the top, refined by bisection, above which the loop is stable at both vertices. With a certified
eps* it gives the design's certified eps window (eps_min, eps*).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

__all__ = ["SampledCheck", "OBSERVER_DISCRETISATIONS", "DEFAULT_SAMPLE_RATE", "DEFAULT_DELAY", "sampled_matrix",
           "spectral_radius", "eps_min_sampled", "discretise_observer"]  # fmt: skip

OBSERVER_DISCRETISATIONS = ("exact", "euler")
DEFAULT_SAMPLE_RATE = 1000.0  # Hz, the rate a certificate uses when the design declares none
DEFAULT_DELAY = 1  # samples of computation delay when the design declares none
RESOLUTION = 1e-3  # relative width at which the bisection for eps_min stops
_A = np.array([[0.0, 1.0], [0.0, 0.0]])
_B = np.array([0.0, 1.0])
_C = np.array([1.0, 0.0])


def _zoh(F: np.ndarray, G: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """e^{F h} and int_0^h e^{F s} ds G, from one exponential of the augmented matrix (exact)."""
    n, m = F.shape[0], G.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = F, G
    E = expm(aug * h)
    return E[:n, :n], E[:n, n:]


def discretise_observer(l: Sequence[float], eps: float, h: float, observer: str) -> tuple[np.ndarray, ...]:
    """(Phi_o, Gamma_u, Gamma_y) of the module docstring for one joint, at gain ``eps`` and step ``h`` (s)."""
    L = np.array([l[0] / eps, l[1] / eps**2])
    F = _A + np.outer(L, _C)
    if observer == "exact":
        Phi, G = _zoh(F, np.column_stack([_B, -L]), h)
        return Phi, G[:, 0], G[:, 1]
    if observer == "euler":
        return np.eye(2) + h * F, h * _B, -h * L
    raise ValueError(f"unknown observer discretisation {observer!r} (expected one of {OBSERVER_DISCRETISATIONS})")


def sampled_matrix(k: Sequence[float], l: Sequence[float], *, rho: float, eps: float, h: float, delay: int,
                   observer: str) -> np.ndarray:  # fmt: skip
    """The transition matrix of the sampled loop, state (x1, x2, x1_hat, x2_hat, u[k-1], ..., u[k-delay])."""
    K = np.array([k[0] / eps**2, k[1] / eps])
    Phi_p, Gp = _zoh(_A, _B[:, None], h)
    Gp = Gp[:, 0]
    Phi_o, Gu, Gy = discretise_observer(l, eps, h, observer)
    n = 4 + delay
    T = np.zeros((n, n))
    # u_a[k] as a row over the state: K x_hat[k] without delay, else the oldest buffered u.
    ua = np.zeros(n)
    if delay == 0:
        ua[2:4] = K
    else:
        ua[3 + delay] = 1.0
    T[0:2, 0:2] = Phi_p
    T[0:2, :] += rho * np.outer(Gp, ua)
    T[2:4, 2:4] = Phi_o
    T[2:4, 0:2] += np.outer(Gy, _C)
    T[2:4, :] += np.outer(Gu, ua)
    if delay >= 1:
        T[4, 2:4] = K  # u[k] = K x_hat[k] enters the buffer
        for j in range(1, delay):
            T[4 + j, 3 + j] = 1.0  # and the buffer shifts
    return T


def spectral_radius(k: Sequence[float], l: Sequence[float], *, rho_min: float, rho_max: float, eps: float,
                    h: float, delay: int, observer: str) -> float:  # fmt: skip
    """The largest spectral radius of the sampled loop over the two rho vertices (< 1: stable; inf when
    the matrices overflow float64, which no stability verdict is drawn from)."""
    if not eps > 0:
        return math.inf
    out = 0.0
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for r in (rho_min, rho_max):
            try:
                T = sampled_matrix(k, l, rho=r, eps=eps, h=h, delay=delay, observer=observer)
                if not np.isfinite(T).all():
                    return math.inf
                out = max(out, float(np.abs(np.linalg.eigvals(T)).max()))
            except (np.linalg.LinAlgError, ValueError, OverflowError, ZeroDivisionError):
                return math.inf
    return out if math.isfinite(out) else math.inf


@dataclass(frozen=True)
class SampledCheck:
    """eps_min of the sampled loop and how it was found.

    Attributes
    ----------
    sample_rate : float
        Hz.
    delay : int
        Samples.
    observer : str
        "exact" or "euler".
    eps_min : float or None
        Below it the sampled loop is unstable at some rho vertex (None: stable over the whole scan).
    eps_top : float
        The top of the scan; stable there (else eps_min is eps_top and nothing is stable).
    resolution : float
        Relative width of the bisection.
    """

    sample_rate: float
    delay: int
    observer: str
    eps_min: float | None
    eps_top: float
    resolution: float


def eps_min_sampled(k: Sequence[float], l: Sequence[float], *, rho_min: float, rho_max: float, sample_rate: float,
                    delay: int, observer: str, eps_top: float, points: int = 40,
                    floor: float = 1e-6) -> SampledCheck:  # fmt: skip
    """eps_min: a log scan down from ``eps_top`` to the first unstable eps, then bisection.

    Returns a :class:`SampledCheck`; ``eps_min`` is the upper end of the final bracket (stable at
    every scanned eps above it), so within :data:`RESOLUTION` of the boundary from above.
    """
    h = 1.0 / sample_rate
    if not (math.isfinite(eps_top) and eps_top > 0):  # nothing to scan (the linear loop is unstable at every eps)
        return SampledCheck(sample_rate, delay, observer, None, 0.0, RESOLUTION)

    def stable(e: float) -> bool:
        r = spectral_radius(k, l, rho_min=rho_min, rho_max=rho_max, eps=e, h=h, delay=delay, observer=observer)
        return math.isfinite(r) and r < 1.0

    if not stable(eps_top):
        return SampledCheck(sample_rate, delay, observer, eps_top, eps_top, RESOLUTION)
    grid = np.geomspace(eps_top, max(floor, eps_top * 1e-6), points)
    hi = eps_top
    lo = None
    for e in grid[1:]:
        if stable(float(e)):
            hi = float(e)
        else:
            lo = float(e)
            break
    if lo is None:
        return SampledCheck(sample_rate, delay, observer, None, eps_top, RESOLUTION)
    while hi / lo - 1.0 > RESOLUTION:
        mid = math.sqrt(lo * hi)
        if stable(mid):
            hi = mid
        else:
            lo = mid
    return SampledCheck(sample_rate, delay, observer, hi, eps_top, RESOLUTION)
