"""Against the controllers exoskeletons run (issue 43): the paper's law, as its shipped tune ``clinical-tuned``,
beside the shipped tunes of the four baselines (:mod:`exo_design.control`), each tuned by ``exo-design tune``
against the clinical requirements with the same budget, on the same held-out runs.

What the section reads: the requirement checks (:func:`exo_design.check.check_design`, ``exo-design check
--json`` in ``make report``) of the five, one run of each through the clinical scenario's actuator loss (the
nominal run: its fault at 5 s, rho = 0.75, the 75 kg wearer), the same run at four noise levels, and what each
certificate proves. Every number comes from those runs and certificates; the functions here only lay them out.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from ..fmt import fmt, fmt_percent

__all__ = ["LAW_DESIGNS", "NOISE_LEVELS", "checks", "pass_table", "strata_table", "torque_table", "nominal_runs",
           "fault_table", "fault_measures", "fig_through_fault", "noise_rows", "noise_table", "certificate_table",
           "verdict_sentence", "tracking_window", "torque_ratings", "simulated_fraction"]  # fmt: skip

#: label -> the shipped design of each law (the paper's first), in the section's order.
LAW_DESIGNS: dict[str, str] = {"paper's law": "clinical-tuned", "PD + gravity": "clinical-pd",
                               "computed torque": "clinical-ct", "sliding mode": "clinical-smc",
                               "Slotine-Li": "clinical-sl"}  # fmt: skip
#: The encoder noise levels of the noise study (rad, the standard deviation at every sample); 5e-5 is clinical's.
NOISE_LEVELS: tuple[float, ...] = (0.0, 5e-5, 2e-4, 1e-3)


def checks(req: Any, *, runs: int, seed: int, check_dir: str | Path | None = None,
           designs: dict[str, str] | None = None, workers: int | None = None) -> dict[str, Any]:  # fmt: skip
    """The requirement check of each law's design (by label), read from ``check_dir`` when it holds it."""
    from .compare import check_for

    return {lb: check_for(req, d, runs=runs, seed=seed, check_dir=check_dir, workers=workers)
            for lb, d in (designs or LAW_DESIGNS).items()}  # fmt: skip


def _header(labels: list[str], first: str) -> list[str]:
    return [f"| {first} | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]


def pass_table(results: dict[str, Any]) -> str:
    """The fraction of the held-out runs meeting each requirement, per law (Markdown); then every requirement
    the runs simulate (all but ``certified``) and every requirement."""
    labels = list(results)
    out = _header(labels, "requirement")
    for j, row in enumerate(results[labels[0]].table):
        out.append(f"| {row['requirement']} | " + " | ".join(fmt_percent(results[lb].table[j]["fraction"])
                                                              for lb in labels) + " |")  # fmt: skip
    out.append("| every simulated requirement | " + " | ".join(fmt_percent(simulated_fraction(results[lb]))
                                                               for lb in labels) + " |")  # fmt: skip
    out.append("| every requirement | " + " | ".join(f"**{fmt_percent(results[lb].fraction)}**" for lb in labels)
               + " |")  # fmt: skip
    return "\n".join(out) + "\n"


def simulated_fraction(result: Any) -> float:
    """The fraction of a check's runs meeting every requirement a run simulates (all but the proofs')."""
    from ..patient.population import PROOF_REQUIREMENTS

    def meets(r: dict[str, Any]) -> bool:
        vals = r.get("values") or {}
        return r.get("status", "ok") == "ok" and all(
            isinstance(v, dict) and v.get("margin") is not None and float(v["margin"]) >= 0
            for k, v in vals.items() if k not in PROOF_REQUIREMENTS)  # fmt: skip

    return sum(meets(r) for r in result.rows) / max(len(result.rows), 1)


def strata_table(results: dict[str, Any]) -> str:
    """Per wearer stratum (sex, body-mass band): the runs and the fraction meeting every simulated requirement,
    per law (Markdown)."""
    from ..patient.population import patient_strata

    labels = list(results)
    strata = {lb: {s["stratum"]: s for s in patient_strata(results[lb].rows)} for lb in labels}
    out = _header(labels, "wearers (runs)")
    for name, s in strata[labels[0]].items():
        cells = [fmt_percent(strata[lb][name]["simulated"]) if name in strata[lb] else "-" for lb in labels]
        out.append(f"| {name} ({s['runs']}) | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def torque_table(results: dict[str, Any], ratings: Any) -> str:
    """The peak |tau_i| of each joint over the held-out runs, per law, against the drives' ratings (N m)."""
    rows = ["| | " + " | ".join(f"joint {i + 1}" for i in range(len(ratings))) + " |",
            "|---|" + "---|" * len(ratings),
            "| bound (90 % of the rating) | " + " | ".join(fmt(x) for x in ratings) + " |"]  # fmt: skip
    for lb, res in results.items():
        worst = next(r["worst_value"] for r in res.table if r["requirement"] == "torque")
        cells = ["failed"] * len(ratings) if worst is None else [fmt(x) for x in worst]
        rows.append(f"| {lb} | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def _scenario(req: Any, noise: float | None = None) -> Any:
    from ..sim.scenario import load_scenario

    sets = [s for s in req.conditions.scenario_set if noise is None or not s.startswith("implementation.noise=")]
    if noise is not None:
        sets.append(f"implementation.noise={noise!r}")
    return load_scenario(req.conditions.scenario, sets)


def nominal_runs(req: Any, designs: dict[str, str] | None = None, *, horizon: float | None = None) -> dict[str, Any]:
    """The conditions' own scenario (its nominal fault and wearer) on the device, simulated with each law's
    design (by label)."""
    from ..design.spec import load_design
    from ..sim import simulate

    sc = _scenario(req)
    if horizon is not None:
        sc = dataclasses.replace(sc, horizon=float(horizon))
    return {lb: simulate(scenario=sc, design=load_design(d), parametric_plant=True, compile_c=False)
            for lb, d in (designs or LAW_DESIGNS).items()}  # fmt: skip


def fault_measures(r: Any, bound: float, settle: float, ratings: Any) -> dict[str, float]:
    """One run's tracking before and after its first fault: the largest ||x1|| from ``settle`` to the fault
    (rad), the largest after it (rad), the time ||x1|| last exceeds ``bound`` after it (s after the fault; 0 if
    never) and the peak of max_i |tau_i| / rating_i after it."""
    e = np.linalg.norm(r.x1, axis=1)
    tf = min(r.fault_times) if r.fault_times else float(r.t[-1])
    before = (r.t >= settle) & (r.t < tf)
    after = r.t >= tf
    over = np.flatnonzero(after & (e > bound))
    ratio = np.max(np.abs(r.tau) / np.asarray(ratings, dtype=float), axis=1)
    return {"steady": float(np.max(e[before])) if before.any() else float("nan"),
            "after": float(np.max(e[after])) if after.any() else float("nan"),
            "recovery": float(r.t[over[-1]] - tf) if over.size else 0.0,
            "torque_after": float(np.max(ratio[after])) if after.any() else float("nan")}  # fmt: skip


def fault_table(runs: dict[str, Any], bound: float, settle: float, ratings: Any) -> str:
    """:func:`fault_measures` of each law's run (Markdown)."""
    out = ["| | steady ‖x₁‖ before the fault (rad) | largest ‖x₁‖ after it (rad) | "
           f"above {fmt(bound)} rad until (s after it) | peak torque / its bound after it |", "|---|---|---|---|---|"]
    for lb, r in runs.items():
        m = fault_measures(r, bound, settle, ratings)
        out.append(f"| {lb} | {fmt(m['steady'])} | {fmt(m['after'])} | {fmt(m['recovery'])} | "
                   f"{fmt(m['torque_after'], 'ratio')} |")  # fmt: skip
    return "\n".join(out) + "\n"


def fig_through_fault(runs: dict[str, Any], bound: float, ratings: Any) -> Any:
    """Tracking error ||x1|| (log) and the largest torque over its rating, of every law through the fault."""
    from .plotting import _faults, _figure

    fig = _figure(7.0, 5.2)
    axes = [fig.add_subplot(2, 1, i + 1) for i in range(2)]
    lim = np.asarray(ratings, dtype=float)
    for k, (lb, r) in enumerate(runs.items()):
        axes[0].plot(r.t, np.maximum(np.linalg.norm(r.x1, axis=1), 1e-7), lw=1.0, color=f"C{k}", label=lb)
        axes[1].plot(r.t, np.max(np.abs(r.tau) / lim, axis=1), lw=0.8, color=f"C{k}", label=lb)
    for ax in axes:
        _faults(ax, next(iter(runs.values())))
    axes[0].legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.02), ncol=3, frameon=False)
    axes[0].axhline(bound, color="k", lw=0.8, ls="--")
    axes[1].axhline(1.0, color="k", lw=0.8, ls="--")
    axes[0].set_yscale("log")
    axes[0].set_ylabel(r"$\|x_1\|$ (rad)")
    axes[1].set_ylabel(r"max$_i\,|\tau_i|$ / bound$_i$")
    axes[1].set_xlabel("t (s)")
    return fig


def noise_rows(req: Any, designs: dict[str, str] | None = None, levels: tuple[float, ...] = NOISE_LEVELS, *,
               horizon: float | None = None) -> list[dict[str, Any]]:  # fmt: skip
    """Each law's nominal run at each encoder noise level: the steady ||x1|| before the fault (rad) and the peak
    torque over its rating (the whole run); a run that blows up (:class:`~exo_design.errors.SimulationError`)
    is recorded as failed."""
    from ..design.spec import load_design
    from ..errors import SimulationError
    from ..sim import simulate

    settle = tracking_window(req)[1]
    ratings = np.asarray(torque_ratings(req), dtype=float)
    out = []
    for level in levels:
        sc = _scenario(req, level)
        if horizon is not None:
            sc = dataclasses.replace(sc, horizon=float(horizon))
        for lb, name in (designs or LAW_DESIGNS).items():
            try:
                r = simulate(scenario=sc, design=load_design(name), parametric_plant=True, compile_c=False)
            except SimulationError:
                out.append({"law": lb, "noise": level, "steady": None, "torque": None, "failed": True})
                continue
            m = fault_measures(r, float("inf"), settle, ratings)
            out.append({"law": lb, "noise": level, "steady": m["steady"],
                        "torque": float(np.max(np.abs(r.tau) / ratings)), "failed": False})  # fmt: skip
    return out


def noise_table(rows: list[dict[str, Any]]) -> str:
    """:func:`noise_rows` as one row per law, a column per noise level: steady ||x1|| (rad); peak torque/rating."""
    levels = sorted({r["noise"] for r in rows})
    laws = list(dict.fromkeys(r["law"] for r in rows))
    out = ["| | " + " | ".join(f"noise {fmt(x)} rad" for x in levels) + " |", "|---|" + "---|" * len(levels)]
    for lb in laws:
        cells = []
        for x in levels:
            r = next(r for r in rows if r["law"] == lb and r["noise"] == x)
            cells.append("failed" if r["failed"] else f"{fmt(r['steady'])}; {fmt(r['torque'], 'ratio')}")
        out.append(f"| {lb} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def tracking_window(req: Any) -> tuple[float, float]:
    """The tracking requirement's bound (rad) and its settling time (s)."""
    q = next(q for q in req.requirements if q.kind == "tracking")
    return float(q.bound[0]), float(q.settle)


def torque_ratings(req: Any) -> list[float]:
    """The torque requirement's bound per joint (N m)."""
    q = next(q for q in req.requirements if q.kind == "torque")
    b = [float(x) for x in q.bound]
    return b * 5 if len(b) == 1 else b


def certificate_table(designs: dict[str, str] | None = None) -> str:
    """What each law's certificate proves on the clinical conditions' derived premises (Markdown): the paper's by
    its certificate (verdict, the deciding proof, the guaranteed bound), a baseline's by
    :func:`exo_design.design.law_certificate.certify_law` (each claim's verdict, a bound where one is certified,
    and "not covered" where theory gives nothing)."""
    from ..design.certificate.certify import certify_cached
    from ..design.law_certificate import certify_law
    from ..design.spec import load_design
    from .compare import proof_name
    from .premises import DERIVED_CLINICAL

    out = ["| design (law) | tracking | its other claims (the drives' limits, the sampled loop, ...) |",
           "|---|---|---|"]
    for lb, name in (designs or LAW_DESIGNS).items():
        d = load_design(name, DERIVED_CLINICAL)
        if d.law is None:
            c = certify_cached(d).to_dict()
            g = c.get("guarantee") or {}
            bound = g.get("x1_bound")
            track = (f"{c['verdict']} (decided by {proof_name(c.get('certified_by'))})"
                     + (f"; guaranteed ‖x₁‖ ≤ {fmt(bound)} rad after the last switch" if bound is not None else ""))
            torque = ((c.get("safe_set") or {}).get("claims") or {}).get("torque") or {}
            held = "proven" if torque.get("holds") else "not proven"
            eps_min = fmt(c["sampled"]["eps_min"], "eps")
            out.append(f"| {lb} ({name}; Lemma 1, the LMI) | {track} | torque limits: {held} (the safe set's torque "
                       f"claim); sampled loop: covered above the sampled ε_min = {eps_min} |")
            continue
        cl = certify_law(d).claims
        order = [k for k in cl if k not in ("tracking", "torque_limits", "sampled")] + ["torque_limits", "sampled"]
        other = "; ".join(_other_cell(k, cl[k]) for k in order)
        out.append(f"| {lb} ({name}; {d.law.name}) | {_claim_cell(cl['tracking'])} | {other} |")
    return "\n".join(out) + "\n"


def _other_cell(name: str, x: dict[str, Any]) -> str:
    """A claim beside tracking, in a few words: its name, verdict and certified bound (PD's equilibrium of a hold is
    on ||e||, the error at rest)."""
    bound = f", ‖e‖ ≤ {fmt(x['bound'])} rad" if x["verdict"] == "certified" and x.get("bound") is not None else ""
    label = {"sampled": "sampled loop", "set_point": "set point"}.get(name, name.replace("_", " "))
    return f"{label}: {x['verdict']}{bound}"


def _claim_cell(x: dict[str, Any]) -> str:
    bound = f", ‖x₁‖ ≤ {fmt(x['bound'])} rad" if x["verdict"] == "certified" else ""
    return f"{x['verdict']}{bound}: {x['reason']}".replace("|", "\\|")  # a norm's bars are not the table's


def verdict_sentence(results: dict[str, Any], runs: dict[str, Any], bound: float, settle: float,
                     ratings: Any) -> str:  # fmt: skip
    """The executive summary's sentence: whether the paper's law earns its complexity, by the simulated pass
    fractions, the worst held-out tracking and the tracking after the fault, against the best baseline."""
    labels = list(results)
    paper, rest = labels[0], labels[1:]

    def worst_tracking(lb: str) -> float:
        v = next(r["worst_value"] for r in results[lb].table if r["requirement"] == "tracking")
        return float("inf") if v is None else float(v)

    frac = {lb: simulated_fraction(results[lb]) for lb in labels}
    best = min(rest, key=lambda lb: (-frac[lb], worst_tracking(lb)))
    after = {lb: fault_measures(runs[lb], bound, settle, ratings)["after"] for lb in (paper, best)}
    ratio = worst_tracking(best) / worst_tracking(paper)
    earns = frac[paper] >= frac[best] and ratio > 1.0
    verdict = ("earns its complexity on tracking" if earns and ratio >= 2.0 else
               "buys little over it" if earns else "does not earn its complexity")  # fmt: skip
    closest = min(rest, key=worst_tracking)
    near = ""
    if closest != best and worst_tracking(closest) < worst_tracking(best):
        near = (f"; {closest} tracks closer ({fmt(worst_tracking(closest))} rad, "
                f"{fmt(worst_tracking(closest) / worst_tracking(paper), 'ratio')}x) but meets every simulated "
                f"requirement on {fmt_percent(frac[closest])} of the runs")
    return (f"Against the controllers exoskeletons run, the paper's law {verdict}: it meets every simulated "
            f"requirement on {fmt_percent(frac[paper])} of the held-out runs against {fmt_percent(frac[best])} for "
            f"the best baseline ({best}), with a worst tracking error of {fmt(worst_tracking(paper))} rad against "
            f"{fmt(worst_tracking(best))} ({fmt(ratio, 'ratio')}x) and {fmt(after[paper])} against "
            f"{fmt(after[best])} rad after the actuator loss{near}; {_certified_clause(results[paper])}.")


def _certified_clause(result: Any) -> str:
    row = next((r for r in result.table if r["requirement"] == "certified"), None)
    if row is None or row["fraction"] <= 0:
        return "and no law, the paper's included, has a certificate that holds on these runs"
    return f"and only the paper's law is certified, on {fmt_percent(row['fraction'])} of them"
