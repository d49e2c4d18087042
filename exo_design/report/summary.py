"""The executive summary that opens the design review: one or two pages a reviewer reads first.

What was designed and where it came from; whether it is certified, by which proof, over which
eps window and at which operating eps; the requirement checks with their margins; the paper's
claims; and the findings that count (the audit's numbers, the dead-zone finding, anything not
certified), each linked to the section that shows it. Every number comes from the certificate
(``certificate.json``), the runs' metrics, the requirement check (``exo-design check --json``) or
the audit (``audit.json``), formatted by :func:`exo_design.fmt.fmt`; the summary computes none.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..fmt import fmt, fmt_list, fmt_percent
from .compare import gains_text, proof_name, window_text

__all__ = ["SECTIONS", "summary_markdown", "show_summary", "show_contents", "show_appendix_start"]

#: Sections of the report the summary links to: key -> (title, anchor). The anchors are those pandoc
#: (and JupyterLab) give the headings of the notebooks.
SECTIONS: dict[str, tuple[str, str]] = {
    "model": ("The exoskeleton model", "the-exoskeleton-model"),
    "audit": ("Audit against the derivation from link data", "audit-against-the-derivation-from-link-data"),
    "certificate": ("Gains and certificate", "gains-and-certificate"),
    "claims": ("The paper's claims against the measurements", "the-papers-claims-against-the-measurements"),
    "experiment": ("The paper's experiment", "the-papers-experiment"),
    "device": ("The controller on the device", "the-controller-on-the-device"),
    "compare": ("Design against baseline", "design-against-baseline"),
    "laws": ("Against the controllers exoskeletons run", "against-the-controllers-exoskeletons-run"),
    "appendix": ("Reference tables", "reference-tables"),
}


#: The unit of each requirement's bound and value (torque per joint; the observer error mixes rad and rad/s).
UNITS = {"torque": "N m", "tracking": "rad", "observer": "rad, rad/s", "certified": "ε"}


def _link(key: str) -> str:
    title, anchor = SECTIONS[key]
    return f"[→ {title}](#{anchor})"


def _design_lines(cert: dict[str, Any]) -> list[str]:
    d = cert["design"]
    g, u, s = d["gains"], d["uncertainty"], d["switching"]

    about = d.get("about", {})
    return [
        f"**Design** `{about.get('name', cert.get('source', ''))}` (from `{cert.get('source', '')}`, "
        f"sha256 `{cert.get('design_sha256', '')[:12]}`): {about.get('rationale', '').rstrip('.')}.",
        "",
        f"Controller {gains_text(g, 'controller')}; observer {gains_text(g, 'observer')}; "
        f"uncertainty rate c = {fmt(u['c'])}, actuator effectiveness ρ in [{fmt(u['rho_min'])}, {fmt(u['rho_max'])}]; "
        f"switching ε0 = {fmt(s['eps0'], 'eps')}, a = {fmt(s['a'])}, μ = {fmt(s['mu'])}. {_link('certificate')}",
    ]  # fmt: skip


def _certificate_table(cert: dict[str, Any]) -> list[str]:
    v = cert["verdicts"]
    sm = cert["sampled"]
    lmi = cert["lmi"]
    win = window_text(cert)
    op = cert.get("operating_eps")
    seq = cert["switching"]["eps_sequence"]
    rows = [
        "| check | ε | verdict | the ε is |",
        "|---|---|---|---|",
        f"| Lemma 1 (eq. 5) | {fmt(cert['eps_star'], 'eps')} | {v['lemma1']} | ε*: every ε below it is certified "
        f"(worst case ρ = {fmt(cert['worst_rho'])}, c' = {fmt(cert['worst_c'])}) |",
        f"| the LMI (S-procedure) | {fmt(lmi['eps_star'], 'eps')} | {v['lmi']} | ε*_LMI: the first ε of its scan "
        "without verified evidence |",
        f"| the linear loop | {fmt(cert['linear_check']['eps_max_stable'], 'eps')} | "
        f"{'stable' if cert['linear_check']['stable'] else 'unstable'} | the largest stable ε (no proof passes it) |",
        f"| the sampled loop | {fmt(sm['eps_min'], 'eps')} | – | ε_min: unstable below it at "
        f"{fmt(sm['sample_rate'], 'rate')} Hz, delay {sm['delay']} |",
    ]  # fmt: skip
    where = (f"operating ε = {fmt(op, 'eps')}." if op is not None else
             f"the switching law steps ε0 = {fmt(seq[0], 'eps')} down by a = {fmt(cert['switching']['a'])}.")
    from .premises import rests_on

    lines = [f"**Verdict: {cert.get('verdict_text', cert['verdict'])}**, decided by "
             f"{proof_name(cert.get('certified_by'))}. Certified ε window {win}; {where} {_link('certificate')}", "",
             *rows, "", f"What it rests on: {rests_on(cert)}"]  # fmt: skip
    if cert["verdict"] != "certified":
        lines += ["", "Not certified: " + "; ".join(cert.get("reasons", [])[:3]) + "."]
    return lines


def _requirement_lines(check: Any) -> list[str]:
    if check is None:
        return []

    def value(x: Any) -> str:
        if x is None:
            return "failed"
        return fmt_list(x, "ratio") if isinstance(x, list) else fmt(x, "ratio")

    rows = [f"**Requirements** `{check.requirements}`: {check.runs} runs drawn with seed {check.seed}; "
            f"{fmt_percent(check.fraction)} of them meet every requirement (required "
            f"{fmt_percent(check.pass_fraction)}): **{'pass' if check.passed else 'fail'}**. {_link('compare')}",
            "", "| requirement | unit | bound | worst value | worst margin | runs meeting it |",
            "|---|---|---|---|---|---|"]  # fmt: skip
    for r in check.table:
        rows.append(f"| {r['requirement']} | {UNITS.get(r['requirement'], '')} | {value(r['bound'])} | "
                    f"{value(r['worst_value'])} | {fmt(r['worst_margin'], 'margin')} | {fmt_percent(r['fraction'])} |")
    return rows


def _claims_lines(claims: list[Any] | None) -> list[str]:
    if not claims:
        return []
    rows = [f"**The paper's claims** (section 4), measured on its experiment with this design. {_link('claims')}", "",
            "| claim | verdict |", "|---|---|"]  # fmt: skip
    rows += [f"| {c.claim} | {c.verdict} |" for c in claims]
    return rows


def _findings(cert: dict[str, Any], audit: dict[str, Any] | None, adaptive: Any) -> list[str]:
    out = ["**Findings that count**", ""]
    if audit is not None:
        by_form: dict[str, list[dict[str, Any]]] = {}
        for f in audit["findings"]:
            by_form.setdefault(f["form"], []).append(f)
        paper = by_form.get("paper", [])
        if paper:
            out.append("- The corrected printed model `paper` (the controller's model) is not a Lagrangian model: "
                       + "; ".join(f"{f['kind']} (`{f['id']}`, {fmt(f['effect'], 'ratio')} {f['unit']})" for f in paper)
                       + f". {_link('audit')}")  # fmt: skip
        printed = sorted(by_form.get("printed", []), key=lambda f: -(f["effect"] or 0.0))
        if printed:
            top = printed[0]
            out.append(f"- The paper read literally (`printed`): wrong constants, angles and misplaced terms; the "
                       f"largest, {top['entry']} (`{top['id']}`), is off by {fmt(top['effect'], 'ratio')} "
                       f"{top['unit']}. {_link('audit')}")  # fmt: skip
        consts = sorted(by_form.get("constants", []), key=lambda f: -(f["effect"] or 0.0))
        if consts:
            out.append("- Tables 1-2: " + "; ".join(f"{f['entry']} {f['kind']} ({fmt(f['effect'], 'constant')} "
                                                    f"{f['unit']})" for f in consts[:3])
                       + f"; the full list in the appendix. {_link('appendix')}")  # fmt: skip
    if adaptive is not None:
        m = adaptive.metrics
        faults = m.get("faults") or []
        if faults:
            f0 = faults[0]
            dz = (cert["design"].get("controller") or {}).get("dead_zone")
            zone = (f"the design's dead zone ({fmt(dz, 'angle')} rad)" if dz is not None else
                    f"the paper's dead zone (constant 2Mς = {fmt(cert['switching']['dead_zone_constant'], 'ratio')})")
            out.append(f"- The dead zone: with {zone} the supervisor makes "
                       f"{f0['switches_after']} switch(es) after the fault at t = {fmt(m['first_fault'], 'time')} s; "
                       f"max ‖x₁‖ after it {fmt(f0['max_x1_after'], 'angle')} rad, {fmt(m['max_x1_last_5s'], 'angle')} "
                       f"rad over the last 5 s. {_link('experiment')}")  # fmt: skip
    if cert["verdict"] != "certified":
        out.append(f"- **Not certified**: {cert.get('reasons', ['no reason recorded'])[0]}. {_link('certificate')}")
    prem = adaptive.metrics.get("premises") if adaptive is not None else None
    if prem is not None and not prem["holds"]:
        out.append(f"- **Assumption 1 fails on the paper's run**: the certificate's {prem['kind']} premises (c = "
                   f"{fmt(prem['c'], digits=3)}, v = {fmt(prem['v'], digits=3)}) are violated on "
                   f"{fmt(100 * prem['violated_fraction'], digits=3)} % of its samples (‖δ‖ up to "
                   f"{fmt(prem['max_delta']['start'], digits=4)} rad/s² while the observer peaks, "
                   f"{fmt(prem['max_delta']['after_fault'], digits=4)} after the fault); covering it needs v ≥ "
                   f"{fmt(prem['needed']['v_at_c'], digits=4)}. The verdict says nothing about that run. "
                   f"{_link('experiment')}")  # fmt: skip
    st = cert["sampled"].get("stable_at_operating")
    if st is False:
        out.append(f"- The sampled loop is unstable at the operating ε. {_link('device')}")
    lemma, lmi = cert["verdicts"]["lemma1"], cert["verdicts"]["lmi"]
    if lemma != lmi:
        out.append(f"- The proofs disagree: Lemma 1 says {lemma}, the LMI {lmi}; ε* by the LMI is "
                   f"{fmt(cert['lmi']['eps_star'], 'eps')} against {fmt(cert['eps_star'], 'eps')} by Lemma 1. "
                   f"{_link('certificate')}")  # fmt: skip
    return out


def summary_markdown(cert: dict[str, Any], *, check: Any = None, claims: list[Any] | None = None,
                     audit: dict[str, Any] | None = None, adaptive: Any = None,
                     laws: str | None = None) -> str:  # fmt: skip
    """The summary as Markdown (its tables become fitted LaTeX tables in the PDF).

    Parameters
    ----------
    cert : dict
        The certificate (``certificate.json``, or ``Certificate.to_dict()``).
    check : CheckResult, optional
        The requirement check of the design.
    claims : list of Claim, optional
        The paper's claims measured with the design.
    audit : dict, optional
        The audit (``audit.json``).
    adaptive : SimulationResult, optional
        The paper's experiment with adaptation (its metrics give the dead-zone finding).
    laws : str, optional
        The sentence on the paper's law against the baselines (:func:`.laws.verdict_sentence`).
    """
    parts = [_design_lines(cert), _certificate_table(cert), _requirement_lines(check), _claims_lines(claims),
             [f"{laws} {_link('laws')}"] if laws else [], _findings(cert, audit, adaptive)]  # fmt: skip
    return "\n\n".join("\n".join(p) for p in parts if p) + "\n"


def show_summary(markdown: str) -> None:
    """Show the summary under an unnumbered heading (in the PDF: right after the title page)."""
    from IPython.display import display

    from .typeset import display_markdown

    display({"text/markdown": "# Summary", "text/plain": "Summary",
             "text/latex": "\\section*{Summary}\\addcontentsline{toc}{section}{Summary}\n"}, raw=True)  # fmt: skip
    display_markdown(markdown)


def show_contents() -> None:
    """The table of contents, after the summary (PDF only)."""
    from IPython.display import display

    display({"text/plain": "", "text/latex": "\\clearpage\n\\tableofcontents\n\\clearpage\n"}, raw=True)


def show_appendix_start() -> None:
    """From here on the sections are the appendix (A, B, ...; PDF only)."""
    from IPython.display import display

    display({"text/plain": "", "text/latex": "\\clearpage\n\\appendix\n"}, raw=True)


def read_json(path: str | Path | None) -> dict[str, Any] | None:
    """A JSON file written by ``make report`` (None when absent)."""
    from ..io import read_input_json

    if path is None or not Path(path).exists():
        return None
    return read_input_json(path)
