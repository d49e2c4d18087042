"""Beyond the paper: the linear closed loop, to show how conservative Lemma 1 is.

Per joint, the plant is the double integrator with input gain rho and an admissible linear
uncertainty delta = c (s1 x1 + s2 x2), s1, s2 in {-1, +1} (it satisfies Assumption 1 with rate c:
|delta| <= c (|x1| + |x2|)); the observer and control law are eq. (3) with gain eps. The state
(x1, x2, x1_hat, x2_hat) obeys::

    x1'     = x2
    x2'     = c s1 x1 + c s2 x2 + rho (k1/eps^2 x1_hat + k2/eps x2_hat)
    x1_hat' = x2_hat - (l1/eps) (x1 - x1_hat)
    x2_hat' = k1/eps^2 x1_hat + k2/eps x2_hat - (l2/eps^2) (x1 - x1_hat)

With c = 0 the loop is scale invariant (its eigenvalues are those at eps = 1 divided by eps), so
stability does not depend on eps; with c > 0 a small eps is needed. The check reports the
largest eps below which the loop is stable for every rho in the interval (9 values and rho = 1)
and every sign pattern.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .gains import Gains

__all__ = ["LinearCheck", "closed_loop_matrix", "linear_check", "linear_check_many"]


@dataclass(frozen=True)
class LinearCheck:
    """Result of the linear closed-loop check.

    Attributes
    ----------
    stable : bool
        Stable at ``eps`` for every rho on the grid and every sign pattern.
    eps : float
        The gain checked (the operating eps, or the certified eps*).
    max_real_part : float
        Largest real part of the eigenvalues there (1/s).
    worst_rho : float
    eps_max_stable : float or None
        Largest eps such that the loop is stable for every smaller one (None: stable up to
        ``eps_scan_max``).
    eps_scan_max : float
    """

    stable: bool
    eps: float
    max_real_part: float
    worst_rho: float
    eps_max_stable: float | None
    eps_scan_max: float


def closed_loop_matrix(g: Gains, eps: float, rho: float, c: float, s1: float, s2: float) -> np.ndarray:
    """The 4 x 4 per-joint matrix of the module docstring."""
    k1, k2, l1, l2 = g.k1 / eps**2, g.k2 / eps, g.l1 / eps, g.l2 / eps**2
    return np.array([
        [0.0, 1.0, 0.0, 0.0],
        [c * s1, c * s2, rho * k1, rho * k2],
        [-l1, 0.0, l1, 1.0],
        [-l2, 0.0, k1 + l2, k2],
    ])  # fmt: skip


def _matrices(kl: np.ndarray, eps: np.ndarray, rhos: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Closed-loop matrices for designs (N), gains (N, E), rho values (N, R) and sign patterns (4):
    shape (N, E, R, 4, 4, 4). ``kl`` holds (k1, k2, l1, l2) per design."""
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=2)))
    N = kl.shape[0]
    E = eps[:, :, None, None]
    Rh = rhos[:, None, :, None]
    s1, s2 = signs[None, None, None, :, 0], signs[None, None, None, :, 1]
    cc = c[:, None, None, None]
    k1 = kl[:, 0, None, None, None] / E**2
    k2 = kl[:, 1, None, None, None] / E
    l1 = kl[:, 2, None, None, None] / E
    l2 = kl[:, 3, None, None, None] / E**2
    shape = (N, eps.shape[1], rhos.shape[1], signs.shape[0])
    M = np.zeros((*shape, 4, 4))
    M[..., 0, 1] = 1.0
    M[..., 1, 0], M[..., 1, 1] = np.broadcast_to(cc * s1, shape), np.broadcast_to(cc * s2, shape)
    M[..., 1, 2], M[..., 1, 3] = np.broadcast_to(Rh * k1, shape), np.broadcast_to(Rh * k2, shape)
    M[..., 2, 0], M[..., 2, 2], M[..., 2, 3] = np.broadcast_to(-l1, shape), np.broadcast_to(l1, shape), 1.0
    M[..., 3, 0] = np.broadcast_to(-l2, shape)
    M[..., 3, 2], M[..., 3, 3] = np.broadcast_to(k1 + l2, shape), np.broadcast_to(k2, shape)
    return M


def _all_stable(kl: np.ndarray, eps: np.ndarray, rhos: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(N, E): is every matrix Hurwitz? By the Routh-Hurwitz conditions of the quartic
    s^4 + a3 s^3 + a2 s^2 + a1 s + a0 (all a_i > 0, a3 a2 > a1, a3 a2 a1 > a1^2 + a3^2 a0), with the
    coefficients from the Faddeev-LeVerrier recursion; a fraction of the cost of eigenvalues."""
    M = _matrices(kl, eps, rhos, c)
    eye = np.eye(4)

    def tr(X: np.ndarray) -> np.ndarray:
        return np.trace(X, axis1=-2, axis2=-1)

    a3 = -tr(M)
    M2 = M @ (M + a3[..., None, None] * eye)
    a2 = -tr(M2) / 2
    M3 = M @ (M2 + a2[..., None, None] * eye)
    a1 = -tr(M3) / 3
    a0 = -tr(M @ (M3 + a1[..., None, None] * eye)) / 4
    ok = (a0 > 0) & (a1 > 0) & (a2 > 0) & (a3 > 0) & (a3 * a2 > a1) & (a3 * a2 * a1 > a1**2 + a3**2 * a0)
    return ok.reshape(*eps.shape, -1).all(axis=-1)


def linear_check_many(kl: np.ndarray, eps: np.ndarray, c: np.ndarray, rho_min: np.ndarray, rho_max: np.ndarray,
                      *, n_rho: int = 9, eps_scan: tuple[float, float] = (1e-6, 1e3)) -> list[LinearCheck]:  # fmt: skip
    """:func:`linear_check` for many designs at once (in chunks, to bound memory)."""
    out: list[LinearCheck] = []
    for lo in range(0, kl.shape[0], 32):
        sl = slice(lo, lo + 32)
        out += _linear_chunk(kl[sl], eps[sl], c[sl], rho_min[sl], rho_max[sl], n_rho, eps_scan)
    return out


def _linear_chunk(kl: np.ndarray, eps: np.ndarray, c: np.ndarray, rho_min: np.ndarray, rho_max: np.ndarray,
                  n_rho: int, eps_scan: tuple[float, float]) -> list[LinearCheck]:  # fmt: skip
    N = kl.shape[0]
    u = np.linspace(0.0, 1.0, n_rho)
    rhos = np.concatenate([rho_min[:, None] + u * (rho_max - rho_min)[:, None],
                           np.clip(1.0, rho_min, rho_max)[:, None]], axis=1)  # fmt: skip
    # At the gain checked: eigenvalues (reported).
    M = _matrices(kl, eps[:, None], rhos, c)
    re = np.linalg.eigvals(M).real.max(axis=-1).max(axis=-1)[:, 0, :]  # (N, R)
    worst = re.argmax(axis=1)
    # The first instability on a log scan, then a 16-way search in log eps.
    grid = np.geomspace(*eps_scan, 73)
    ok = _all_stable(kl, np.broadcast_to(grid, (N, grid.size)), rhos, c)
    first_bad = np.where(ok.all(axis=1), -1, np.argmin(ok, axis=1))
    lo = np.where(first_bad > 0, grid[np.maximum(first_bad - 1, 0)], grid[0])
    hi = np.where(first_bad > 0, grid[np.maximum(first_bad, 0)], grid[0])
    for _ in range(8):  # the bracket shrinks by 16 per round, to 1e-10 relative
        pts = np.exp(np.log(lo)[:, None] + (np.log(hi) - np.log(lo))[:, None] * np.linspace(0, 1, 17)[None, 1:-1])
        okp = _all_stable(kl, pts, rhos, c)
        k = np.where(okp.all(axis=1), pts.shape[1], np.argmin(okp, axis=1))
        new_lo = np.where(k > 0, pts[np.arange(N), np.maximum(k - 1, 0)], lo)
        new_hi = np.where(k < pts.shape[1], pts[np.arange(N), np.minimum(k, pts.shape[1] - 1)], hi)
        lo, hi = new_lo, new_hi
    out = []
    for i in range(N):
        if first_bad[i] < 0:
            eps_max: float | None = None
        elif first_bad[i] == 0:
            eps_max = 0.0
        else:
            eps_max = float(lo[i])
        out.append(LinearCheck(stable=bool(re[i].max() < 0), eps=float(eps[i]), max_real_part=float(re[i].max()),
                               worst_rho=float(rhos[i, worst[i]]), eps_max_stable=eps_max,
                               eps_scan_max=eps_scan[1]))  # fmt: skip
    return out


def linear_check(g: Gains, eps: float, c: float, rho_min: float, rho_max: float, **kw: object) -> LinearCheck:
    """Stability at ``eps`` over the rho interval, and the largest stable eps (scan, then search)."""
    kl = np.array([[g.k1, g.k2, g.l1, g.l2]])
    return linear_check_many(kl, np.array([eps]), np.array([c]), np.array([rho_min]), np.array([rho_max]),
                             **kw)[0]  # type: ignore[arg-type]
