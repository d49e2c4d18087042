"""The paper's law (Kang & Wang 2013, sections 3.1-3.3): high-gain output feedback with a switched gain eps.

* observer, eq. (3)/(4): x1_hat' = x2_hat - (l1/eps)(y - x1_hat), x2_hat' = u - (l2/eps^2)(y - x1_hat), with the
  measurement y = x1 = q_d - q only (C = [I 0]);
* control u = K(eps) x_hat = (k1/eps^2) x1_hat + (k2/eps) x2_hat, bounded per joint when the design or scenario
  asks for anti-peaking saturation (:class:`Levels`, :func:`saturate`);
* torque, our reading of the paper's u = -M^-1 [C x2 + G + tau_d - tau]: computed torque on the controller's
  nominal model with the estimated rate qd_hat = qd_d - x2_hat, tau = M^(q) (qdd_d - u) + C^(q, qd_hat) qd_hat
  + G^(q); with a perfect model and qd_hat = qd this gives x2' = u exactly;
* supervisor (:class:`Supervisor`): theta' = mu max(0, ||y - x1_hat|| - w) (+ mu_track max(0, ||x1|| - bound)
  for the tracking kind), w = 2 M varsigma eps (the certificate's dead-zone constant times eps) or a given
  constant; eps = 1/(sigma T) with T the current threshold (eps >= eps_min when a floor is set); a switch
  multiplies T by a.

On the device (:meth:`PaperLaw.step_function`), every h = 1/sample_rate seconds: eps_k = 1/(sigma T_k), u_k =
K(eps_k) x_hat_k, the computed torque at the measured angle, clipped to the drives' limits; the observer is
updated with the command the plant receives (that of ``delay`` samples ago), discretised "exact" or "euler"
(:func:`observer_matrices`); theta by the rectangle rule, and at most one switch per sample.

The exact observer in closed form. Per joint F(eps) = A + L(eps) C = D^-1 (F1 / eps) D with F1 = [[l1, 1],
[l2, 0]] and D = diag(1, eps), so e^{F h} = D^-1 e^{F1 tau} D (tau = h / eps) and int_0^h e^{F s} ds = eps D^-1
F1^-1 (e^{F1 tau} - I) D. For the 2 x 2 matrix F1 with eigenvalues lambda_1, lambda_2 (Putzer): e^{F1 tau} =
(e^{l1 tau} (F1 - l2 I) - e^{l2 tau} (F1 - l1 I)) / (l1 - l2) for distinct real ones, e^{alpha tau} (cos(beta tau)
I + sin(beta tau) / beta (F1 - alpha I)) for alpha +- i beta, e^{l tau} (I + tau (F1 - l I)) for a double one (and
for real ones closer than 1e-6 relative, where the first form cancels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .base import Continuous, Device, clip

__all__ = ["PaperLaw", "Supervisor", "Levels", "saturate", "observer_rhs", "observer_matrices"]


@dataclass(frozen=True)
class Supervisor:
    """The switching mechanism.

    ``kind`` "estimation": theta-dot = mu max(0, ||x1 - x1_hat|| - w), the paper's law.
    ``kind`` "tracking": in addition mu_track max(0, ||x1|| - bound), with eps never below eps_min.
    ``dead_zone`` is None for w = 2 M varsigma eps from the certificate, or a constant (rad).
    """

    kind: str
    adaptation: bool
    eps: float | None
    dead_zone: float | None
    bound: float | None
    mu_track: float
    eps_min: float


@dataclass(frozen=True)
class Levels:
    """Per-joint bounds: on u (rad/s^2), on x1_hat (rad) and x2_hat (rad/s); None: not bounded."""

    u: tuple[float, ...] | None
    x1: tuple[float, ...] | None
    x2: tuple[float, ...] | None
    by_eps: tuple[tuple[float, float, float], ...] = ()  # "auto": (eps, X1, X2) per certified eps, decreasing


def saturate(levels: Levels | None, x1_hat: Any, x2_hat: Any, eps: Any = None) -> tuple[Any, Any, Any]:
    """(x1_hat, x2_hat) as the law reads them at gain ``eps``, and the bound on u (casadi DM or None).

    The levels come from :func:`exo_design.sim.saturation.saturation_levels`: bounds on u, or on the estimates per
    certified eps (the entry of the nearest certified eps; the geometric midpoints between entries separate them).
    """
    if levels is None:
        return x1_hat, x2_hat, None
    u_max = None if levels.u is None else ca.DM(levels.u)
    if levels.by_eps:
        # eps takes the values of the switching sequence: pick the entry of the nearest certified eps (the
        # geometric midpoints between entries separate them); below the last, the last (a looser bound).
        X1, X2 = levels.by_eps[-1][1], levels.by_eps[-1][2]
        for (e_hi, a1, a2), (e_lo, _, _) in zip(levels.by_eps[-2::-1], levels.by_eps[:0:-1], strict=True):
            mid = math.sqrt(e_hi * e_lo)
            X1, X2 = ca.if_else(eps >= mid, a1, X1), ca.if_else(eps >= mid, a2, X2)
        x1_hat = ca.fmin(ca.fmax(x1_hat, -X1), X1)
        x2_hat = ca.fmin(ca.fmax(x2_hat, -X2), X2)
        return x1_hat, x2_hat, u_max
    if levels.x1 is not None:
        b = ca.DM(levels.x1)
        x1_hat = ca.fmin(ca.fmax(x1_hat, -b), b)
    if levels.x2 is not None:
        b = ca.DM(levels.x2)
        x2_hat = ca.fmin(ca.fmax(x2_hat, -b), b)
    return x1_hat, x2_hat, u_max


def observer_rhs(x_hat: Any, y: Any, u: Any, eps: Any, l1: float, l2: float) -> Any:
    """The observer of eq. (3)/(4): d/dt x_hat = A x_hat + B u - L(eps)(y - C x_hat), stacked (x1, x2)."""
    n = x_hat.shape[0] // 2
    e = y - x_hat[:n]
    return ca.vertcat(x_hat[n:] - (l1 / eps) * e, u - (l2 / eps**2) * e)


def _expm_2x2(F1: np.ndarray, tau: Any) -> list[list[Any]]:
    """e^{F1 tau} for a constant real 2 x 2 ``F1`` and a symbolic (or numeric) ``tau`` (Putzer)."""
    lam = np.linalg.eigvals(F1)
    I2 = np.eye(2)
    if abs(lam[0].imag) > 0:
        al, be = float(lam[0].real), abs(float(lam[0].imag))
        c, s = ca.cos(be * tau), ca.sin(be * tau) / be
        M = [[c * I2[i, j] + s * (F1[i, j] - al * I2[i, j]) for j in range(2)] for i in range(2)]
        return [[ca.exp(al * tau) * M[i][j] for j in range(2)] for i in range(2)]
    l1, l2 = float(lam[0].real), float(lam[1].real)
    if abs(l1 - l2) <= 1e-6 * max(abs(l1), abs(l2)):
        lm = 0.5 * (l1 + l2)
        return [[ca.exp(lm * tau) * (I2[i, j] + tau * (F1[i, j] - lm * I2[i, j])) for j in range(2)]
                for i in range(2)]  # fmt: skip
    e1, e2 = ca.exp(l1 * tau), ca.exp(l2 * tau)
    return [[(e1 * (F1[i, j] - l2 * I2[i, j]) - e2 * (F1[i, j] - l1 * I2[i, j])) / (l1 - l2) for j in range(2)]
            for i in range(2)]  # fmt: skip


def observer_matrices(l: tuple[float, float], eps: Any, h: float, observer: str) -> tuple[Any, Any, Any]:
    """(Phi, Gamma_u, Gamma_y) of one joint's discretised observer, as nested lists (casadi or float).

    ``observer`` "exact" (closed form of the module docstring) or "euler" (forward Euler).
    """
    l1, l2 = float(l[0]), float(l[1])
    if observer == "euler":
        Phi = [[1.0 + h * l1 / eps, h], [h * l2 / eps**2, 1.0]]
        return Phi, [0.0, h], [-h * l1 / eps, -h * l2 / eps**2]
    F1 = np.array([[l1, 1.0], [l2, 0.0]])
    E = _expm_2x2(F1, h / eps)
    Fi = np.linalg.inv(F1)
    # e^{F h} = D^-1 E D, D = diag(1, eps): entry (i, j) scales by d_j / d_i.
    d = [1.0, eps]
    Phi = [[E[i][j] * d[j] / d[i] for j in range(2)] for i in range(2)]
    # W = int_0^h e^{F s} ds = eps D^-1 F1^-1 (E - I) D.
    EmI = [[E[i][j] - (1.0 if i == j else 0.0) for j in range(2)] for i in range(2)]
    core = [[sum(Fi[i, m] * EmI[m][j] for m in range(2)) for j in range(2)] for i in range(2)]
    W = [[eps * core[i][j] * d[j] / d[i] for j in range(2)] for i in range(2)]
    G_u = [W[0][1], W[1][1]]  # W B, B = (0, 1)
    Lv = [l1 / eps, l2 / eps**2]
    G_y = [-(W[0][0] * Lv[0] + W[0][1] * Lv[1]), -(W[1][0] * Lv[0] + W[1][1] * Lv[1])]  # -W L
    return Phi, G_u, G_y


def _norm(v: Any) -> Any:
    """||v||, with a Jacobian that is finite at v = 0 (casadi's norm_2 differentiates to 0/0 there, and CVODES'
    Newton iteration fails on a run that starts exactly on its reference): sqrt(v.v + 1e-300), equal to ||v|| in
    float64 wherever ||v|| > 1e-150."""
    return ca.sqrt(ca.sumsqr(v) + 1e-300)


@dataclass(frozen=True)
class PaperLaw:
    """The paper's law (the module docstring): the gains k = (k1, k2) and l = (l1, l2), the switching law's sigma,
    growth a, rate mu and dead-zone constant 2 M varsigma, the supervisor and the anti-peaking levels."""

    k: tuple[float, float]
    l: tuple[float, float]
    sigma: float
    a: float
    mu: float
    dead_zone_constant: float
    supervisor: Supervisor
    saturation: Levels | None = None
    name: str = "paper"

    @classmethod
    def from_certificate(cls, cert: Any, *, supervisor: Supervisor, saturation: Levels | None = None) -> PaperLaw:
        """The law of a certificate's gains and switching law."""
        g, sw = cert["gains"], cert["switching"]
        return cls(k=(float(g["k1"]), float(g["k2"])), l=(float(g["l1"]), float(g["l2"])),
                   sigma=float(cert["sigma"]), a=float(sw["a"]), mu=float(sw["mu"]),
                   dead_zone_constant=float(sw["dead_zone_constant"]), supervisor=supervisor,
                   saturation=saturation)  # fmt: skip

    @property
    def eps_floor(self) -> float:
        """The floor of eps (0 unless the supervisor sets one)."""
        return self.supervisor.eps_min

    def eps(self, T: Any) -> Any:
        """eps = 1/(sigma T), never below the floor."""
        floor = self.eps_floor
        return ca.fmax(1.0 / (self.sigma * T), floor) if floor > 0 else 1.0 / (self.sigma * T)

    def _command(self, x1_hat: Any, x2_hat: Any, eps: Any) -> tuple[Any, Any]:
        """u = K(eps) x_hat on the estimates as saturated, and the x2_hat the torque reads."""
        k1, k2 = self.k
        r1, r2, u_max = saturate(self.saturation, x1_hat, x2_hat, eps)  # anti-peaking
        u = (k1 / eps**2) * r1 + (k2 / eps) * r2
        if u_max is not None:
            u = clip(u, u_max)
        return u, r2

    @property
    def adaptation(self) -> bool:
        return self.supervisor.adaptation

    reads_constants = False  # its step reads the controller's constants only through pc

    def n_state(self, controller: Any) -> int:
        return 2 * controller.n_joints

    def initial(self, controller: Any, q0: np.ndarray, x_hat0: np.ndarray) -> np.ndarray:
        return np.asarray(x_hat0, dtype=float)

    def continuous(self, q: Any, qd: Any, q_d: Any, qd_d: Any, qdd_d: Any, w: Any, T: Any, controller: Any,
                   pc: Any) -> Continuous:  # fmt: skip
        n = q.shape[0]
        eps = self.eps(T)
        u, r2 = self._command(w[:n], w[n:], eps)
        qd_hat = qd_d - r2
        tau = controller.torque_expression(q, qd_hat, qdd_d - u, pc)  # Mh (qdd_d - u) + Ch qd_hat + Gh
        y = q_d - q
        return Continuous(u=u, tau=tau, eps=eps, x_hat=w, rates=observer_rhs(w, y, u, eps, self.l[0], self.l[1]),
                          theta_rate=self._theta_rate(y, w, eps))  # fmt: skip

    def device_initial(self, controller: Any, q0: np.ndarray, x_hat0: np.ndarray, T0: float) -> np.ndarray:
        """(x_hat0, T0, T0) and no command in flight (the delay's buffer empty)."""
        return np.concatenate([np.asarray(x_hat0, dtype=float), [T0, T0]])

    def _dead_zone(self, eps: Any) -> Any:
        sup = self.supervisor
        return (self.dead_zone_constant * eps) if sup.dead_zone is None else sup.dead_zone

    def _theta_rate(self, y: Any, w: Any, eps: Any) -> Any:
        """theta' (y = x1 in the continuous loop)."""
        sup = self.supervisor
        if not sup.adaptation:
            return ca.SX(0.0)
        n = y.shape[0]
        rate = self.mu * ca.fmax(0.0, _norm(y - w[:n]) - self._dead_zone(eps))
        if sup.kind == "tracking":
            rate = rate + sup.mu_track * ca.fmax(0.0, _norm(y) - float(sup.bound))
        return rate

    def step_function(self, controller: Any, device: Device, pc: Any = None) -> Any:
        """One sample on the device: the state is (x_hat (2n), theta, T, u[k-delay], ..., u[k-1] (n each))."""
        N = controller.n_joints
        h = 1.0 / device.sample_rate
        d = device.delay
        sup = self.supervisor
        ns = 2 * N + 2 + N * d
        qm, q_d, qd_d, qdd_d = (ca.SX.sym(n, N) for n in ("q", "q_d", "qd_d", "qdd_d"))
        st = ca.SX.sym("state", ns)
        xh1, xh2, theta, T = st[0:N], st[N : 2 * N], st[2 * N], st[2 * N + 1]
        buf_u = st[2 * N + 2 :]
        y = q_d - qm
        eps = self.eps(T)
        u, r2 = self._command(xh1, xh2, eps)
        qd_hat = qd_d - r2
        tau = controller.torque_expression(qm, qd_hat, qdd_d - u, ca.DM(controller.p) if pc is None else pc)
        if device.torque_limits is not None:
            tau = clip(tau, ca.DM(device.torque_limits))
        if d > 0:  # the observer is fed the command the plant receives now: the one of `delay` samples ago
            u_a, new_u = buf_u[0:N], ca.vertcat(buf_u[N:], u)
        else:
            u_a, new_u = u, ca.SX(0, 1)
        Phi, Gu, Gy = observer_matrices(self.l, eps, h, device.observer)
        nx1 = Phi[0][0] * xh1 + Phi[0][1] * xh2 + Gu[0] * u_a + Gy[0] * y
        nx2 = Phi[1][0] * xh1 + Phi[1][1] * xh2 + Gu[1] * u_a + Gy[1] * y
        if sup.adaptation:
            rate = self.mu * ca.fmax(0.0, ca.norm_2(y - xh1) - self._dead_zone(eps))
            if sup.kind == "tracking":
                rate = rate + sup.mu_track * ca.fmax(0.0, ca.norm_2(y) - float(sup.bound))
            theta_n = theta + h * rate
            if self.eps_floor > 0:
                T_n = ca.if_else(ca.logic_and(theta_n > self.a * T, 1.0 / (self.sigma * self.a * T) > self.eps_floor),
                                 self.a * T, T)  # fmt: skip
            else:
                T_n = ca.if_else(theta_n > self.a * T, self.a * T, T)
        else:
            theta_n, T_n = theta, T
        st_n = ca.vertcat(nx1, nx2, theta_n, T_n, new_u)
        extra = [] if pc is None or isinstance(pc, ca.DM) else [pc]  # a symbolic pc: the step's sixth input
        return ca.Function("exo_controller_step", [qm, q_d, qd_d, qdd_d, st, *extra], [tau, st_n, u, eps],
                           ["q", "q_d", "qd_d", "qdd_d", "state", *(["pc"] if extra else [])],
                           ["tau", "state_next", "u", "eps"])  # fmt: skip
