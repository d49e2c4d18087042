"""Summary figures of a campaign (pure functions of its table)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..sim.results import BOUND
from .plotting import _figure

__all__ = ["fig_error_distribution", "fig_torque_distribution", "fig_eps_reached", "fig_worst_runs",
           "write_campaign_figures"]  # fmt: skip


def fig_error_distribution(ds: Any, summary: Any) -> Any:
    """The steady-state error (max ||x1|| over the last 5 s) over the runs, with the bound."""
    fig = _figure()
    ax = fig.add_subplot()
    v = ds["max_x1_last_5s"].values
    v = v[np.isfinite(v)]
    ax.hist(np.log10(v), bins=30, color="C0")
    ax.axvline(np.log10(BOUND), color="C3", ls="--", label=f"bound {BOUND:g} rad")
    ax.set_xlabel(r"$\log_{10}$ max $\|x_1\|$ over the last 5 s (rad)")
    ax.set_ylabel("runs")
    ax.set_title(f"{100 * summary.within_bound:.0f} % of {summary.runs - summary.failed} runs within the bound"
                 f"{f'; {summary.failed} failed' if summary.failed else ''}", fontsize=9)  # fmt: skip
    ax.legend(fontsize=8)
    return fig


def fig_torque_distribution(ds: Any, summary: Any) -> Any:
    """The peak |tau| over the runs."""
    fig = _figure()
    ax = fig.add_subplot()
    v = ds["peak_abs_tau"].values
    ax.hist(np.log10(v[np.isfinite(v)]), bins=30, color="C1")
    ax.set_xlabel(r"$\log_{10}$ peak $|\tau|$ (N m)")
    ax.set_ylabel("runs")
    return fig


def fig_eps_reached(ds: Any, summary: Any) -> Any:
    """The final eps of every run against the certified eps*."""
    fig = _figure()
    ax = fig.add_subplot()
    ax.plot(ds["run"].values, ds["final_eps"].values, ".", label=r"final $\varepsilon$")
    if summary.eps_star is not None:
        ax.axhline(summary.eps_star, color="C3", ls="--", label=r"certified $\varepsilon^*$")
    ax.set_yscale("log")
    ax.set_xlabel("run")
    ax.legend(fontsize=8)
    ax.set_title(f"{100 * summary.below_eps_star:.0f} % of the runs end below eps*", fontsize=9)
    return fig


def fig_worst_runs(ds: Any, summary: Any) -> Any:
    """The steady-state error against the varied inputs, worst runs marked."""
    fig = _figure(7.0, 3.0)
    worst = [i for i, _ in summary.worst]
    for k, key in enumerate(("rho", "friction", "fault_time")):
        ax = fig.add_subplot(1, 3, k + 1)
        x = ds[key].values
        ax.semilogy(x, ds["max_x1_last_5s"].values, ".", ms=3)
        if worst and np.isfinite(x).any():
            ax.semilogy(x[worst], ds["max_x1_last_5s"].values[worst], "r*", ms=7)
        ax.set_xlabel(f"{key} ({ds[key].attrs.get('units', '')})", fontsize=8)
        ax.tick_params(labelsize=7)
    return fig


def write_campaign_figures(ds: Any, summary: Any, out: str | Path) -> list[Path]:
    """Every campaign figure as PNG into ``out``."""
    outp = Path(out)
    paths = []
    for name, make in (("error_distribution", fig_error_distribution), ("torque_distribution", fig_torque_distribution),
                       ("eps_reached", fig_eps_reached), ("worst_runs", fig_worst_runs)):  # fmt: skip
        import matplotlib.pyplot as plt

        from ..io import atomic_write_with

        path = outp / f"{name}.png"
        fig = make(ds, summary)
        try:
            atomic_write_with(path, lambda tmp, fig=fig: fig.savefig(tmp, dpi=130, format="png"))  # type: ignore[misc]
        finally:
            plt.close(fig)
        paths.append(path)
    return paths
