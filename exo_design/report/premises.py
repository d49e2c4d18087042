"""Assumption 1 in the report: ||delta|| against the premise's bound, and the constants side by side.

The runs hold the measured delta (:func:`exo_design.sim.loop.measured_premises`) and the bound of their
certificate's premises; the derived premises come from the certificate's ``premises`` section. The
report only reads them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..design.premises import rests_on  # re-exported: the summary and the certificate section read it here
from ..fmt import fmt, fmt_percent
from .plotting import _faults, _figure

__all__ = ["DERIVED_CLINICAL", "derived_clinical_run", "fig_premises", "premises_table", "rests_on"]

#: The shipped clinical-tuned design with its premises derived for the clinical conditions (overrides).
DERIVED_CLINICAL = ('premises.kind="derived"', 'premises.conditions="clinical"')


def derived_clinical_run(*, fast: bool = False) -> Any:
    """The clinical scenario under clinical-tuned with derived premises (its bound is the derived one)."""
    from ..design.spec import load_design
    from ..sim import load_scenario, simulate

    sc = load_scenario("clinical", ["horizon=6.0"] if fast else [])
    return simulate(scenario=sc, design=load_design("clinical-tuned", DERIVED_CLINICAL))


def fig_premises(runs: dict[str, Any]) -> Any:
    """||delta|| (measured) and the premise's bound over time, a panel per run (log scale)."""
    fig = _figure(7.0, 2.6 * len(runs))
    for i, (name, r) in enumerate(runs.items()):
        ax = fig.add_subplot(len(runs), 1, i + 1)
        p = r.metrics["premises"]
        ax.plot(r.t, np.linalg.norm(r.delta, axis=1), lw=0.9, label=r"$\|\delta\|$ measured")
        ax.plot(r.t, r.delta_bound, lw=0.9, ls="--", label=f"{p['kind']} bound")
        over = np.linalg.norm(r.delta, axis=1) > r.delta_bound
        if over.any():
            ax.fill_between(r.t, 0, 1, where=over, transform=ax.get_xaxis_transform(), color="tab:red", alpha=0.12,
                            lw=0, label="premise violated")  # fmt: skip
        _faults(ax, r)
        ax.set_yscale("log")
        ax.set_ylabel(r"rad/s$^2$")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
    ax.set_xlabel("t (s)")
    return fig


def premises_table(runs: dict[str, Any]) -> str:
    """Markdown: for each run, the premise's constants (assumed or derived) beside what the run needed."""
    rows = ["| run | premises | c | v | γ | on the run | needed: v at that c | needed: c at that v |",
            "|---|---|---|---|---|---|---|---|"]
    for name, r in runs.items():
        p = r.metrics["premises"]
        need = p["needed"]
        share = fmt_percent(p["violated_fraction"], digits=1)
        where = "holds on every sample" if p["holds"] else f"violated on {share}"
        if p["outside_fraction"] > 0:
            where += f", {fmt_percent(p['outside_fraction'], digits=1)} outside the region"
        rows.append(f"| {name} | {p['kind']} | {fmt(p['c'], digits=3)} | {fmt(p['v'], digits=3)} | "
                    f"{fmt(p['gamma'], digits=3)} | {where} | {fmt(need['v_at_c'], digits=3)} | "
                    f"{fmt(need['c_at_v'], digits=3)} |")  # fmt: skip
    return "\n".join(rows) + "\n"
