"""Figures of the design review (model, certificate, supervisors): pure functions, data -> Figure."""

from __future__ import annotations

from typing import Any

import numpy as np

from .plotting import _faults, _figure

__all__ = [
    "fig_min_eigenvalue", "fig_energy", "fig_t_minors", "fig_eps_vs_d", "fig_eps_map", "fig_linear_vs_lemma",
    "fig_tracking_all", "fig_supervisors", "fig_peaking", "fig_torque_limits", "fig_noise", "fig_saturation",
    "fig_side_by_side", "fig_scaling",
]  # fmt: skip


def fig_min_eigenvalue(q2: np.ndarray, q3: np.ndarray, ev: np.ndarray, arm: np.ndarray, form: str) -> Any:
    """The smallest eigenvalue of M and of its arm block over the (q2, q3) torus."""
    fig = _figure(7.0, 3.0)
    for k, (data, title) in enumerate(((ev, "M"), (arm, "arm block (joints 1-3)"))):
        ax = fig.add_subplot(1, 2, k + 1)
        im = ax.pcolormesh(q3, q2, data, shading="auto", cmap="viridis")
        fig.colorbar(im, ax=ax, label="kg m$^2$")
        ax.set_xlabel("$q_3$ (rad)")
        ax.set_ylabel("$q_2$ (rad)")
        ax.set_title(f"min eigenvalue of {title} ({form})", fontsize=9)
    return fig


def fig_energy(check: Any, form: str) -> Any:
    """Energy of the unforced model: total (constant) and kinetic (swinging)."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot(check.t, check.kinetic, label="kinetic T")
    ax.plot(check.t, check.energy, label="total T + V")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("J")
    ax.set_title(f"Unforced motion of '{form}' under gravity: relative drift {check.drift:.1e}", fontsize=9)
    ax.legend(fontsize=8)
    return fig


def fig_t_minors(eps: np.ndarray, T11: np.ndarray, T22: np.ndarray, det: np.ndarray, eps_star: float) -> Any:
    """T(eps)'s leading minors against eps, with eps* marked."""
    fig = _figure()
    ax = fig.add_subplot()
    for y, label in ((T11, "$T_{11}$"), (T22, "$T_{22}$"), (det, r"$\det T$")):
        ax.plot(eps, np.sign(y) * np.log10(1 + np.abs(y)), label=label)
    ax.axhline(0, color="0.3", lw=0.6)
    ax.axvline(eps_star, color="C3", ls="--", lw=0.9, label=r"$\varepsilon^*$")
    ax.set_xscale("log")
    ax.set_xlabel(r"$\varepsilon$")
    ax.set_ylabel(r"sign $\cdot\,\log_{10}(1 + |\cdot|)$")
    ax.set_title(r"Leading minors of $T(\varepsilon)$ at the worst case", fontsize=9)
    ax.legend(fontsize=8)
    return fig


def fig_eps_vs_d(d: np.ndarray, eps: np.ndarray, d_opt: float) -> Any:
    """The worst-case eps* against the Lyapunov weight d."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot(d, eps)
    ax.axvline(d_opt, color="C3", ls="--", lw=0.9, label=f"optimal d = {d_opt:.4g}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("d")
    ax.set_ylabel(r"worst-case $\varepsilon^*$")
    ax.legend(fontsize=8)
    return fig


def fig_eps_map(c: np.ndarray, rho: np.ndarray, values: np.ndarray, worst: tuple[float, float]) -> Any:
    """eps* over the (c, rho) box at the certified d, with the worst case marked."""
    fig = _figure(5.6, 3.6)
    ax = fig.add_subplot()
    im = ax.pcolormesh(rho, c, np.log10(values), shading="auto", cmap="magma")
    fig.colorbar(im, ax=ax, label=r"$\log_{10}\varepsilon^*$")
    ax.plot(worst[1], worst[0], "c*", ms=12, label="worst case")
    ax.set_xlabel(r"$\rho$")
    ax.set_ylabel("c'")
    ax.legend(fontsize=8, loc="upper right")
    return fig


def fig_linear_vs_lemma(rates: np.ndarray, lemma: np.ndarray, lmi: np.ndarray, lin: np.ndarray) -> Any:
    """Lemma 1's eps*, eps*_LMI and the linear closed loop's largest stable eps, per uncertainty rate."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot(rates, lemma, "o-", label=r"Lemma 1: certified $\varepsilon^*$")
    ax.plot(rates, lmi, "^-", label=r"LMI: certified $\varepsilon^*_{\mathrm{LMI}}$")
    ax.plot(rates, lin, "s-", label=r"linear loop: largest stable $\varepsilon$")
    ax.set_yscale("log")
    ax.set_xlabel("uncertainty rate c")
    ax.set_ylabel(r"$\varepsilon$")
    ax.legend(fontsize=8)
    return fig


def fig_tracking_all(r: Any) -> Any:
    """Figs. 3-7 in one: every joint against its reference (n rows for an n-joint arm)."""
    n = r.q.shape[1]
    fig = _figure(7.0, 1.2 * n)
    for j in range(n):
        ax = fig.add_subplot(n, 1, j + 1)
        ax.plot(r.t, r.q_d[:, j], color="0.6", lw=1.6)
        ax.plot(r.t, r.q[:, j], color="C0", lw=0.9)
        _faults(ax, r)
        ax.set_ylabel(f"$q_{j + 1}$")
        if j < n - 1:
            ax.set_xticklabels([])
    ax.set_xlabel("t (s)")
    return fig


def fig_supervisors(results: dict[str, Any]) -> Any:
    """||x1|| of the same scenario under different supervisors."""
    fig = _figure()
    ax = fig.add_subplot()
    for name, r in results.items():
        ax.plot(r.t, np.linalg.norm(r.x1, axis=1), lw=1.0, label=f"{name} ({len(r.switches)} switches)")
    _faults(ax, next(iter(results.values())))
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"$\|x_1\|$ (rad)")
    ax.legend(fontsize=8)
    return fig


def fig_peaking(r: Any, t_max: float = 0.5) -> Any:
    """The observer's peaking: the estimated rate errors at the start."""
    fig = _figure()
    ax = fig.add_subplot()
    sel = r.t <= t_max
    n = r.q.shape[1]
    for j in range(n):
        ax.plot(r.t[sel], r.x_hat[sel, n + j], lw=0.9, label=rf"$\hat x_{{2,{j + 1}}}$")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rad/s")
    ax.set_title(f"Observer peaking ({r.scenario}): peak {np.abs(r.x_hat[:, n:]).max():.3g} rad/s", fontsize=9)
    ax.legend(fontsize=8, ncol=3)
    return fig


def fig_torque_limits(r: Any, limits: Any) -> Any:
    """Torques against their limits."""
    fig = _figure(7.0, 4.0)
    n = r.tau.shape[1]
    for j in range(n):
        ax = fig.add_subplot(1, n, j + 1)
        ax.plot(r.t, r.tau[:, j], lw=0.8)
        if limits is not None:
            for s in (-1, 1):
                ax.axhline(s * limits[j], color="C3", ls="--", lw=0.8)
        ax.set_title(rf"$\tau_{j + 1}$ (N m)", fontsize=8)
        ax.set_xlabel("t (s)", fontsize=8)
        ax.tick_params(labelsize=7)
    return fig


def fig_noise(study: Any) -> Any:
    """The noise study: steady-state RMS of ||x1|| and of ||tau|| against eps, the certified window shaded; for a
    baseline law's study (``axis`` "noise"), against the encoder noise, the scenario's own level marked."""
    fig = _figure(6.4, 5.0)
    axis = getattr(study, "axis", "eps")
    pts = [p for p in study.points if p.stable]
    bad = [p for p in study.points if not p.stable]
    x = np.array([getattr(p, axis) for p in pts])
    for i, (key, label) in enumerate((("x1_rms", r"RMS $\|x_1\|$ (rad)"), ("tau_rms", r"RMS $\|\tau\|$ (N m)"))):
        ax = fig.add_subplot(2, 1, i + 1)
        if pts:
            ax.loglog(x, [getattr(p, key) for p in pts], "o-", color="C0", label="stable runs")
        for p in bad:
            ax.axvline(getattr(p, axis), color="C3", lw=0.6, ls=":")
        if axis == "noise" and study.noise > 0:
            ax.axvline(study.noise, color="C2", lw=0.9, ls="--", label="the scenario's noise")
        if axis == "eps" and study.eps_min is not None:
            hi = study.eps_star if study.eps_star is not None else (x.max() if x.size else study.eps_min * 10)
            ax.axvspan(study.eps_min, hi, color="C2", alpha=0.12, label="certified eps window")
            ax.axvline(study.eps_min, color="C3", lw=0.9, ls="--", label=r"$\varepsilon_{\min}$ (sampled loop)")
        ax.set_ylabel(label)
        if i == 0:
            ax.set_title(f"{study.scenario}: {study.sample_rate:g} Hz, delay {study.delay}, quantum "
                         f"{study.resolution:.2g} rad, noise {study.noise:.2g} rad (red dotted: blew up)", fontsize=8)
            ax.legend(fontsize=7)
    ax.set_xlabel(r"$\varepsilon$ (fixed)" if axis == "eps" else "encoder noise (rad, standard deviation)")
    return fig


def fig_saturation(runs: dict[str, Any], t_max: float = 2.0) -> Any:
    """||tau|| over the first seconds of runs with and without anti-peaking saturation."""
    fig = _figure()
    ax = fig.add_subplot()
    for i, (name, r) in enumerate(runs.items()):
        keep = r.t <= t_max
        ax.semilogy(r.t[keep], np.maximum(np.linalg.norm(r.tau[keep], axis=1), 1e-3), color=f"C{i}", lw=0.9,
                    label=name)  # fmt: skip
    ax.set_xlabel("t (s)")
    ax.set_ylabel(r"$\|\tau\|$ (N m)")
    ax.legend(fontsize=8)
    return fig


def fig_side_by_side(runs: dict[str, Any], track_bound: float | None = None,
                     torque_bound: Any = None) -> Any:  # fmt: skip
    """Two (or more) designs on the same run: ||x1||, eps and the peak |tau_i| over its bound, overlaid."""
    fig = _figure(7.0, 6.4)
    axes = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
    for k, (name, r) in enumerate(runs.items()):
        axes[0].plot(r.t, np.linalg.norm(r.x1, axis=1), lw=1.0, color=f"C{k}", label=name)
        axes[1].plot(r.t, r.eps, lw=1.2, color=f"C{k}", label=f"{name} ({len(r.switches)} switches)")
        if torque_bound is not None:
            ratio = np.max(np.abs(r.tau) / np.asarray(torque_bound, dtype=float), axis=1)
            axes[2].plot(r.t, ratio, lw=0.8, color=f"C{k}", label=name)
        else:
            axes[2].plot(r.t, np.linalg.norm(r.tau, axis=1), lw=0.8, color=f"C{k}", label=name)
    first = next(iter(runs.values()))
    for ax in axes:
        _faults(ax, first)
    if track_bound is not None:
        axes[0].axhline(track_bound, color="k", lw=0.8, ls="--", label="tracking bound")
    if torque_bound is not None:
        axes[2].axhline(1.0, color="k", lw=0.8, ls="--", label="torque bound")
    axes[0].set_yscale("log")
    axes[1].set_yscale("log")
    axes[0].set_ylabel(r"$\|x_1\|$ (rad)")
    axes[1].set_ylabel(r"$\varepsilon$")
    axes[2].set_ylabel(r"max$_i\,|\tau_i|$ / bound" if torque_bound is not None else r"$\|\tau\|$ (N m)")
    axes[2].set_xlabel("t (s)")
    for ax in axes:
        ax.legend(fontsize=7, loc="upper right")
    return fig



def fig_scaling(rows: list[dict[str, float]]) -> Any:
    """Operations and per-call time of the recursive dynamics against n (log-log), with a line of slope 1."""
    from matplotlib.ticker import NullLocator

    fig = _figure(7.0, 3.0)
    n = np.array([r["n"] for r in rows], dtype=float)
    for k, (keys, label) in enumerate(((("ops_aba", "ops_rnea", "ops_inertia"), "operations per call"),
                                       (("time_aba", "time_rnea"), "time per call (s, casadi VM)"))):  # fmt: skip
        ax = fig.add_subplot(1, 2, k + 1)
        for key in keys:
            y = np.array([r[key] for r in rows], dtype=float)
            ax.loglog(n, y, "o-", lw=1.0, ms=3, label={"ops_aba": "ABA", "ops_rnea": "RNEA", "ops_inertia": "M",
                                                       "time_aba": "ABA", "time_rnea": "RNEA"}[key])  # fmt: skip
        first = np.array([r[keys[0]] for r in rows], dtype=float)
        ax.loglog(n, first[0] * n / n[0], color="0.6", ls="--", lw=0.8, label="slope 1")
        ax.set_xticks(n, [str(int(x)) for x in n])
        ax.xaxis.set_minor_locator(NullLocator())
        ax.set_xlabel("joints n")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    return fig
