"""A design beside its baseline: the certificates, the requirement checks and the runs of both.

``make report DESIGN=a.toml BASELINE=paper`` reviews ``a.toml`` against ``paper`` (the default
baseline). When the design under review is the baseline itself (the default report), the design
reviewed beside it is the shipped tuned design, and the section says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..fmt import fmt, fmt_percent

__all__ = ["Pair", "compared_pair", "labels", "bound_of", "check_for", "certificate_side_by_side", "worst_run",
           "runs_of", "check_side_by_side", "gains_text", "window_text", "proof_name",
           "ALTERNATIVE"]  # fmt: skip

#: The design reviewed beside the baseline when the report's design is the baseline itself.
ALTERNATIVE = "clinical-tuned"


@dataclass(frozen=True)
class Pair:
    """The two designs of the comparison: ``reviewed`` beside ``baseline`` (names or paths)."""

    reviewed: str
    baseline: str
    note: str


def _same(a: str, b: str) -> bool:
    from ..design.spec import load_design

    return a == b or load_design(a).canonical_sha256() == load_design(b).canonical_sha256()


def compared_pair(design: str, baseline: str = "paper", alternative: str = ALTERNATIVE) -> Pair:
    """The design under review beside ``baseline``; the shipped ``alternative`` when the two are one design."""
    if _same(design, baseline):
        return Pair(alternative, baseline, f"The design under review is the baseline `{Path(baseline).stem}` itself; "
                                           f"the shipped `{alternative}` is reviewed beside it.")  # fmt: skip
    return Pair(design, baseline, f"`{Path(design).stem}` under review, beside the baseline `{Path(baseline).stem}`.")


def labels(pair: Pair) -> tuple[str, str]:
    """Column labels of the two designs: their file stems, told apart when they coincide."""
    a, b = Path(pair.reviewed).stem, Path(pair.baseline).stem
    return (a, f"{b} (baseline)") if a == b else (a, b)


def bound_of(req: Any, kind: str) -> Any:
    """The bound of the requirement ``kind`` of ``req`` (None when it has none)."""
    for q in req.requirements:
        if q.kind == kind:
            b = q.bound
            return None if not b else (b[0] if len(b) == 1 else list(b))
    return None


def check_for(req: Any, design: str, *, runs: int, seed: int, check_dir: str | Path | None = None,
              workers: int | None = None) -> Any:  # fmt: skip
    """The check of ``design`` on ``req`` (``runs`` runs drawn with ``seed``).

    Read from ``check_dir/<design>.json`` (as ``make report`` writes it with ``exo-design check --json``)
    when that file holds this very check (requirements, the design's content, runs and seed); computed
    otherwise.
    """
    from ..check import CheckResult, check_design
    from ..design.spec import load_design

    des = load_design(design)
    if check_dir is not None:
        path = Path(check_dir) / f"{Path(design).stem}.json"
        if path.exists():
            from ..io import read_input_json

            res = CheckResult.from_dict(read_input_json(path, what="check result JSON"), source=str(path))
            if (res.requirements, res.design, res.design_sha256, res.runs, res.seed) == (
                    req.name, des.name, des.canonical_sha256(), runs, seed):
                return res
    return check_design(req, des, runs=runs, seed=seed, workers=workers)


def gains_text(gains: dict[str, Any], which: str) -> str:
    """The controller's or observer's gains of a design (its ``to_dict()['gains']``): poles, or k1, k2 / l1, l2."""
    names = ("k1", "k2") if which == "controller" else ("l1", "l2")
    if f"{which}_poles" not in gains:
        return f"{names[0]}, {names[1]} = {fmt(gains[names[0]], 'ratio')}, {fmt(gains[names[1]], 'ratio')}"
    return "poles " + ", ".join(fmt(p, "ratio") if not isinstance(p, list) else
                                f"{fmt(p[0], 'ratio')} ± {fmt(abs(p[1]), 'ratio')}i" for p in gains[f"{which}_poles"])


def proof_name(name: str | None) -> str:
    """A proof's name in prose: "the LMI", "Lemma 1" (a certificate's ``certified_by``)."""
    return {"lmi": "the LMI", "lemma1": "Lemma 1"}.get(name or "", "neither proof")


def window_text(cert: dict[str, Any]) -> str:
    """The certified eps window of a certificate and the proof bounding it: "(0.006661, 1.575) by the LMI"."""
    w = cert["sampled"].get("window")
    if not w:
        return "empty"
    return f"({fmt(w[0], 'eps')}, {fmt(w[1], 'eps')}) by {proof_name(cert['sampled']['window_proof'])}"


def certificate_side_by_side(certs: dict[str, dict[str, Any]]) -> str:
    """The certificates (``certificate.json`` dicts, by label) side by side (Markdown)."""

    rows: list[tuple[str, Any]] = [
        ("controller", lambda c: gains_text(c["design"]["gains"], "controller")),
        ("observer", lambda c: gains_text(c["design"]["gains"], "observer")),
        ("c; ρ range", lambda c: "{}; [{}, {}]".format(*(fmt(c["design"]["uncertainty"][k])
                                                          for k in ("c", "rho_min", "rho_max")))),
        ("verdict", lambda c: c["verdict"]),
        ("decided by", lambda c: proof_name(c.get("certified_by"))),
        ("ε* by Lemma 1", lambda c: fmt(c["eps_star"], "eps")),
        ("ε* by the LMI", lambda c: fmt(c["lmi"]["eps_star"], "eps")),
        ("linear loop stable to ε", lambda c: fmt(c["linear_check"]["eps_max_stable"], "eps")),
        ("sampled ε_min", lambda c: f"{fmt(c['sampled']['eps_min'], 'eps')} "
                                    f"({fmt(c['sampled']['sample_rate'], 'rate')} Hz, delay {c['sampled']['delay']})"),
        ("certified ε window", window_text),
        ("ε0, a", lambda c: f"{fmt(c['switching']['eps0'], 'eps')}, {fmt(c['switching']['a'])}"),
        ("σ", lambda c: fmt(c["sigma"], "ratio")),
    ]  # fmt: skip
    labels = list(certs)
    out = ["| | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for name, get in rows:
        out.append(f"| {name} | " + " | ".join(str(get(certs[lb])) for lb in labels) + " |")
    return "\n".join(out) + "\n"


def check_side_by_side(results: dict[str, Any]) -> str:
    """Check results (:class:`~exo_design.check.CheckResult`, by label) side by side (Markdown):
    per requirement a row for each design, then the runs meeting every requirement."""
    labels = list(results)

    def value(x: Any) -> str:
        if x is None:
            return "failed"
        if isinstance(x, list):
            return "max " + fmt(max(x), "ratio") if len(x) == 5 else ", ".join(fmt(v, "ratio") for v in x)
        return fmt(x, "ratio")

    rows = ["| requirement | design | worst value | worst margin | runs meeting it |", "|---|---|---|---|---|"]
    first = results[labels[0]]
    for j, row in enumerate(first.table):
        for k, lb in enumerate(labels):
            r = results[lb].table[j]
            rows.append(f"| {row['requirement'] if k == 0 else ''} | {lb} | {value(r['worst_value'])} | "
                        f"{fmt(r['worst_margin'], 'margin')} | {fmt_percent(r['fraction'])} |")  # fmt: skip
    for k, lb in enumerate(labels):
        res = results[lb]
        rows.append(f"| {'every requirement' if k == 0 else ''} | {lb} | | | **{fmt_percent(res.fraction)}** "
                    f"({'pass' if res.passed else 'fail'}) |")  # fmt: skip
    return "\n".join(rows) + "\n"


def worst_run(check: Any, requirement: str = "tracking") -> int:
    """The run of ``check`` with the worst margin on ``requirement`` (its table's ``worst_run``)."""
    for row in check.table:
        if row["requirement"] == requirement:
            return int(row["worst_run"])
    return 0


def runs_of(req: Any, designs: dict[str, str], run: int, *, seed: int) -> dict[str, Any]:
    """Run ``run`` of the requirements' conditions (drawn with ``seed``) simulated with each design (by label)."""
    import dataclasses

    from ..campaign import _variant, draw
    from ..design.spec import load_design
    from ..sim import simulate

    camp = dataclasses.replace(req.conditions, seed=seed)
    scenario = _variant(camp, draw(camp, run))
    return {lb: simulate(scenario=scenario, design=load_design(d), parametric_plant=True, compile_c=False)
            for lb, d in designs.items()}  # fmt: skip
