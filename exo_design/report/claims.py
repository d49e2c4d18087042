"""The reviewer's question: what the paper claims (section 4, Figs. 3-16) against what we measure.

Each claim is checked on the shipped scenarios "paper" and "paper-no-adaptation" with the shipped
design; a claim that does not reproduce is reported as such (a finding, not a bug to tune away).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..fmt import fmt
from ..sim.results import BOUND, SimulationResult, certified_phrase, premise_phrase, settle_phrase

__all__ = ["Claim", "evaluate_claims", "claims_table", "claims_text", "run_claims"]


@dataclass(frozen=True)
class Claim:
    """One claim: what the paper says, what was measured, and the verdict."""

    claim: str
    paper: str
    measured: str
    verdict: str  # "reproduced" or "not reproduced"


def evaluate_claims(adaptive: SimulationResult, fixed: SimulationResult) -> list[Claim]:
    """The claims of section 4, from the runs with and without adaptation."""
    # The criterion and the words are those of `exo-design simulate` (metrics of results.compute_metrics):
    # the time from which the norm stays below its bound until the fault (or the end of the run).
    m = adaptive.metrics
    tf = m["first_fault"] if m["first_fault"] is not None else adaptive.horizon
    t_acc = m["settle_time_before_fault"]
    t_est = m["estimation_settle_time_before_fault"]
    fault = adaptive.metrics["faults"][0] if adaptive.metrics["faults"] else None
    sw_after = fault["switches_after"] if fault else 0
    last_a, last_f = adaptive.metrics["max_x1_last_5s"], fixed.metrics["max_x1_last_5s"]
    prem = m.get("premises")
    holds = bool(prem is not None and prem["holds"])

    return [
        Claim("uncertainties accommodated", "in less than 3.5 s (||x1|| inside the 0.1 mm bound)",
              settle_phrase(m, "x1").split("; after")[0],
              "reproduced" if t_acc is not None and t_acc <= 3.5 else "not reproduced"),
        Claim("rates estimated", "in less than 10 s",
              settle_phrase(m, "estimate").split("; after")[0],
              "reproduced" if t_est is not None and t_est <= 10 else "not reproduced"),
        Claim("eps re-adjusted after the fault",
              f"at t = {fmt(tf, 'time')} s, eps is readjusted and stability recovered",
              f"{sw_after} switch(es) after the fault; eps stays {fmt(adaptive.eps[-1], 'eps')}; max ||x1|| after it "
              f"{fmt(fault['max_x1_after'], digits=3)} rad" if fault else "no fault in the scenario",
              "reproduced" if sw_after > 0 else "not reproduced"),
        Claim("Assumption 1 holds on the paper's experiment",
              "||delta|| <= c (||x1|| + ||x2||) + v (the premise of Lemma 1 and Theorem 1)",
              f"measured delta = x2' - rho u on the adaptive run: {premise_phrase(m)}",
              "reproduced" if holds else "not reproduced"),
        Claim("the final eps certified (Theorem 1)", "the switching reaches an eps at which stability is guaranteed",
              f"the adaptive run ends at eps {fmt(adaptive.eps[-1], 'eps')}: {certified_phrase(m)}; without adaptation "
              f"at {fmt(fixed.eps[-1], 'eps')}: {certified_phrase(fixed.metrics)}"
              + ("" if holds else "; the certificate's premises (Assumption 1) do not hold on the run, so it certifies "
                                  "nothing about it"),
              "reproduced" if adaptive.certified_by in m["final_eps_certified_by"] and holds else "not reproduced"),
        Claim("the 0.1 mm bound kept", "the tracking error bound is guaranteed in the stationary situation",
              f"max ||x1|| over the last 5 s: {fmt(last_a, 'angle')} rad (bound {fmt(BOUND, 'angle')} rad)",
              "reproduced" if last_a <= BOUND else "not reproduced"),
        Claim("degraded tracking without adaptation (Fig. 16)", "q1 - q_d1 is worse without the mechanism",
              f"max ||x1|| over the last 5 s: {fmt(last_f, 'angle')} rad without, {fmt(last_a, 'angle')} rad with "
              "adaptation",
              "reproduced" if last_f > last_a else "not reproduced"),
        Claim("all signals bounded", "all the signals remain bounded during operation",
              f"peak |tau| {fmt(max(adaptive.metrics['peak_abs_tau']), digits=4)} N m, peak ||x - x_hat|| "
              f"{fmt(adaptive.metrics['peak_observer_error'], digits=4)} (observer peaking)",
              "reproduced" if np.isfinite(adaptive.tau).all() else "not reproduced"),
    ]  # fmt: skip


def run_claims() -> tuple[list[Claim], SimulationResult, SimulationResult]:
    """Simulate the shipped scenarios and evaluate the claims."""
    from ..sim import load_scenario, simulate

    adaptive = simulate(scenario=load_scenario("paper"))
    fixed = simulate(scenario=load_scenario("paper-no-adaptation"))
    return evaluate_claims(adaptive, fixed), adaptive, fixed


def claims_table(claims: list[Claim]) -> str:
    """The claims as a Markdown table."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|")  # ||x1|| would end the cell

    rows = ["| claim | the paper says | measured | verdict |", "|---|---|---|---|"]
    rows += [f"| {cell(c.claim)} | {cell(c.paper)} | {cell(c.measured)} | {c.verdict} |" for c in claims]
    return "\n".join(rows) + "\n"


def claims_text(claims: list[Claim]) -> str:
    """The claims for the terminal: one block a claim, plain text (no Markdown escapes)."""
    out = []
    for c in claims:
        out += [f"{c.claim}: {c.verdict.upper()}", f"  the paper says: {c.paper}", f"  measured:       {c.measured}"]
    return "\n".join(out) + "\n"


def to_dict(claims: list[Claim]) -> list[dict[str, Any]]:
    """JSON-ready claims."""
    return [c.__dict__ for c in claims]
