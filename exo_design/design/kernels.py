"""The loop's impulse responses at every rho of the fault interval, bounded soundly: the peak route's kernels
(:mod:`exo_design.design.peak`).

For an output row c (the command kappa, the state's components, the rate estimate's error) and an input column v
(delta's b, the equilibrium's zeta, the state's unit vectors, the measurement's error), K(t) = c e^{A_cl(rho) t} v:
its L1 norm, its peak, t-weighted and late (t >= a mark) versions, its tails, and the pulse's convolution with it.

The kernels, soundly. Per rho of a grid (cells of half-width d), at times t_i = i h: the kernel and its derivative
exactly (matrix exponentials stepped in blocks), the cell's maximum by its linearisation plus the second-order
remainder h^2 / 2 ||A^2' c||_{P^-1} ||x(t_i)||_P (P with (A + beta)' P + P (A + beta) < 0, checked in float64:
then ||e^{A s} x||_P <= e^{-beta s} ||x||_P), sums over the cells, and the tail beyond the grid's end from the same
decay. Between the grid's rho, A(rho) = A_j + delta b kappa' (|delta| <= d) and a small gain on the command
(w = w_j + delta h_kb * w) gives L1, sup and t-weighted bounds from the grid's own (:func:`_widen`); the same small
gain on the kernels weighted by e^{mu t} (mu = beta / 2) bounds them late, |K(t)| <= e^{-mu t} sup e^{mu s} |K(s)|,
where the plain widening would carry the start's transients into the late windows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from itertools import pairwise

import numpy as np

from ..errors import ComputationError
from .lmi.blocks import Margins
from .lmi.problem import B_DELTA, closed_loop, command_row

__all__ = ["kernel_bounds", "switch_bound", "OUTPUTS", "INPUTS", "RHO_CELLS", "LEVELS"]

#: The outputs of p the route bounds (rows c): the command's deviation, the state's components, the rate estimate's.
OUTPUTS = ("u", "x1", "x2", "e1", "e2", "x2_hat")
#: The inputs (columns v): delta's column b, the equilibrium's zeta, the unit vectors (the initial state) and the
#: position measurement's error n through the observer (y = x1 - n: e1' gets -(l1/eps) n, e2' gets -(l2/eps^2) n).
INPUTS = ("b", "zeta", "s1", "s2", "s3", "s4", "n")
#: Cells of rho over the fault interval (the small gain between them: their half-width times L1(u, b) << 1).
RHO_CELLS = 24
#: Time steps per the loop's fastest time constant, and the grid's end in the decay's time constants.
STEPS_PER_TAU = 100.0
HORIZON = 15.0
#: Time steps stepped exactly at once (their exponentials built once).
BLOCK = 64
#: At most this many time steps per rho (a stiffer loop is refused, not approximated).
MAX_STEPS = 400_000
#: Late windows between the start and rho's earliest step (each contracts d1's bound by the small gain once).
LEVELS = 4
#: Relative allowance for the rounding of the stepped exponentials and the sums.
ROUNDING = 1e-9


def _rows(k: Sequence[float], eps: float) -> np.ndarray:
    """The rows c of :data:`OUTPUTS`."""
    kap = command_row(k, eps)
    e = np.eye(4)
    return np.array([kap, e[0], e[1], e[2], e[3], e[1] - e[3]])


def _lyapunov(A: np.ndarray, eps: float) -> tuple[np.ndarray, float]:
    """P and beta with (A + beta I)^T P + P (A + beta I) < 0, checked in float64 (module docstring)."""
    from scipy.linalg import solve_continuous_lyapunov

    S = np.diag([1.0, eps, 1.0, eps])  # the loop's own scales: P is built in them
    As = S @ A @ np.linalg.inv(S)
    slow = -float(np.linalg.eigvals(A).real.max())
    if not slow > 0:
        raise ComputationError("the loop is not stable at a rho of the fault interval: no peak bound")
    for frac in (0.8, 0.5, 0.25):
        beta = frac * slow
        Ps = solve_continuous_lyapunov((As + beta * np.eye(4)).T, -np.eye(4))
        P = S.T @ (0.5 * (Ps + Ps.T)) @ S
        Ab = A + beta * np.eye(4)
        claim = Margins()
        claim.positive(P)
        M = Ab.T @ P + P @ Ab
        claim.check(M, np.abs(Ab).T @ np.abs(P) + np.abs(P) @ np.abs(Ab), -1.0, "the decay is not verified")
        if claim.ok:
            return P, beta
    raise ComputationError("cannot verify a decay rate of the loop in float64: no peak bound")


def _at(k: Sequence[float], l: Sequence[float], eps: float, rho: float, step_after: float,
        pulse: tuple[float, float, float]) -> dict[str, np.ndarray]:  # fmt: skip
    """Sound bounds of the kernels c e^{A t} v at one rho (module docstring): arrays (outputs x inputs) ``L1``,
    ``SUP``, ``TSUP`` (sup t |.|), ``TL1`` (int t |.|), ``AFTER`` (sup over t >= step_after), and ``HI``, ``LO``
    (the signed extremes); and for the pulse r = w . (|eta_2|, |eta_4|, |kappa . eta|), w = ``pulse``, its ``IR``
    (int r), ``SR`` (sup r) and per output ``CONV``, sup_t of (|c e^{A t} b| * r)(t)."""
    from scipy.linalg import expm
    from scipy.signal import fftconvolve

    A = closed_loop(k, l, rho, eps)
    P, beta = _lyapunov(A, eps)
    Pinv = np.linalg.inv(P)
    C = _rows(k, eps)
    from .lmi.shifted import zeta

    V = np.column_stack([B_DELTA, zeta(k, l, eps), np.eye(4), [0.0, 0.0, -l[0] / eps, -l[1] / eps**2]])
    fast = float(np.abs(np.linalg.eigvals(A)).max())
    h = 1.0 / (STEPS_PER_TAU * fast)
    T = HORIZON / beta
    n_blocks = math.ceil(T / (h * BLOCK))
    if n_blocks * BLOCK > MAX_STEPS:
        raise ComputationError(f"the loop at rho = {rho:g} spans {fast / beta:.3g} time scales: more than "
                               f"{MAX_STEPS} steps for its peak bounds")  # fmt: skip
    E = np.stack([expm(A * (h * i)) for i in range(BLOCK)])
    jump = expm(A * (h * BLOCK))
    X = np.empty((n_blocks, BLOCK, 4, V.shape[1]))
    x = V.copy()
    for j in range(n_blocks):
        X[j] = E @ x
        x = jump @ x
    X = X.reshape(-1, 4, V.shape[1])
    T = n_blocks * BLOCK * h  # the grid's end; x is the state there
    t = np.arange(X.shape[0]) * h
    Y = np.matmul(C, X)  # (n, outputs, inputs)
    Yd = np.matmul(C @ A, X)
    xP = np.sqrt(np.maximum((X * np.matmul(P, X)).sum(axis=1), 0.0))
    c2 = np.sqrt(np.maximum(np.einsum("ck,kl,cl->c", C @ A @ A, Pinv, C @ A @ A), 0.0))
    cn = np.sqrt(np.maximum(np.einsum("ck,kl,cl->c", C, Pinv, C), 0.0))
    R = 0.5 * h**2 * c2[None, :, None] * xP[:, None, :]
    end = Y + h * Yd
    hi = np.maximum(Y, end) + R
    lo = np.minimum(Y, end) - R
    top = np.maximum(np.abs(hi), np.abs(lo))
    xT = np.sqrt(np.maximum(np.einsum("kv,kl,lv->v", x, P, x), 0.0))  # ||x(T)||_P per input
    tail = cn[:, None] * xT[None, :]  # sup |c . x(t)| for t >= T (decaying at beta)
    t_end = t + h
    # int over a cell of |y| <= int |y_i + s y'_i| ds + h R: the tangent's integral in closed form
    a_, b_ = Y, h * Yd  # over s in [0, 1] (times h): |a + b s|
    cross = a_ * (a_ + b_) < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        split = np.where(cross, (a_**2 + (a_ + b_) ** 2) / (2.0 * np.abs(b_)), 0.0)
    line = np.where(cross, split, np.abs(a_ + 0.5 * b_))
    area = h * (line + R)
    weighted = t_end[:, None, None] * top  # t |K| over each cell, above
    out = {
        "L1": area.sum(axis=0) + tail / beta,
        "TL1": h * weighted.sum(axis=0) + tail * (T / beta + 1.0 / beta**2),
        "SUP": np.maximum(top.max(axis=0), tail),
        "TSUP": np.maximum(weighted.max(axis=0),
                           tail * (T if beta * T >= 1.0 else math.exp(beta * T - 1.0) / beta)),
        "HI": np.maximum(hi.max(axis=0), tail),
        "LO": np.minimum(lo.min(axis=0), -tail),
    }  # fmt: skip
    # late windows t >= t_j = step_after j / LEVELS (the start's transients have decayed there): the sup of each
    # kernel and of t times it, and each kernel's L1 beyond the lag step_after / LEVELS (the memory of d1)
    marks = [step_after * j / LEVELS for j in range(1, LEVELS + 1)]

    def tail_t(t0: float) -> float:
        """sup over t >= max(T, t0) of t e^{-beta (t - T)}."""
        a = max(T, t0)
        return a * math.exp(-beta * (a - T)) if beta * a >= 1.0 else math.exp(beta * T - 1.0) / beta

    after, tafter = [], []
    for mark in marks:
        late = t_end >= mark
        decay = math.exp(-beta * max(mark - T, 0.0))
        after.append(np.maximum(top[late].max(axis=0) if late.any() else 0.0, tail * decay))
        tafter.append(np.maximum(weighted[late].max(axis=0) if late.any() else 0.0,
                                 tail * tail_t(mark)))  # fmt: skip
    out["AFTER"], out["TAFTER"] = np.array(after), np.array(tafter)
    lag = step_after / LEVELS
    beyond = t >= lag
    out["TAIL"] = area[beyond].sum(axis=0) + tail * math.exp(-beta * max(lag - T, 0.0)) / beta
    # the kernels weighted by e^{mu t} (mu = beta / 2): their L1 norms and peaks give the late windows' bounds for
    # every rho of a cell (|K(t)| <= e^{-mu t} sup e^{mu s} |K(s)|, the weighted small gain of :func:`_widen`)
    mu = 0.5 * beta
    ew = np.exp(mu * t_end)[:, None, None]
    grow = math.exp(mu * T)
    out["L1W"] = (area * ew).sum(axis=0) + tail * grow / (beta - mu)
    out["SUPW"] = np.maximum((top * ew).max(axis=0), tail * grow)
    out["MU"], out["MARKS"], out["LAG"] = np.array(mu), np.array(marks), np.array(lag)
    # for the switch of rho (:func:`switch_bound`): the command's tails T_v(t_m) = int_{t_m}^inf |kappa e^{A t} v| on
    # the grid (v = b, zeta), the cells' maxima of |c e^{A t} b| and what lies beyond the grid
    for key, col in (("TB", 0), ("TZ", 1)):
        out[key] = np.cumsum(area[::-1, 0, col])[::-1] + tail[0, col] / beta  # output 0: the command
    out["FUP"], out["H"], out["FTAIL"] = top[:, :, 0].copy(), np.array(h), tail[:, 0] / beta
    # the pulse r(t) and its convolution with |c e^{At} b|: on the grid from the cells' maxima (f(t - s) over a
    # cell of s lies under the larger of two neighbouring cells' maxima), beyond it from the tails
    iu, ix2, ie2 = OUTPUTS.index("u"), OUTPUTS.index("x2"), OUTPUTS.index("e2")
    wv = np.array(pulse)
    r = top[:, [ix2, ie2, iu], 1] @ wv
    r_tail = float(tail[[ix2, ie2, iu], 1] @ wv)
    f = top[:, :, 0]
    f2 = np.vstack([f[:1], np.maximum(f[1:], f[:-1])])
    full = np.array([fftconvolve(f2[:, c], r) for c in range(f.shape[1])]) * h  # (outputs, 2 n - 1)
    full += ROUNDING * h * (f2.sum(axis=0) * r.sum())[:, None]  # the FFT's rounding
    t_conv = np.arange(full.shape[1]) * h + h
    out["IR"] = np.array(h * r.sum() + r_tail / beta)
    out["SR"] = np.array(max(float(r.max()), r_tail))
    spill = out["SUP"][:, 0] * r_tail / beta + float(out["SR"]) * tail[:, 0] / beta  # what lies beyond the grid
    out["CONV"] = full.max(axis=1) + spill
    out["CAFTER"] = np.array([(full[:, t_conv >= mark].max(axis=1) if (t_conv >= mark).any() else 0.0) + spill
                              for mark in marks])  # fmt: skip
    for key in ("L1", "TL1", "SUP", "TSUP", "AFTER", "TAFTER", "TAIL", "L1W", "SUPW"):
        out[key] = out[key] * (1.0 + ROUNDING) + ROUNDING * out["SUP"]
    out["HI"] = out["HI"] + ROUNDING * out["SUP"]
    out["LO"] = out["LO"] - ROUNDING * out["SUP"]
    out["CONV"], out["CAFTER"] = out["CONV"] * (1.0 + ROUNDING), out["CAFTER"] * (1.0 + ROUNDING)
    out["IR"], out["SR"] = out["IR"] * (1.0 + ROUNDING), out["SR"] * (1.0 + ROUNDING)
    return out


def _widen(s: Mapping[str, np.ndarray], d: float, pulse: tuple[float, float, float]) -> dict[str, np.ndarray] | None:
    """The bounds of :func:`_at` over rho in [rho_j - d, rho_j + d] (module docstring), or None when the small gain
    on the command does not close (d L1(u, b) >= 1/2)."""
    Lkb = float(s["L1"][0, 0])
    if not d * Lkb < 0.5:
        return None
    W1 = s["L1"][0] / (1.0 - d * Lkb)  # ||w_v||_1 per input v, w_v the command's kernel at the cell's rho
    TW1 = (s["TL1"][0] + d * s["TL1"][0, 0] * W1) / (1.0 - d * Lkb)
    L1b, SUPb, TSUPb, TL1b = (s[k][:, :1] for k in ("L1", "SUP", "TSUP", "TL1"))
    out = {
        "L1": s["L1"] + d * L1b * W1[None, :],
        "SUP": s["SUP"] + d * SUPb * W1[None, :],
        "TSUP": s["TSUP"] + d * (TSUPb * W1[None, :] + SUPb * TW1[None, :]),
        "TL1": s["TL1"] + d * (TL1b * W1[None, :] + L1b * TW1[None, :]),
        "AFTER": s["AFTER"] + d * SUPb * W1[None, :],
        "TAFTER": s["TAFTER"] + d * (TSUPb * W1[None, :] + SUPb * TW1[None, :]),
        "TAIL": s["TAIL"] + d * L1b * W1[None, :],
        "HI": s["HI"] + d * SUPb * W1[None, :],
        "LO": s["LO"] - d * SUPb * W1[None, :],
    }  # fmt: skip
    # the pulse: r moves by at most w . (|d eta_2|, |d eta_4|, |d kappa . eta|), whose integrals are the L1 widening's
    iu, ix2, ie2 = OUTPUTS.index("u"), OUTPUTS.index("x2"), OUTPUTS.index("e2")
    wv = np.array(pulse)
    d_int = d * float(W1[1] * (s["L1"][[ix2, ie2, iu], 0] @ wv))
    d_sup = d * float(W1[1] * (s["SUP"][[ix2, ie2, iu], 0] @ wv))
    out["IR"] = s["IR"] + d_int
    out["SR"] = s["SR"] + d_sup
    extra = s["SUP"][:, 0] * d_int + d * s["SUP"][:, 0] * W1[0] * out["IR"]
    out["CONV"], out["CAFTER"] = s["CONV"] + extra, s["CAFTER"] + extra
    for key in ("MU", "MARKS", "LAG", "FUP", "H", "FTAIL"):
        out[key] = s[key]
    out["TB"], out["TZ"] = s["TB"] + d * L1b[0, 0] * W1[0], s["TZ"] + d * L1b[0, 0] * W1[1]
    out["FWIDE"] = d * L1b[:, 0] * W1[0]  # the convolution's widening per unit of sup g: L1(h_cb * w_b)
    # the late windows also from the weighted kernels (e^{mu t} K): the same small gain on weighted L1 norms bounds
    # every rho of the cell, |K(t)| <= e^{-mu t} SUPW; the widening above does not see the decay
    LW = float(s["L1W"][0, 0])
    if d * LW < 0.5:
        W1w = s["L1W"][0] / (1.0 - d * LW)
        supw = s["SUPW"] + d * s["SUPW"][:, :1] * W1w[None, :]
        l1w = s["L1W"] + d * s["L1W"][:, :1] * W1w[None, :]
        irw = float(l1w[[ix2, ie2, iu], 1] @ wv)  # int e^{mu t} r(t) dt
        mu = float(s["MU"])
        for j, mark in enumerate(s["MARKS"]):
            decay = math.exp(-mu * mark)
            t_sup = mark * decay if mu * mark >= 1.0 else 1.0 / (math.e * mu)  # sup_{t >= mark} t e^{-mu t}
            out["AFTER"][j] = np.minimum(out["AFTER"][j], supw * decay)
            out["TAFTER"][j] = np.minimum(out["TAFTER"][j], supw * t_sup)
            out["CAFTER"][j] = np.minimum(out["CAFTER"][j], supw[:, 0] * irw * decay)
        out["TAIL"] = np.minimum(out["TAIL"], l1w * math.exp(-mu * float(s["LAG"])))
    return out


#: The last few :func:`kernel_bounds` of this process (a certificate's exact and measured routes share theirs).
_MEMO: dict[tuple[float, ...], list[tuple[float, float, dict[str, np.ndarray]]]] = {}


def kernel_bounds(k: Sequence[float], l: Sequence[float], eps: float, rho_min: float, rho_max: float,
                  step_after: float = 0.0, pulse: tuple[float, float, float] = (0.0, 0.0, 0.0),
                  cells: int = RHO_CELLS) -> list[tuple[float, float, dict[str, np.ndarray]]]:  # fmt: skip
    """Per cell of rho (low, high, bounds): the kernels' bounds of :func:`_at`, widened over the cell (:func:`_widen`;
    a cell whose small gain does not close is split). ``pulse`` = (c_x, c_e, gamma): the pulse's weights, the last
    scaled by the cell's top rho / rho_max. Raises ComputationError when a cell cannot be bounded.

    Kept for the process by their arguments; the arrays are read-only."""
    key = (*map(float, k), *map(float, l), float(eps), float(rho_min), float(rho_max), float(step_after),
           *map(float, pulse), float(cells))  # fmt: skip
    hit = _MEMO.get(key)
    if hit is None:
        hit = _kernel_bounds(k, l, eps, rho_min, rho_max, step_after, pulse, cells)
        for _, _, bounds in hit:
            for arr in bounds.values():
                arr.setflags(write=False)
        if len(_MEMO) >= 4:
            _MEMO.pop(next(iter(_MEMO)))
        _MEMO[key] = hit
    return list(hit)


def _kernel_bounds(k: Sequence[float], l: Sequence[float], eps: float, rho_min: float, rho_max: float,
                   step_after: float, pulse: tuple[float, float, float],
                   cells: int) -> list[tuple[float, float, dict[str, np.ndarray]]]:  # fmt: skip
    """:func:`kernel_bounds`, computed."""
    edges = list(np.linspace(rho_min, rho_max, cells + 1)) if rho_max > rho_min else [rho_min, rho_max]
    todo = list(pairwise(edges))
    out = []
    while todo:
        a, b = todo.pop(0)
        mid = 0.5 * (a + b)
        wts = (pulse[0], pulse[1], pulse[2] * b / rho_max)
        w = _widen(_at(k, l, eps, mid, step_after, wts), 0.5 * (b - a), wts)
        if w is None:
            if b - a < 1e-6 * max(1.0, abs(rho_max)):
                raise ComputationError(f"the command's small gain does not close at rho = {mid:g}: no peak bound")
            todo[:0] = [(a, mid), (mid, b)]
            continue
        out.append((a, b, w))
    return out


def switch_bound(cells: Sequence[tuple[float, float, Mapping[str, np.ndarray]]], U: Sequence[tuple[np.ndarray, float]],
            s: Mapping[str, np.ndarray]) -> np.ndarray:  # fmt: skip
    """sup_t (|c e^{A_b t} b| * U)(t) per output c over the cell ``s`` of rho_b, U = max over the cells of rho_a of
    their decreasing bounds on the free continuation's command ((values on the cell's grid, its step) in ``U``).

    Each U_a is decreasing, so on any grid its value at a cell's left end bounds it over the cell: the envelope on
    s's grid, then the convolution with the cells' maxima of |c e^{A t} b| (their grid's FFT), what lies beyond the
    grid (the kernel's tail times sup U, the kernel's L1 times U at the grid's end) and the widening over s's cell.
    """
    from scipy.signal import fftconvolve

    h, f = float(s["H"]), s["FUP"]
    n = f.shape[0]
    grid = np.arange(2 * n + 1) * h
    env = np.zeros_like(grid)
    for vals, step in U:
        idx = np.minimum((grid / step).astype(np.int64), len(vals) - 1)  # the left end's point (floor)
        env = np.maximum(env, vals[idx])
    G = np.concatenate([env[:1], env])  # G[m - i] bounds U over the cell m - i - 1 (U(0) before the first)
    conv = np.array([fftconvolve(f[:, c], G[: 2 * n + 1])[: 2 * n].max() for c in range(f.shape[1])]) * h
    conv += ROUNDING * h * f.sum(axis=0) * float(G[: 2 * n + 1].sum())
    L1f = h * f.sum(axis=0) + s["FTAIL"]
    top = float(env[0])
    return np.maximum(conv, L1f * float(env[n])) + s["FTAIL"] * top + s["FWIDE"] * top
