"""Checking a design against its requirements (``exo-design check``): one run's values, the campaign, the verdict.

:func:`requirement_values` gives each requirement's value, bound and margin on one run (the requirements are those
of :mod:`exo_design.requirements`, which reads the file); :func:`evaluate_run` simulates one run of the conditions'
campaign, :func:`check_design` all of them, in parallel, and :func:`check_text` the table the terminal shows. The
same functions drive the tuning (:mod:`exo_design.tune`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .design.spec import Design
from .errors import ConfigError, ExoDesignError
from .patient.population import patient_strata
from .requirements import _MARGIN_CAP, FAILED_MARGIN, Requirement, Requirements
from .sim.laws import NO_CERTIFICATE

__all__ = ["requirement_values", "evaluate_run", "check_design", "check_text", "preflight", "CheckResult",
           "with_premises", "envelope_note", "guaranteed_value", "summarise"]


def _window(r: Any, req: Requirement) -> np.ndarray:
    """The samples from ``settle`` on, outside the ``recovery`` seconds after each fault."""
    sel = r.t >= req.settle
    for tf in r.fault_times:
        sel &= ~((r.t >= tf) & (r.t < tf + req.recovery))
    return sel


def requirement_values(r: Any, reqs: Iterable[Requirement]) -> dict[str, dict[str, Any]]:
    """Every requirement's value, bound and margin on one run (see the module docstring).

    Parameters
    ----------
    r : SimulationResult
    reqs : Requirement
    """
    from .sim.results import certified_by

    out: dict[str, dict[str, Any]] = {}
    for req in reqs:
        if req.kind == "torque":
            peak = np.abs(r.tau).max(axis=0)
            rel = (np.array(req.bound) - peak) / np.array(req.bound)
            out["torque"] = {"value": [float(x) for x in peak], "bound": list(req.bound), "margin": float(rel.min()),
                             "worst_joint": int(np.argmin(rel)) + 1, "utilisation": float((peak / req.bound).max())}
        elif req.kind in ("tracking", "observer"):
            if req.kind == "tracking":
                norm = np.linalg.norm(r.x1, axis=1)
            else:
                norm = np.linalg.norm(np.concatenate([r.x1, r.x2], axis=1) - r.x_hat, axis=1)
            sel = _window(r, req)
            value = float(norm[sel].max()) if sel.any() else 0.0
            b = req.bound[0]
            out[req.kind] = {"value": value, "bound": b, "margin": (b - value) / b}
        elif req.kind == "certified":
            e = float(r.eps[-1])
            lo, hi = r.eps_min_sampled, r.eps_star_lmi
            inside = min(math.log10(e / lo) if lo > 0 else math.inf, math.log10(hi / e) if hi > 0 else -math.inf)
            has = "lmi" in certified_by(r)
            prem = r.metrics.get("premises") or {}
            grounded = prem.get("kind") == "derived" and bool(prem.get("holds"))
            margin = min(inside, _MARGIN_CAP) if has and grounded else min(inside, 0.0) - 1.0
            margin = max(margin, FAILED_MARGIN)  # no evidence at all (eps*_LMI = 0): the floor, never -inf
            out["certified"] = {"value": e, "bound": [lo, hi], "margin": float(margin), "evidence": has,
                                "premises": prem.get("kind"), "premises_hold": bool(prem.get("holds")),
                                "no_certificate": r.certified_by == NO_CERTIFICATE}  # fmt: skip
    return out


def with_premises(req: Requirements, design: Design) -> Design:
    """``design`` with the premises ``[requirements.guaranteed]`` names (derived for the conditions), or as it is
    without that requirement. Premises change what is proven, never what runs."""
    g = req.requirement("guaranteed")
    if g is None:
        return design
    from .design.premises import parse_premises

    kind, region, pset = parse_premises({"kind": "derived", "conditions": g.premises}, source=req.source,
                                        n=design.joints, rho=(design.rho_min, design.rho_max))  # fmt: skip
    return dataclasses.replace(design, premises_kind=kind, region=region, plant_set=pset)


def preflight(req: Requirements, design: Design) -> Design:
    """Check, in the client and before any run is sent out, everything a run of ``design`` under the conditions
    reads: the premises ``[requirements.guaranteed]`` names (derived for the design's joints), the design against
    the conditions' arm (:func:`~exo_design.sim.scenario.check_design_arm`), and the first run's variation of the
    scenario. Returns ``design`` with those premises (:func:`with_premises`).

    Raises
    ------
    ConfigError
        (exit code 2) For any of them, naming the file and the field, as a run in this process would.
    """
    from .campaign import _variant, draw
    from .sim.scenario import with_design

    d = with_premises(req, design)
    camp = req.conditions
    with_design(_variant(camp, draw(camp, 0)), d)
    return d


def envelope_note(req: Requirements, design: Design) -> str | None:
    """One warning line when the conditions' scenario (with their settings, before the runs' variations) leaves the
    envelope of ``design``'s derived premises, or when the variations reach outside it (the initial offsets, the
    faults' rho and the constants' box); None otherwise."""
    from .sim.envelope import envelope_breaches
    from .sim.scenario import load_scenario

    if design.premises_kind != "derived" or design.region is None:
        return None
    camp = req.conditions
    sc = load_scenario(camp.scenario, camp.scenario_set)
    found = envelope_breaches(sc, design)
    reg, ps = design.region, design.plant_set
    offset = camp.initial_q
    if camp.patient is not None and sc.patient is None:
        lo, hi = camp.patient.body_mass
        found.append(f"wearers drawn ({lo:g}-{hi:g} kg): the premises' plant set holds the arm's constants, no wearer")
    if camp.interaction is not None and sc.interactions:
        from .sim.envelope import interaction_peak

        peak = interaction_peak(sc.interactions, reg, max(camp.interaction))
        if peak > ps.interaction * (1 + 1e-9) + 1e-12:
            found.append(f"the wearer's torques drawn up to {peak:.3g} N m > the premises' interaction "
                         f"{ps.interaction:g} N m")  # fmt: skip
    if offset and sc.reference.start == "measured":
        offset = 0.0  # the offsets move the reference's start (measured), not x1(0): the scenario's check has it
    if offset:
        norm = float(offset) * math.sqrt(design.joints)
        if norm > reg.initial_x1 * (1 + 1e-9) + 1e-12:
            found.append(f"initial offsets up to {offset:g} rad per joint ({norm:.3g} in norm) > {reg.initial_x1:g}")
        box = reg.initial_x1_joint
        if box is not None and float(offset) > min(box) * (1 + 1e-9) + 1e-12:
            found.append(f"initial offsets up to {offset:g} rad per joint > the initial set's {min(box):g} per joint")
    rho = camp.rho
    if rho and (min(rho) < ps.rho_min - 1e-12 or max(rho) > ps.rho_max + 1e-12):
        found.append(f"fault rho in [{min(rho):g}, {max(rho):g}] outside [{ps.rho_min:g}, {ps.rho_max:g}]")
    if camp.vary_plant and ps.tolerance < 1.0:
        found.append(f"plants drawn over the Table 1-2 box, the premises' box is {ps.tolerance:g} x it")
    if camp.friction and max(camp.friction) > ps.friction + 1e-12:
        found.append(f"friction up to {max(camp.friction):g} N m > {ps.friction:g} N m")
    if not found:
        return None
    more = f" (+{len(found) - 3} more)" if len(found) > 3 else ""
    return (f"warning: the conditions of {req.name} leave the envelope design {design.name} is certified for: "
            f"{'; '.join(found[:3])}{more}")


def guaranteed_value(req: Requirement, design: Design) -> dict[str, Any]:
    """The ``guaranteed`` requirement of a design (the module docstring): value x1_bound (rad), its margin, and why.

    The margin is (bound - x1_bound) / bound when the certificate is certified for the plant set, else at most -1
    (how far the bound is, when there is one, still shows)."""
    from .design.certificate import certify_cached

    if design.law is not None:  # a baseline law's design: nothing of it is certified
        return {"value": None, "bound": req.bound[0], "margin": FAILED_MARGIN, "premises": req.premises,
                "certified_for_plant_set": False, "ratio": None,
                "reason": f"law {design.law.name!r} has no certificate (the certificates prove the paper's law)"}
    cert = certify_cached(design)
    g = cert["guarantee"] or {}
    x1 = g.get("x1_bound")
    b = req.bound[0]
    for_set = cert["premises"]["kind"] == "derived" and cert.verdict == "certified" and g.get("invariant") is True
    rel = (b - x1) / b if x1 is not None else FAILED_MARGIN
    margin = min(rel, _MARGIN_CAP) if for_set else min(rel, 0.0) - 1.0
    why = (cert["verdict_text"] if for_set else
           next((r for r in reversed(cert.reasons) if "not certified" in r or "outside" in r or "not verified" in r),
                cert["verdict_text"]))  # fmt: skip
    return {"value": x1, "bound": b, "margin": float(max(margin, FAILED_MARGIN)), "premises": req.premises,
            "certified_for_plant_set": for_set, "ratio": g.get("ratio"), "reason": why}  # fmt: skip


def _failed(reqs: Iterable[Requirement], reason: str) -> dict[str, dict[str, Any]]:
    return {q.kind: {"value": None, "bound": list(q.bound) if len(q.bound) != 1 else q.bound[0],
                     "margin": FAILED_MARGIN, "failed": reason} for q in reqs}  # fmt: skip


def evaluate_run(req: Requirements, design: Design, i: int, *, seed: int | None = None, compile_c: bool = False,
                 margin: float = 0.0) -> dict[str, Any]:  # fmt: skip
    """Run ``i`` of the conditions (drawn with ``seed``, default the conditions') with ``design``: a JSON row of
    its inputs and of every requirement's value and margin (a failed run meets none); ``meets`` when every
    margin is at least ``margin``."""
    from .campaign import _variant, draw
    from .sim import simulate

    camp = req.conditions if seed is None else dataclasses.replace(req.conditions, seed=seed)
    design = with_premises(req, design)
    inputs = draw(camp, i)
    row: dict[str, Any] = {"run": i, "seed": [camp.seed, i], "inputs": inputs}
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            result = simulate(scenario=_variant(camp, inputs), design=design, parametric_plant=True,
                              compile_c=compile_c)  # fmt: skip
    except ExoDesignError as exc:
        row.update(status="failed", reason=f"{type(exc).__name__}: {exc}", values=_failed(req.requirements, str(exc)))
        return row
    except Exception as exc:  # recorded, never a worker's traceback
        row.update(status="failed", reason=f"internal error: {type(exc).__name__}: {exc}",
                   values=_failed(req.requirements, "internal error"))  # fmt: skip
        return row
    values = requirement_values(result, req.requirements)
    rom = result.metrics.get("range_of_motion")
    if rom:  # a run with a wearer: it must stay inside the wearer's ranges of motion (margin in rad)
        values["range_of_motion"] = {"value": rom["margin"], "bound": 0.0, "margin": rom["margin"],
                                     "worst_joint": rom["joint"]}  # fmt: skip
    g = req.requirement("guaranteed")
    if g is not None:
        values["guaranteed"] = guaranteed_value(g, design)
    row.update(status="ok", values=json.loads(json.dumps(values)), final_eps=float(result.eps[-1]),
               n_switches=len(result.switches),
               premises=json.loads(json.dumps(result.metrics.get("premises"))))  # fmt: skip
    row["meets"] = all(v["margin"] >= margin for v in values.values())
    return row


@dataclass(frozen=True)
class CheckResult:
    """The outcome of :func:`check_design`: every run's row, and per requirement the worst value and margin and
    the fraction of runs meeting it; ``fraction`` of the runs meet every requirement."""

    requirements: str
    design: str
    runs: int
    seed: int
    rows: tuple[dict[str, Any], ...]
    table: tuple[dict[str, Any], ...]
    fraction: float
    pass_fraction: float
    design_sha256: str = ""  # the design's canonical content (Design.canonical_sha256)

    @property
    def passed(self) -> bool:
        return self.fraction >= self.pass_fraction - 1e-12

    def to_dict(self) -> dict[str, Any]:
        return {"exo_design_check": 1, "requirements": self.requirements, "design": self.design, "runs": self.runs,
                "seed": self.seed, "fraction": self.fraction, "pass_fraction": self.pass_fraction,
                "passed": self.passed, "design_sha256": self.design_sha256, "table": list(self.table),
                "strata": patient_strata(self.rows), "rows": list(self.rows)}  # fmt: skip

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], *, source: str = "check JSON") -> CheckResult:
        """A check read back from :meth:`to_dict` (``exo-design check --json``); a malformed one exits 2."""
        try:
            if d.get("exo_design_check") != 1:
                raise KeyError("exo_design_check")
            out = cls(requirements=str(d["requirements"]), design=str(d["design"]), runs=int(d["runs"]),
                      seed=int(d["seed"]), rows=tuple(d["rows"]), table=tuple(d["table"]),
                      fraction=float(d["fraction"]), pass_fraction=float(d["pass_fraction"]),
                      design_sha256=str(d.get("design_sha256", "")))  # fmt: skip
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ConfigError(f"expected a check written by exo-design check --json ({exc})", file=source) from None
        return out


def summarise(req: Requirements, rows: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], float]:
    """Per requirement: the worst value and margin over the rows, and the fraction meeting it; the fraction of
    rows meeting every requirement."""
    table = []
    for q in req.requirements:
        margins = np.array([r["values"][q.kind]["margin"] for r in rows])
        worst = int(np.argmin(margins))
        v = rows[worst]["values"][q.kind]
        table.append({"requirement": q.kind, "bound": v["bound"], "worst_value": v["value"],
                      "worst_margin": float(margins[worst]), "worst_run": rows[worst]["run"],
                      "fraction": float((margins >= 0).mean())})  # fmt: skip
    rom = [r for r in rows if "range_of_motion" in r["values"]]
    if rom:  # runs with a wearer: the wearer's ranges of motion (margin in rad)
        margins = np.array([r["values"]["range_of_motion"]["margin"] for r in rom])
        worst = int(np.argmin(margins))
        table.append({"requirement": "range_of_motion", "bound": 0.0, "worst_value": float(margins[worst]),
                      "worst_margin": float(margins[worst]), "worst_run": rom[worst]["run"],
                      "fraction": float((margins >= 0).sum() / len(rows))})  # fmt: skip
    every = np.array([all(r["values"][q.kind]["margin"] >= 0 for q in req.requirements)
                      and r["values"].get("range_of_motion", {"margin": 0.0})["margin"] >= 0 for r in rows])
    return table, float(every.mean()) if rows else 0.0


def check_design(req: Requirements, design: Design, *, runs: int | None = None, seed: int | None = None,
                 scheduler: str | None = None, workers: int | None = None, client: Any = None,
                 progress: Callable[[int, int], None] | None = None) -> CheckResult:  # fmt: skip
    """Evaluate ``design`` on ``runs`` runs of the conditions drawn with ``seed`` (defaults: the conditions'),
    on Dask (``client``, or a cluster of ``workers`` or at ``scheduler``; ``workers`` = 0, or none given for fewer
    than :data:`~exo_design.campaign.LOCAL_RUNS` runs: in this process)."""
    import contextlib

    from . import signals
    from .campaign import check_run_options, dask_client, resolve_workers

    n = req.conditions.runs if runs is None else runs
    s = req.conditions.seed if seed is None else seed
    check_run_options(workers=workers, scheduler=scheduler)
    if client is None:
        workers = resolve_workers(n, workers=workers, scheduler=scheduler)
    preflight(req, design)  # a bad input is found here, before any run is sent out
    rows: list[dict[str, Any]] = []
    if client is None and workers == 0 and scheduler is None:
        for i in range(n):
            rows.append(evaluate_run(req, design, i, seed=s, compile_c=True))  # one design: its step compiled once
            signals.raise_if_pending()
            if progress:
                progress(len(rows), n)
    else:
        from dask.distributed import as_completed

        ctx = contextlib.nullcontext(client) if client is not None else dask_client(scheduler=scheduler,
                                                                                      workers=workers)  # fmt: skip
        with ctx as cl:
            futs = cl.map(evaluate_run, [req] * n, [design] * n, list(range(n)), seed=s, compile_c=True, pure=False)
            index = {f.key: i for i, f in enumerate(futs)}
            for fut in as_completed(futs):
                try:
                    rows.append(fut.result())
                except ExoDesignError:
                    raise  # a bad input or a failed computation found on a worker: as in this process (exit 2, 3)
                except Exception as exc:  # a lost worker: the run is recorded as failed
                    i = index[fut.key]
                    rows.append({"run": i, "seed": [s, i], "status": "failed", "meets": False,
                                 "reason": f"the worker running it was lost ({type(exc).__name__})",
                                 "values": _failed(req.requirements, "worker lost")})  # fmt: skip
                signals.raise_if_pending()
                if progress:
                    progress(len(rows), n)
    rows.sort(key=lambda r: r["run"])
    table, frac = summarise(req, rows)
    return CheckResult(requirements=req.name, design=design.name, runs=n, seed=s, rows=tuple(rows),
                       table=tuple(table), fraction=frac, pass_fraction=req.pass_fraction,
                       design_sha256=design.canonical_sha256())  # fmt: skip


def check_text(res: CheckResult) -> str:
    """The pass/fail table of a check, as the terminal shows it."""

    def fmt(x: Any) -> str:
        if x is None:
            return "failed"
        if isinstance(x, list):
            return "[" + ", ".join(f"{v:.3g}" for v in x) + "]"
        return f"{x:.4g}"

    lines = [f"{res.design} on {res.requirements}: {res.runs} runs (seed {res.seed})",
             f"{'requirement':12s} {'bound':>36s} {'worst value':>36s} {'margin':>8s} {'runs meeting':>12s}"]
    for row in res.table:
        lines.append(f"{row['requirement']:12s} {fmt(row['bound']):>36s} {fmt(row['worst_value']):>36s} "
                     f"{row['worst_margin']:>8.3f} {100 * row['fraction']:>11.1f}%")  # fmt: skip
    g = next((r["values"]["guaranteed"] for r in res.rows if "reason" in r["values"].get("guaranteed", {})), None)
    if g is not None:  # a property of the design: one line says why it is met or not
        bound = "none" if g["value"] is None else f"{g['value']:.4g} rad"
        lines.append(f"guaranteed: the certificate with premises derived for the conditions '{g['premises']}' "
                     f"guarantees {bound}: {g['reason']}")  # fmt: skip
    cert = [r["values"]["certified"] for r in res.rows if r.get("status") == "ok" and "certified" in r["values"]]
    missed = [c for c in cert if c["margin"] < 0]
    if missed:  # why the proof-requirement is missed, in one line
        nocert = sum(bool(c.get("no_certificate")) for c in missed)
        assumed = sum(c.get("premises") != "derived" and not c.get("no_certificate") for c in missed)
        unheld = sum(c.get("premises") == "derived" and not c.get("premises_hold") for c in missed)
        why = []
        if nocert:
            why.append(f"{nocert} of a law without a run certificate (the certified eps window is the paper's law's; "
                       "exo-design certify gives this law's own claims)")
        if assumed:
            why.append(f"{assumed} on premises assumed (typed into the design), which no run's eps can rest on")
        if unheld:
            why.append(f"{unheld} whose derived premises do not hold on the run (the run leaves the plant set or "
                       "the region)")  # fmt: skip
        rest = len(missed) - nocert - assumed - unheld
        if rest:
            why.append(f"{rest} ending at an eps outside the certified window or without LMI evidence")
        lines.append(f"certified: missed on {len(missed)} of {len(cert)} runs: {'; '.join(why)}")
    strata = patient_strata(res.rows)
    if strata:  # the runs drew wearers: the pass fraction per stratum (every requirement, and the simulated ones)
        lines.append("per patient stratum (sex, body mass; every requirement / the simulated ones): " + "; ".join(
            f"{s['stratum']}: {100 * s['fraction']:.0f} % / {100 * s['simulated']:.0f} % of {s['runs']}"
            for s in strata))  # fmt: skip
    verdict = "pass" if res.passed else "fail"
    lines.append(f"{100 * res.fraction:.1f} % of the runs meet every requirement (required: "
                 f"{100 * res.pass_fraction:.1f} %): {verdict}")  # fmt: skip
    return "\n".join(lines) + "\n"
