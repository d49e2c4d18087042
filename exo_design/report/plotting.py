"""Figures of a simulation result, one pure function per figure of the paper (Figs. 3-16).

Each function takes a :class:`~exo_design.sim.results.SimulationResult` and returns a
``matplotlib.figure.Figure`` (no pyplot state, so it works headless and in notebooks).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FIGURES", "figures", "fig_tracking", "fig_rate_estimate", "fig_switching", "fig_gain", "fig_torque",
           "fig_joint1_error", "write_figures"]  # fmt: skip


def _figure(width: float = 6.4, height: float = 3.4) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig


def _faults(ax: Any, r: Any) -> None:
    for tf in r.fault_times:
        ax.axvline(tf, color="0.5", lw=0.8, ls=":", label="fault" if tf == r.fault_times[0] else None)


def fig_tracking(r: Any, joint: int) -> Any:
    """Figs. 3-7: q_i against q_di (joint 1-5 of the paper; any joint of an n-joint arm), rad."""
    fig = _figure()
    ax = fig.add_subplot()
    j = joint - 1
    ax.plot(r.t, r.q_d[:, j], lw=1.6, color="0.6", label=f"$q_{{d{joint}}}$")
    ax.plot(r.t, r.q[:, j], lw=1.0, color="C0", label=f"$q_{joint}$")
    _faults(ax, r)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rad")
    ax.set_title(f"Joint {joint}: position tracking ({r.scenario})")
    ax.legend(loc="best", fontsize=8)
    return fig


def fig_rate_estimate(r: Any, joint: int) -> Any:
    """Figs. 8-12: the rate error qd_i - qd_di and its estimate by the observer, rad/s (x_hat = (x1_hat, x2_hat),
    n entries each)."""
    fig = _figure()
    ax = fig.add_subplot()
    j, n = joint - 1, r.q.shape[1]
    ax.plot(r.t, -r.x2[:, j], lw=1.4, color="C0", label=rf"$\dot q_{joint} - \dot q_{{d{joint}}}$")
    ax.plot(r.t, -r.x_hat[:, n + j], lw=1.0, ls="--", color="C3", label="estimate")
    _faults(ax, r)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rad/s")
    lim = np.percentile(np.abs(r.x2[:, j]), 99.5) * 3 + 1e-6
    ax.set_ylim(-lim, lim)
    ax.set_title(f"Joint {joint}: rate error and its estimate ({r.scenario})")
    ax.legend(loc="best", fontsize=8)
    return fig


def fig_switching(r: Any) -> Any:
    """Fig. 13: the switching variables T(t) and theta(t)."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.step(r.t, r.T, where="post", lw=1.4, color="C1", label="T(t)")
    ax.plot(r.t, r.theta, lw=1.0, color="C0", label=r"$\theta(t)$")
    for s in r.switches:
        ax.plot(s.time, s.T_new, "k.", ms=4)
    _faults(ax, r)
    ax.set_xlabel("t (s)")
    ax.set_title(f"Switching mechanism: {len(r.switches)} switches ({r.scenario})")
    ax.legend(loc="best", fontsize=8)
    return fig


def fig_gain(r: Any) -> Any:
    """Fig. 14: the gain eps(t), with Lemma 1's eps* and eps*_LMI."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.step(r.t, r.eps, where="post", lw=1.4, label=r"$\varepsilon(t)$")
    if np.isfinite(r.eps_star):
        ax.axhline(r.eps_star, color="C3", lw=0.8, ls="--", label=r"Lemma 1's $\varepsilon^*$")
    if r.eps_star_lmi > 0:
        ax.axhline(r.eps_star_lmi, color="C2", lw=0.8, ls=":", label=r"$\varepsilon^*_{\mathrm{LMI}}$")
    _faults(ax, r)
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_title(f"Gain-like parameter ({r.scenario})")
    ax.legend(loc="best", fontsize=8)
    return fig


def fig_torque(r: Any) -> Any:
    """Fig. 15: the input torques, N m (symmetric log scale: peaking spans decades)."""
    fig = _figure()
    ax = fig.add_subplot()
    for j in range(r.tau.shape[1]):
        ax.plot(r.t, r.tau[:, j], lw=0.9, label=rf"$\tau_{j + 1}$")
    _faults(ax, r)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("N m")
    ax.set_title(f"Input torque ({r.scenario})")
    ax.legend(loc="best", fontsize=8, ncol=3)
    return fig


def fig_joint1_error(r: Any) -> Any:
    """Fig. 16: q1 - q_d1 (the paper shows it for the run without adaptation), rad."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot(r.t, -r.x1[:, 0], lw=1.0)
    _faults(ax, r)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rad")
    ax.set_yscale("symlog", linthresh=1e-4)
    ax.set_title(f"$q_1 - q_{{d1}}$ ({r.scenario})")
    return fig


def figures(n: int = 5) -> dict[str, Callable[[Any], Any]]:
    """The figures of a run of an n-joint arm: name -> function. The paper's numbers name the tracking and rate
    figures of joints 1-5 (Figs. 3-7 and 8-12); a joint beyond the fifth has no figure number in the paper."""

    def tag(first: int, j: int) -> str:
        return f"fig{first + j:02d}_" if j <= 5 else ""

    return {
        **{f"{tag(2, j)}tracking_q{j}": (lambda r, j=j: fig_tracking(r, j)) for j in range(1, n + 1)},
        **{f"{tag(7, j)}rate_estimate_q{j}": (lambda r, j=j: fig_rate_estimate(r, j)) for j in range(1, n + 1)},
        "fig13_switching": fig_switching,
        "fig14_gain": fig_gain,
        "fig15_torque": fig_torque,
        "fig16_joint1_error": fig_joint1_error,
    }


#: The paper's figures (Figs. 3-16) of a run of the five-joint arm.
FIGURES: dict[str, Callable[[Any], Any]] = figures(5)


def write_figures(r: Any, out_dir: str | Path, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    """Write every figure of :func:`figures` for the run's joints in ``formats`` into ``out_dir``; return the
    paths."""
    import matplotlib.pyplot as plt

    from ..io import atomic_write_with

    out = Path(out_dir)
    paths = []
    for name, make in figures(r.q.shape[1]).items():
        fig = make(r)
        try:
            for ext in formats:
                path = out / f"{name}.{ext}"
                atomic_write_with(path, lambda tmp, ext=ext, fig=fig: fig.savefig(tmp, dpi=150, format=ext))
                paths.append(path)
        finally:
            plt.close(fig)
    return paths
