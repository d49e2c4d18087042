"""Lemma 1 of Kang & Wang (2013): Lyapunov matrices, sigma, T(eps) and eps*.

Lyapunov equations (python-control): A_K^T P_K + P_K A_K = -I and A_L^T P_L + P_L A_L = -I.

T(eps) as printed (the stray "|c" of T22 read as c), with n = 5 joints::

    T11 = d (1/eps - 2 |1 - rho| ||P_L|| ||BK||)
    T22 = eps (1/eps - 2 sqrt(n) ||P_K|| c - 2 |1 - rho| ||P_K|| ||BK||)
    T12 = Lambda = -||P_K|| ||K|| - d sqrt(n) c ||P_L|| + 2 |1 - rho| ||P_L|| ||BK|| + 2 rho ||P_K|| ||BK||

eps*(d, c, rho) = sup{e : T(eps) > 0 for every eps in (0, e)}. With alpha = 2|1-rho| ||P_L|| ||BK||
and beta = 2 sqrt(n) ||P_K|| c + 2|1-rho| ||P_K|| ||BK||, g(eps) = eps det T(eps) =
d alpha beta eps^2 - (d (alpha + beta) + Lambda^2) eps + d is a convex quadratic (d, alpha, beta >= 0)
with g(0) = d > 0 and g'(0) < 0; its smallest positive root r1 is the first crossing, and T is
positive definite exactly on (0, r1) (g(1/alpha) = -Lambda^2/alpha <= 0, so T11 turns negative no
earlier than r1 and stays negative beyond). casadi computes r1 by Newton's method on g, built from
the 2 x 2 matrix T itself, started at eps = 0: on a convex function Newton's iterates from the
left increase monotonically to the smallest root and never pass it, so a later root cannot be
returned. The closed form 2d / (b + sqrt(b^2 - 4 a d)) is computed beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Any

import numpy as np

from .gains import N_JOINTS, Gains

__all__ = [
    "Lyapunov", "solve_lyapunov", "sigma", "eps_star_casadi", "eps_star_closed_form", "t_matrix",
    "worst_case", "optimize_d", "worst_case_many", "optimize_d_many", "WorstCase",
]  # fmt: skip

# Newton steps, unrolled: 12 reached 1e-14 relative on 200 000 random draws over six decades, and
# tests/test_certify.py holds 24 to the closed form on hypothesis draws. A double root (Lambda = 0
# and alpha = beta) converges one bit per step, so the certificate records the residual g(eps*)
# and the difference from the closed form.
NEWTON_STEPS = 24


@dataclass(frozen=True)
class Lyapunov:
    """P_K, P_L and the norms of Lemma 1 (spectral norms).

    Attributes
    ----------
    P_K, P_L : numpy.ndarray
        Solutions of A^T P + P A = -I (10 x 10, symmetric positive definite).
    residual : float
        Largest |A^T P + P A + I| of the two solves.
    norm_PK, norm_PL, norm_K, norm_BK : float
    M, m : float
        Largest and smallest eigenvalues over P_K and P_L.
    """

    P_K: np.ndarray
    P_L: np.ndarray
    residual: float
    norm_PK: float
    norm_PL: float
    norm_K: float
    norm_BK: float
    M: float
    m: float


def solve_lyapunov(g: Gains) -> Lyapunov:
    """Solve the two Lyapunov equations with python-control and record the residual."""
    import warnings

    from ..cache import memo_arrays

    eye = np.eye(g.A.shape[0])

    def solve() -> list[np.ndarray]:
        import control

        # control.lyap(A, Q) solves A X + X A^T + Q = 0; for A^T P + P A = -I pass A^T. Its warnings
        # (a nearly singular Sylvester operator) are not shown: the residual and the eigenvalues of
        # the solution below are checked instead, and the certificate refuses what they refute.
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            return [np.asarray(control.lyap(g.A_K.T, eye)), np.asarray(control.lyap(g.A_L.T, eye))]

    # python-control's solutions, kept on disk by the matrices (importing it takes a second); checked below either way
    P_K, P_L = memo_arrays("control-lyap", "control", [g.A_K, g.A_L], solve)
    P_K, P_L = 0.5 * (P_K + P_K.T), 0.5 * (P_L + P_L.T)
    res = max(float(np.abs(g.A_K.T @ P_K + P_K @ g.A_K + eye).max()),
              float(np.abs(g.A_L.T @ P_L + P_L @ g.A_L + eye).max()))  # fmt: skip
    ek, el = np.linalg.eigvalsh(P_K), np.linalg.eigvalsh(P_L)
    return Lyapunov(
        P_K=P_K, P_L=P_L, residual=res,
        norm_PK=float(np.linalg.norm(P_K, 2)), norm_PL=float(np.linalg.norm(P_L, 2)),
        norm_K=float(np.linalg.norm(g.K, 2)), norm_BK=float(np.linalg.norm(g.B @ g.K, 2)),
        M=float(max(ek[-1], el[-1])), m=float(min(ek[0], el[0])),
    )  # fmt: skip


def sigma(ly: Lyapunov, n: int = N_JOINTS) -> float:
    """sigma = 2 sqrt(n) ||P_K|| + 4 sqrt(n) ||K|| ||P_K|| ||P_L|| (section 3.3)."""
    return 2 * math.sqrt(n) * ly.norm_PK + 4 * math.sqrt(n) * ly.norm_K * ly.norm_PK * ly.norm_PL


@cache
def _functions() -> dict[str, Any]:
    """casadi Functions of T(eps) and of eps* (built once per process)."""
    import casadi as ca

    e = ca.SX.sym("eps")
    d, c, rho, nPK, nPL, nK, nBK, n = (ca.SX.sym(s) for s in ("d", "c", "rho", "nPK", "nPL", "nK", "nBK", "n"))
    om = ca.fabs(1 - rho)
    T11 = d * (1 / e - 2 * om * nPL * nBK)
    T22 = e * (1 / e - 2 * ca.sqrt(n) * nPK * c - 2 * om * nPK * nBK)
    Lam = -nPK * nK - d * ca.sqrt(n) * c * nPL + 2 * om * nPL * nBK + 2 * rho * nPK * nBK
    T = ca.vertcat(ca.horzcat(T11, Lam), ca.horzcat(Lam, T22))
    params = [d, c, rho, nPK, nPL, nK, nBK, n]
    t_fn = ca.Function("T", [e, *params], [T, T11, ca.det(T)], ["eps", "d", "c", "rho", "nPK", "nPL", "nK",
                                                                  "nBK", "n"], ["T", "T11", "detT"])  # fmt: skip
    # g = eps det T(eps) = det(diag(eps, 1) T(eps)); the products eps * (1/eps) of T11 and T22 are
    # cancelled by hand (casadi keeps 1/eps symbolic, which is undefined at eps = 0 where Newton
    # starts). The tests compare g with eps * det(T) of the printed T above at eps > 0.
    alpha = 2 * om * nPL * nBK
    beta = 2 * ca.sqrt(n) * nPK * c + 2 * om * nPK * nBK
    S = ca.vertcat(ca.horzcat(d * (1 - e * alpha), e * Lam), ca.horzcat(Lam, 1 - e * beta))
    g = ca.det(S)
    g_fn = ca.Function("g", [e, *params], [g, ca.jacobian(g, e)])
    x = ca.SX(0.0)
    for _ in range(NEWTON_STEPS):
        gv, dg = g_fn(x, *params)
        x = ca.if_else(dg < 0, x - gv / dg, ca.inf)  # g' < 0 left of the first root; none: T > 0 always
    gv, _ = g_fn(x, *params)
    eps_fn = ca.Function("eps_star", params, [x, gv], ["d", "c", "rho", "nPK", "nPL", "nK", "nBK", "n"],
                         ["eps_star", "residual"])  # fmt: skip
    g_out = ca.Function("g", [e, *params], [g], ["eps", "d", "c", "rho", "nPK", "nPL", "nK", "nBK", "n"], ["g"])
    return {"T": t_fn, "eps": eps_fn, "g": g_out, "maps": {}}


_CHUNKS = tuple(2**k for k in range(4, 15))  # batch sizes 16 ... 16384 (inputs padded, at most 2x): each map
# is built once per process


def _mapped(n: int) -> Any:
    f = _functions()
    maps = f["maps"]
    if n not in maps:
        if "eps_c" not in f:
            from ..jit import compiled

            f["eps_c"] = compiled(f["eps"])  # C when a compiler exists; identical numbers
        maps[n] = f["eps_c"].map(n, "serial")
    return maps[n]


def eps_star_casadi(d: Any, c: Any, rho: Any, ly: Lyapunov | np.ndarray, n: Any = N_JOINTS, *,
                    residual: bool = False) -> Any:  # fmt: skip
    """eps* by casadi (Newton on eps det T from eps = 0), vectorised over d, c, rho arrays.

    ``ly`` is a :class:`Lyapunov` or an array of shape (..., 4) of (||P_K||, ||P_L||, ||K||, ||BK||)
    broadcasting with d, c and rho; so does ``n``, the number of joints. Returns an array (inf
    where T stays positive definite), and with ``residual=True`` also g(eps*) = eps* det T(eps*)
    (zero at a converged root).
    """
    norms = np.array([ly.norm_PK, ly.norm_PL, ly.norm_K, ly.norm_BK]) if isinstance(ly, Lyapunov) else ly
    d, c, rho, nn = (np.asarray(x, dtype=float) for x in (d, c, rho, n))
    shape = np.broadcast_shapes(d.shape, c.shape, rho.shape, nn.shape, np.shape(norms)[:-1])
    cols = [np.broadcast_to(x, shape).ravel() for x in (d, c, rho)]
    cols += [np.broadcast_to(norms[..., k], shape).ravel() for k in range(4)]
    cols.append(np.broadcast_to(nn, shape).ravel())
    N = cols[0].size
    size = next((k for k in _CHUNKS if k >= N), _CHUNKS[-1])
    eps_out, res_out = np.empty(N), np.empty(N)
    for lo in range(0, N, size):
        part = [col[lo : lo + size] for col in cols]
        m = part[0].size
        if m < size:  # pad with a copy of the last entry
            part = [np.concatenate([x, np.full(size - m, x[-1])]) for x in part]
        out = _mapped(size)(*[x[None, :] for x in part])
        eps_out[lo : lo + m] = np.asarray(out[0]).ravel()[:m]
        res_out[lo : lo + m] = np.asarray(out[1]).ravel()[:m]
    eps = eps_out.reshape(shape)
    return (eps, res_out.reshape(shape)) if residual else eps


def eps_star_closed_form(d: Any, c: Any, rho: Any, ly: Lyapunov | np.ndarray, n: Any = N_JOINTS) -> np.ndarray:
    """The smallest positive root of d alpha beta eps^2 - (d(alpha + beta) + Lambda^2) eps + d, in closed form."""
    norms = np.array([ly.norm_PK, ly.norm_PL, ly.norm_K, ly.norm_BK]) if isinstance(ly, Lyapunov) else ly
    nPK, nPL, nK, nBK = (norms[..., k] for k in range(4))
    d, c, rho, n = (np.asarray(x, dtype=float) for x in (d, c, rho, n))
    om = np.abs(1 - rho)
    alpha = 2 * om * nPL * nBK
    beta = 2 * np.sqrt(n) * nPK * c + 2 * om * nPK * nBK
    lam = -nPK * nK - d * np.sqrt(n) * c * nPL + 2 * om * nPL * nBK + 2 * rho * nPK * nBK
    a, b = d * alpha * beta, d * (alpha + beta) + lam**2
    disc = np.maximum(b * b - 4 * a * d, 0.0)
    with np.errstate(divide="ignore"):
        return np.where(b > 0, 2 * d / (b + np.sqrt(disc)), np.inf)  # the stable form of the smaller root


def t_matrix(eps: float, d: float, c: float, rho: float, ly: Lyapunov, n: int = N_JOINTS) -> np.ndarray:
    """T(eps) of Lemma 1 (2 x 2), by the same casadi expression the certificate uses."""
    T, _, _ = _functions()["T"](eps, d, c, rho, ly.norm_PK, ly.norm_PL, ly.norm_K, ly.norm_BK, float(n))
    return np.array(T)


@dataclass(frozen=True)
class WorstCase:
    """The worst case of eps* over rho in [rho_min, rho_max] and c' in [0, c], for one d."""

    eps_star: float
    rho: float
    c: float
    d: float


def _norms(ly: Lyapunov | np.ndarray) -> np.ndarray:
    if isinstance(ly, Lyapunov):
        return np.array([[ly.norm_PK, ly.norm_PL, ly.norm_K, ly.norm_BK]])
    return np.atleast_2d(np.asarray(ly, dtype=float))


def _box_points(lo: np.ndarray, hi: np.ndarray, k: int, special: float | None = None) -> np.ndarray:
    """Per design, k points spanning [lo, hi] (and ``special`` clipped into it): shape (N, k[+1])."""
    u = np.linspace(0.0, 1.0, k)
    pts = lo[:, None] + u[None, :] * (hi - lo)[:, None]
    if special is not None:
        pts = np.concatenate([pts, np.clip(special, lo, hi)[:, None]], axis=1)
    return pts


def worst_case_many(norms: np.ndarray, d: np.ndarray, c: np.ndarray, rho_min: np.ndarray, rho_max: np.ndarray, *,
                    grid: int = 17, rounds: int = 12, starts: int = 3,
                    n: np.ndarray | int = N_JOINTS) -> tuple[np.ndarray, ...]:  # fmt: skip
    """Minimise eps* over each design's (rho, c') box, all designs in lockstep.

    A grid (with rho = 1, the kink of |1 - rho|), then ``rounds`` of 7 x 7 zooms around the
    ``starts`` best distinct grid points, each a third the size of the last. Returns arrays
    (eps*, worst rho, worst c') of shape (N,). ``n``: each design's number of joints.
    """
    N = d.size
    nj = np.broadcast_to(np.asarray(n, dtype=float), (N,))
    R = _box_points(rho_min, rho_max, grid, 1.0)  # (N, gr)
    Cc = _box_points(np.zeros(N), c, grid)  # (N, gc)
    rr = np.broadcast_to(R[:, :, None], (N, R.shape[1], Cc.shape[1]))
    cc = np.broadcast_to(Cc[:, None, :], rr.shape)
    val = eps_star_casadi(d[:, None, None], cc, rr, norms[:, None, None, :], nj[:, None, None])
    flat = val.reshape(N, -1)
    best = flat.min(axis=1)
    k0 = flat.argmin(axis=1)
    best_r, best_c = rr.reshape(N, -1)[np.arange(N), k0], cc.reshape(N, -1)[np.arange(N), k0]
    hr = (rho_max - rho_min) / (grid - 1)
    hc = c / (grid - 1)
    order = np.argsort(flat, axis=1)
    # The start points: the best grid points that are not neighbours of a better one.
    starts_r = np.empty((N, starts))
    starts_c = np.empty((N, starts))
    for i in range(N):
        chosen: list[tuple[float, float]] = []
        for idx in order[i]:
            r0, c0 = rr.reshape(N, -1)[i, idx], cc.reshape(N, -1)[i, idx]
            if any(abs(r0 - a) <= hr[i] * 1.0001 and abs(c0 - b) <= hc[i] * 1.0001 for a, b in chosen):
                continue
            chosen.append((r0, c0))
            if len(chosen) == starts:
                break
        while len(chosen) < starts:
            chosen.append(chosen[0])
        starts_r[i], starts_c[i] = zip(*chosen, strict=True)
    u = np.linspace(-1.0, 1.0, 7)
    r0, c0 = starts_r, starts_c  # (N, starts)
    wr, wc = hr[:, None] * np.ones(starts), hc[:, None] * np.ones(starts)
    for _ in range(rounds):
        rs = np.clip(r0[..., None] + wr[..., None] * u, rho_min[:, None, None], rho_max[:, None, None])
        cs = np.clip(c0[..., None] + wc[..., None] * u, 0.0, c[:, None, None])
        r2 = np.broadcast_to(rs[..., :, None], (*rs.shape, 7))
        c2 = np.broadcast_to(cs[..., None, :], r2.shape)
        v = eps_star_casadi(d[:, None, None, None], c2, r2, norms[:, None, None, None, :],
                            nj[:, None, None, None]).reshape(N, starts, -1)  # fmt: skip
        k = v.argmin(axis=2)
        pick = np.take_along_axis(v, k[..., None], axis=2)[..., 0]
        r0 = np.take_along_axis(r2.reshape(N, starts, -1), k[..., None], axis=2)[..., 0]
        c0 = np.take_along_axis(c2.reshape(N, starts, -1), k[..., None], axis=2)[..., 0]
        j = pick.argmin(axis=1)
        improve = pick[np.arange(N), j] < best
        best = np.where(improve, pick[np.arange(N), j], best)
        best_r = np.where(improve, r0[np.arange(N), j], best_r)
        best_c = np.where(improve, c0[np.arange(N), j], best_c)
        wr, wc = wr / 3, wc / 3
    return best, best_r, best_c


def optimize_d_many(norms: np.ndarray, lo: np.ndarray, hi: np.ndarray, c: np.ndarray, rho_min: np.ndarray,
                    rho_max: np.ndarray, *, search_grid: int = 9,
                    n: np.ndarray | int = N_JOINTS) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """For each design, the d in [lo, hi] that maximises the worst-case eps* (all designs in lockstep).

    A log-spaced grid of 25 values of d, each with the worst case over a coarse (rho, c') grid,
    brackets the best d; golden-section search on log d refines it. Returns (d, d at a bound). The
    certified value is then computed in full at that d by :func:`worst_case_many`; this search
    only chooses d.
    """
    N = lo.size
    nj = np.broadcast_to(np.asarray(n, dtype=float), (N,))
    R = _box_points(rho_min, rho_max, search_grid, 1.0)
    Cc = _box_points(np.zeros(N), c, search_grid)
    rr = np.broadcast_to(R[:, :, None], (N, R.shape[1], Cc.shape[1])).reshape(N, -1)
    cc = np.broadcast_to(Cc[:, None, :], (N, R.shape[1], Cc.shape[1])).reshape(N, -1)

    def coarse(logd: np.ndarray) -> np.ndarray:  # logd (N, m) -> worst over the grid (N, m)
        v = eps_star_casadi(np.exp(logd)[..., None], cc[:, None, :], rr[:, None, :], norms[:, None, None, :],
                            nj[:, None, None])  # fmt: skip
        return v.min(axis=2)

    D = np.exp(np.linspace(np.log(lo), np.log(hi), 25).T)  # (N, 25)
    W = coarse(np.log(D))
    k = W.argmax(axis=1)
    rows = np.arange(N)
    a = np.log(D[rows, np.maximum(k - 1, 0)])
    b = np.log(D[rows, np.minimum(k + 1, 24)])
    phi = (math.sqrt(5) - 1) / 2
    x1, x2 = b - phi * (b - a), a + phi * (b - a)
    f = coarse(np.stack([x1, x2], axis=1))
    f1, f2 = f[:, 0], f[:, 1]
    for _ in range(30):
        left = f1 < f2  # the maximum lies in [x1, b]
        a = np.where(left, x1, a)
        b = np.where(left, b, x2)
        nx1 = np.where(left, x2, b - phi * (b - a))
        nx2 = np.where(left, a + phi * (b - a), x1)
        fn = coarse(np.where(left, nx2, nx1)[:, None])[:, 0]
        f1, f2 = np.where(left, f2, fn), np.where(left, fn, f1)
        x1, x2 = nx1, nx2
    d_best = np.exp(np.where(f1 >= f2, x1, x2))
    better_grid = W[rows, k] > np.maximum(f1, f2)  # the grid point itself is better (a bound, a flat top)
    d_best = np.where(better_grid, D[rows, k], d_best)
    at_bound = np.isclose(d_best, lo, rtol=1e-6) | np.isclose(d_best, hi, rtol=1e-6)
    return d_best, at_bound


def worst_case(ly: Lyapunov, d: float, c: float, rho_min: float, rho_max: float, **kw: Any) -> WorstCase:
    """:func:`worst_case_many` for one design."""
    e, r, cc = worst_case_many(_norms(ly), np.array([d]), np.array([c]), np.array([rho_min]), np.array([rho_max]),
                               **kw)  # fmt: skip
    return WorstCase(eps_star=float(e[0]), rho=float(r[0]), c=float(cc[0]), d=float(d))


def optimize_d(ly: Lyapunov, bounds: tuple[float, float], c: float, rho_min: float, rho_max: float,
               **kw: Any) -> tuple[WorstCase, bool]:  # fmt: skip
    """The d in ``bounds`` maximising the worst-case eps* for one design; (worst case, d at a bound)."""
    args = (np.array([c]), np.array([rho_min]), np.array([rho_max]))
    d, at = optimize_d_many(_norms(ly), np.array([bounds[0]]), np.array([bounds[1]]), *args, **kw)
    return worst_case(ly, float(d[0]), c, rho_min, rho_max), bool(at[0])
