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

__all__ = ["DERIVED_CLINICAL", "clinical_certificate", "derived_clinical_run", "feasibility_table", "fig_premises",
           "premises_table", "rests_on", "safe_set_table"]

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


def clinical_certificate() -> dict[str, Any]:
    """The certificate of clinical-tuned with its premises derived for the clinical conditions (cached: the
    clinical run certifies the same design): its ``feasibility`` and ``safe_set`` sections are the report's."""
    from ..design.certificate import certify_cached
    from ..design.spec import load_design

    return certify_cached(load_design("clinical-tuned", DERIVED_CLINICAL)).to_dict()


def feasibility_table(section: dict[str, Any], runs: dict[str, Any]) -> str:
    """Markdown: per joint the limit, the need at rho_min (witness-sound bracket), and each run's simulated peak
    |tau| beside the need at that run's smallest rho (the need's numerator over the run's fault); then the
    section's findings, one per line."""
    rho0 = section["rho_min"]
    rows = ["| joint | limit | need at ρ_min = " + fmt(rho0, digits=3) + " | margin | "
            + " | ".join(rf"{name}: peak \|τ\| / need at ρ = {fmt(float(np.min(r.rho)), digits=3)}"
                         for name, r in runs.items()) + " |",
            "|---|---|---|---|" + "---|" * len(runs)]  # fmt: skip
    for e in section["joints"]:
        j = e["joint"] - 1
        cells = []
        for r in runs.values():
            rho = float(np.min(r.rho))
            cells.append(f"{fmt(r.metrics['peak_abs_tau'][j], digits=3)} / {fmt(e['need'] * rho0 / rho, digits=3)}")
        lim = "-" if e["limit"] is None else fmt(e["limit"], digits=3)
        margin = "-" if e["margin"] is None else fmt(e["margin"], digits=3)
        rows.append(f"| {e['joint']} | {lim} | {fmt(e['witness_need'], digits=4)}-{fmt(e['need'], digits=4)} | "
                    f"{margin} | " + " | ".join(cells) + " |")  # fmt: skip
    found = ["torques in N m; the need is bracketed by a witness state and the sound bound",
             *(section["reasons"] or ["every joint's need is within its limit"])]
    return "\n".join(rows) + "\n\n" + "\n".join(f"- {r[0].upper()}{r[1:]}." for r in found) + "\n"


def safe_set_table(section: dict[str, Any] | None) -> str:
    """Markdown: Remark 5's claims (joint range, rates, torque), each with its verdict, margin and reason."""
    if not section:
        return "No safe-set claims: the premises are assumed, so nothing is proven about a plant.\n"
    units = {"joint_range": "rad", "rates": "rad/s", "torque": "N m"}
    rows = ["| claim | proven | margin | why |", "|---|---|---|---|"]
    for name, c in section["claims"].items():
        margin = "-" if c["margin"] is None else f"{fmt(c['margin'], digits=3)} {units.get(name, '')}"
        rows.append(f"| {name.replace('_', ' ')} | {'yes' if c['holds'] else 'no'} | {margin} | "
                    f"{c['reasons'][0]} |")  # fmt: skip
    jr = section["claims"].get("joint_range", {})
    if jr.get("reference_margin") is not None:  # the reference itself, whatever the guarantee proves
        rows.append("")
        rows.append(f"The joint ranges are {jr.get('limits_from', 'the arm')}: the region's references (its box less "
                    f"x1_max) lie inside them with a margin of {fmt(jr['reference_margin'], digits=3)} rad.")
    return "\n".join(rows) + "\n"
