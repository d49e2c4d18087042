"""Gain synthesis from requirements: ``exo-design tune`` (SciPy's differential evolution, candidates on Dask).

The search
----------
The decision variables of a requirements file (:mod:`exo_design.requirements`) span a box; SciPy's
``differential_evolution`` (strategy best1bin, Latin-hypercube start, seeded, no polishing: the
evaluations are simulations) searches it. The hard requirements are its constraints
(``NonlinearConstraint``: every requirement's worst margin over the search runs at least the search's
``margin``, room for the held-out runs), so that it
follows Deb's rules (a feasible candidate beats an infeasible one; among infeasible ones, the
smaller total violation wins) and minimises the objective among the feasible ones.

Why SciPy's differential evolution: it is a well-kept, derivative-free optimiser for a box of a
few real variables, it takes constraints, it is deterministic by seed, and it evaluates a whole
generation at once, which is what a cluster needs. SciPy evaluates the constraints of a
population outside its ``workers`` map (one candidate after another, in the driver), so the
population goes to the cluster through ``vectorized=True`` instead: the constraint function
receives the whole generation, sends every candidate not yet evaluated to Dask at once, and the
objective then reads the same evaluations back (each candidate is simulated once).

A candidate's evaluation (one Dask task): its certificate (Lemma 1, the LMI and the sampled-data
check, with ``eps_min`` as the operating eps; none for a baseline law's design), then the search
runs of the conditions, drawn with the search's seed (the same runs for every candidate: common
random numbers). It stops at the first run that misses a requirement: the candidate is then
infeasible whatever the other runs give, so early stopping cannot change a verdict (only the size
of its violation).

Resuming and determinism
------------------------
Every evaluation is written atomically to ``DIR/evals/<key>.json`` as it completes, keyed by the
SHA-256 of the tune's key and the candidate's values (rounded to 4 significant digits, as the
design file holds them). The search is deterministic by its seed, so a rerun (after a kill, or to
extend) replays the same generations, reads back what is on disk, and evaluates only the rest:
it ends at the same design. A folder that holds another tune's evaluations is refused (exit 2).

Outputs: ``DIR/design.toml`` (with a generated header), ``DIR/trials.nc`` (every candidate),
``DIR/summary.json``, and the plots ``convergence``, ``margins`` and ``front`` (PNG and PDF).
``tune`` ends by checking the tuned design and ``paper`` on a fresh campaign drawn with the
validation seed, which the search never used.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .check import CheckResult, check_design, evaluate_run, preflight
from .errors import ConfigError, ExoDesignError
from .io import atomic_write_json, atomic_write_text, atomic_write_with, check_output_dir, read_input_json
from .requirements import FAILED_MARGIN, Requirements, design_with

__all__ = ["tune", "evaluate_candidate", "TuneResult", "design_toml", "OPTIMISER"]

OPTIMISER = "scipy.optimize.differential_evolution (best1bin, latinhypercube, deferred updating, no polish)"
_SCHEMA = 1


def evaluate_candidate(req: Requirements, x: list[float]) -> dict[str, Any]:
    """One candidate (runs on a Dask worker): its certificate, then the search runs until the first miss.

    Returns a JSON record: the values, the design, per requirement the worst margin and value over the
    runs done, the objective (the worst-run value of the objective's requirement) and feasibility.
    """
    from .design.certificate import certify_cached

    t0 = time.perf_counter()
    design = design_with(req.base, req.variables, np.asarray(x))
    rec: dict[str, Any] = {"x": [float(v) for v in x], "design": design.to_dict()}
    try:
        if design.law is None:  # a baseline law has no certificate: its runs alone judge it
            cert = certify_cached(design)
            rec["certificate"] = {"verdict": cert["verdict"], "eps_star_lmi": cert.eps_star_lmi,
                                  "eps_min_sampled": cert["sampled"]["eps_min"]}  # fmt: skip
    except ExoDesignError as exc:
        rec.update(runs=0, margins={q.kind: FAILED_MARGIN for q in req.requirements}, values={},
                   objective=None, feasible=False, reason=f"certificate: {exc}", seconds=time.perf_counter() - t0)
        return rec
    rows = []
    for i in range(req.search.runs):
        row = evaluate_run(req, design, i, seed=req.search.seed, margin=req.search.margin)
        rows.append(row)
        if not row.get("meets", False):
            break  # infeasible whatever the other runs give
    margins, values = {}, {}
    for q in req.requirements:
        ms = [r["values"][q.kind]["margin"] for r in rows]
        j = int(np.argmin(ms))
        margins[q.kind] = float(ms[j])
        values[q.kind] = _scalar(rows[j]["values"][q.kind], q.kind)
    obj = [_scalar(r["values"][req.objective], req.objective) for r in rows]
    per_run = [{q.kind: _scalar(r["values"][q.kind], q.kind) for q in req.requirements} for r in rows]
    first = {q.kind: rows[0]["values"][q.kind]["margin"] for q in req.requirements}
    rec.update(runs=len(rows), margins=margins, values=values, per_run=per_run, first_run_margins=first,
               objective=None if any(v is None for v in obj) else float(max(obj)),
               feasible=len(rows) == req.search.runs and all(m >= req.search.margin for m in margins.values()),
               reason=next((r.get("reason", "") for r in rows if r["status"] != "ok"), ""),
               seconds=time.perf_counter() - t0)  # fmt: skip
    return rec


def _scalar(v: dict[str, Any], kind: str) -> float | None:
    """A requirement's value as one number: the torque's largest peak over its bound (utilisation)."""
    if v.get("value") is None:
        return None
    return float(v["utilisation"]) if kind == "torque" else float(v["value"])


@dataclass
class _Evaluations:
    """The candidates evaluated so far (memory and ``DIR/evals``), and the Dask client that evaluates the rest."""

    req: Requirements
    out: Path
    key: str
    client: Any
    progress: Callable[[int, int], None] | None
    budget: int
    order: list[str] = dataclasses.field(default_factory=list)
    records: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    generation: int = 0
    computed: int = 0

    def _key(self, x: np.ndarray) -> tuple[str, list[float]]:
        from .requirements import _round

        xr = [_round(float(v)) for v in x]
        return hashlib.sha256(json.dumps([self.key, xr]).encode()).hexdigest()[:32], xr

    def batch(self, X: np.ndarray) -> list[dict[str, Any]]:
        keys, todo = [], {}
        for x in X:
            k, xr = self._key(x)
            keys.append(k)
            if k in self.records or k in todo:
                continue
            p = self.out / "evals" / f"{k}.json"
            rec = _read(p)
            if rec is not None and rec.get("tune_key") == self.key:
                self._add(k, rec)
            else:
                todo[k] = xr
        if todo:
            self._compute(todo)
        return [self.records[k] for k in keys]

    def _add(self, k: str, rec: dict[str, Any]) -> None:
        rec.setdefault("generation", self.generation)
        self.records[k] = rec
        self.order.append(k)
        if self.progress:
            self.progress(len(self.order), self.budget)

    def _compute(self, todo: dict[str, list[float]]) -> None:
        from . import signals

        def done(k: str, rec: dict[str, Any]) -> None:
            rec.update(tune_key=self.key, generation=self.generation)
            atomic_write_json(self.out / "evals" / f"{k}.json", rec)
            self.computed += 1
            self._add(k, rec)

        if self.client is None:
            for k, xr in todo.items():
                done(k, evaluate_candidate(self.req, xr))
                signals.raise_if_pending()
            return
        from dask.distributed import as_completed

        futs = {self.client.submit(evaluate_candidate, self.req, xr, pure=False): k for k, xr in todo.items()}
        for fut in as_completed(list(futs)):
            try:
                rec = fut.result()
            except ExoDesignError:
                raise  # a bad input or a failed computation found on a worker: as in this process (exit 2, 3)
            except Exception as exc:  # a lost worker: the candidate is recorded as failed, never retried silently
                failed = {q.kind: FAILED_MARGIN for q in self.req.requirements}
                rec = {"x": todo[futs[fut]], "runs": 0, "margins": failed, "values": {}, "objective": None,
                       "feasible": False,
                       "reason": f"the worker evaluating it was lost ({type(exc).__name__})"}  # fmt: skip
            done(futs[fut], rec)
            signals.raise_if_pending()

    # the optimiser's view -------------------------------------------------------------------------------------
    def constraints(self, xt: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(xt.T) if xt.ndim == 2 else xt[None, :]
        recs = self.batch(X)
        m = np.array([[rec["margins"][q.kind] for q in self.req.requirements] for rec in recs])
        m = np.clip(m, FAILED_MARGIN, 1.0)
        return m.T if xt.ndim == 2 else m[0]

    def objective(self, xt: np.ndarray) -> np.ndarray | float:
        X = np.atleast_2d(xt.T) if xt.ndim == 2 else xt[None, :]
        recs = self.batch(X)
        f = np.array([rec["objective"] if rec["objective"] is not None else 1e6 for rec in recs], dtype=float)
        return f if xt.ndim == 2 else float(f[0])


def _read(p: Path) -> dict[str, Any] | None:
    try:
        rec = read_input_json(p, what="tune record")
    except ConfigError:
        return None
    return rec if isinstance(rec, dict) else None


@dataclass(frozen=True)
class TuneResult:
    """What a tune found: the design, its search record, the evaluations, the validation checks."""

    design: Any
    best: dict[str, Any]
    summary: dict[str, Any]
    trials: tuple[dict[str, Any], ...]
    validation: dict[str, CheckResult]
    paths: tuple[Path, ...]


def preflight_tune(req: Requirements) -> None:
    """Check, in the client before any candidate is certified or sent out, what every candidate's runs read: the
    base design and the candidate at the centre of the search box, against the requirements and the conditions
    (:func:`~exo_design.check.preflight`).

    Raises
    ------
    ConfigError
        (exit code 2) Naming the file and the field.
    """
    preflight(req, req.base)
    centre = [0.5 * (v.low + v.high) for v in req.variables]
    preflight(req, design_with(req.base, req.variables, np.asarray(centre)))


def tune_key(req: Requirements) -> str:
    """SHA-256 of what every evaluation depends on (the searched requirements' key, :func:`searched`, and the search
    runs and seed): a requirement the search leaves out changes no evaluation."""
    parts = [searched(req).key(), req.search.runs, req.search.seed, req.search.margin]
    return hashlib.sha256(json.dumps(parts).encode()).hexdigest()


def check_tune_folder(req: Requirements, out: str | Path) -> None:
    """Refuse a folder that holds another tune's evaluations (exit 2), before any work."""
    outp = Path(out)
    check_output_dir(outp, field="--out")
    meta = _read(outp / "tune.json")
    if (outp / "tune.json").exists() and (meta is None or meta.get("key") != tune_key(req)):
        raise ConfigError("holds the evaluations of another tune (other requirements, conditions or search runs): "
                          "give another --out, or remove the folder", file=str(outp), key="--out")  # fmt: skip


def tune(req: Requirements, out: str | Path, *, scheduler: str | None = None, workers: int | None = None,
         progress: Callable[[int, int], None] | None = None, validate: bool = True,
         figures: Callable[[dict[str, Any], list[dict[str, Any]], Path], list[Path]] | None = None,
         ) -> TuneResult:  # fmt: skip
    """Run (or resume) the search of ``req`` into ``out``; write the design, the trials, the summary and plots.

    Parameters
    ----------
    req : Requirements
    out : path
        The output folder.
    scheduler, workers : optional
        A Dask scheduler (tcp://host:port) or the size of the local cluster (default: the cores, or this
        process when the search and the validation come to fewer than
        :data:`~exo_design.campaign.LOCAL_RUNS` runs; 0: in this process, without Dask).
    progress : callable, optional
        progress(evaluations, budget) as candidates complete.
    validate : bool
        Check the tuned design and ``paper`` on the held-out validation campaign.
    figures : callable, optional
        figures(summary, trials, out) writes the tune's figures and returns their paths (the CLI
        passes :func:`exo_design.report.tune_plots.write_tune_figures`; this layer draws nothing).
    """
    from scipy.optimize import NonlinearConstraint, differential_evolution

    from .campaign import check_run_options, dask_client, resolve_workers

    outp = Path(out)
    check_run_options(workers=workers, scheduler=scheduler)
    check_tune_folder(req, outp)
    preflight_tune(req)
    full, req = req, searched(req)  # the search's constraints; the validation checks every requirement
    try:
        (outp / "evals").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the folder ({exc.strerror})", file=str(outp), key="--out") from None
    key = tune_key(req)
    atomic_write_json(outp / "tune.json", {"exo_design_tune": _SCHEMA, "key": key, "requirements": req.name,
                                           "requirements_text": req.text})  # fmt: skip
    n = len(req.variables)
    pop = req.search.popsize * n
    budget = pop * (req.search.maxiter + 1)
    t0 = time.perf_counter()
    runs = budget * req.search.runs + (2 * req.search.validation_runs if validate else 0)  # at most
    workers = resolve_workers(runs, workers=workers, scheduler=scheduler)
    use_dask = not (workers == 0 and scheduler is None)
    import contextlib

    ctx = dask_client(scheduler=scheduler, workers=workers) if use_dask else contextlib.nullcontext(None)
    with ctx as client:
        ev = _Evaluations(req=req, out=outp, key=key, client=client, progress=progress, budget=budget)
        history: list[dict[str, Any]] = []

        def callback(intermediate_result: Any) -> None:
            ev.generation += 1
            history.append(_best_so_far(ev, req))

        res = differential_evolution(
            ev.objective, [(v.low, v.high) for v in req.variables], strategy="best1bin",
            maxiter=req.search.maxiter, popsize=req.search.popsize, tol=0.0, atol=0.0, mutation=(0.5, 1.0),
            recombination=0.7, rng=req.search.seed, polish=False, init="latinhypercube", updating="deferred",
            vectorized=True, constraints=NonlinearConstraint(ev.constraints, req.search.margin, np.inf),
            callback=callback,
        )  # fmt: skip
        search_seconds = time.perf_counter() - t0
        trials = [dict(ev.records[k], index=i) for i, k in enumerate(ev.order)]
        best_key = ev._key(res.x)[0]
        best = ev.records[best_key]
        tuned = design_with(req.base, req.variables, np.array(best["x"]), name=f"{req.name}-tuned",
                            rationale=f"tuned by exo-design tune for the requirements {req.name!r}; see the header")
        validation: dict[str, CheckResult] = {}
        if validate:
            from .design.spec import load_design

            for label, d in (("tuned", tuned), ("paper", load_design("paper"))):
                validation[label] = check_design(full, d, runs=req.search.validation_runs,
                                                 seed=req.search.validation_seed, client=client,
                                                 workers=0 if client is None else None)  # fmt: skip
    summary = _summary(req, res, best, trials, history, validation, search_seconds, ev.computed, budget)
    text = design_toml(tuned, header=_header(req, summary))
    paths = [atomic_write_text(outp / "design.toml", text), atomic_write_json(outp / "summary.json", summary)]
    paths.append(_write_trials(req, trials, outp / "trials.nc"))
    if figures is not None:
        paths += figures(summary, trials, outp)
    return TuneResult(design=tuned, best=best, summary=summary, trials=tuple(trials), validation=validation,
                      paths=tuple(paths))  # fmt: skip


def _best_so_far(ev: _Evaluations, req: Requirements) -> dict[str, Any]:
    recs = [ev.records[k] for k in ev.order]
    feas = [r["objective"] for r in recs if r["feasible"] and r["objective"] is not None]
    viol = [sum(max(0.0, -max(m, FAILED_MARGIN)) for m in r["margins"].values()) for r in recs]
    return {"generation": ev.generation, "evaluations": len(recs), "best_feasible": min(feas) if feas else None,
            "feasible": len(feas), "least_violation": min(viol) if viol else None}  # fmt: skip


def _summary(req: Requirements, res: Any, best: dict[str, Any], trials: list[dict[str, Any]],
             history: list[dict[str, Any]], validation: dict[str, CheckResult], seconds: float, computed: int,
             budget: int) -> dict[str, Any]:  # fmt: skip
    others = [q.kind for q in req.requirements if q.kind != req.objective]
    # The best objective that can be met: on the first search run (every candidate has it: the same conditions
    # for all), the smallest value among the candidates that meet every other requirement there.
    near = [t for t in trials if t.get("per_run") and all(t["first_run_margins"][k] >= 0 for k in others)]
    best_bound = min((t["per_run"][0][req.objective] for t in near if t["per_run"][0][req.objective] is not None),
                     default=None)  # fmt: skip
    return {
        "exo_design_tune": _SCHEMA, "requirements": req.name, "requirements_sha256": req.sha256,
        "optimiser": OPTIMISER, "seed": req.search.seed, "popsize": req.search.popsize,
        "maxiter": req.search.maxiter, "population": req.search.popsize * len(req.variables),
        "budget": budget, "evaluations": len(trials), "evaluated_now": computed, "generations": len(history),
        "search_seconds": seconds, "evaluations_per_second": computed / seconds if seconds > 0 and computed else None,
        "candidate_seconds": sum(float(t.get("seconds", 0.0)) for t in trials),  # the evaluations' own time, on
        # the workers (the same after a resume, which reads them back instead of running them again)
        "search_runs": req.search.runs, "variables": [dataclasses.asdict(v) for v in req.variables],
        "best": {"x": best["x"], "feasible": best["feasible"], "objective": best["objective"],
                 "margins": best["margins"], "values": best["values"],
                 "first_run": best["per_run"][0] if best.get("per_run") else None},
        "objective": req.objective, "converged_message": str(res.message),
        "feasible_candidates": sum(1 for t in trials if t["feasible"]),
        "best_objective_meeting_the_others": best_bound,
        "history": history,
        "validation": {k: {"runs": v.runs, "seed": v.seed, "fraction": v.fraction, "passed": v.passed,
                           "table": list(v.table)} for k, v in validation.items()},
        "pass_fraction": req.pass_fraction,
    }


def _header(req: Requirements, s: dict[str, Any]) -> str:
    lines = [f"Generated by exo-design tune from the requirements {req.name!r} (sha256 {req.sha256[:16]}...).",
             f"Optimiser: {s['optimiser']}; seed {s['seed']}, population {s['population']}, "
             f"{s['generations']} generations, {s['evaluations']} candidates evaluated "
             f"({s['search_runs']} search runs each, stopped at the first run that misses a requirement).",
             "Requirements and the worst margin over the search runs (relative to the bound; certified: decades of "
             "eps inside the window):"]  # fmt: skip
    for q in req.requirements:
        b = list(q.bound) if len(q.bound) != 1 else q.bound[0]
        windowed = q.kind in ("tracking", "observer")
        extra = f", from {q.settle:g} s, {q.recovery:g} s to recover after a fault" if windowed else ""
        lines.append(f"  {q.kind}: bound {b}{extra}; margin {s['best']['margins'][q.kind]:.3g}")
    lines.append(f"Objective: the worst-run {req.objective} value, {s['best']['objective']}.")
    if req.search.exclude:
        lines.append(f"Not searched for (the validation checks them): {', '.join(req.search.exclude)} "
                     "(search.exclude).")
    for k, v in s["validation"].items():
        each = ", ".join(f"{r['requirement']} {100 * r['fraction']:.0f} %" for r in v["table"])
        lines.append(f"Validation ({k}): {100 * v['fraction']:.1f} % of {v['runs']} held-out runs (seed {v['seed']}) "
                     f"meet every requirement (required {100 * req.pass_fraction:.0f} %); each: {each}.")  # fmt: skip
    return "\n".join(lines)


def searched(req: Requirements) -> Requirements:
    """The requirements the search holds its candidates to: all but ``search.exclude``."""
    if not req.search.exclude:
        return req
    return dataclasses.replace(req, requirements=tuple(q for q in req.requirements
                                                       if q.kind not in req.search.exclude))  # fmt: skip


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError("a non-finite number cannot be written to a design file")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def design_toml(design: Any, *, header: str = "") -> str:
    """A design as the text of a design file (the layout of :mod:`exo_design.design.spec`), with a comment header."""
    out = [f"# {line}".rstrip() for line in header.splitlines()]
    if out:
        out.append("")
    for section, table in design.to_dict().items():
        out.append(f"[{section}]")
        out += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
        out.append("")
    return "\n".join(out)


def _write_trials(req: Requirements, trials: list[dict[str, Any]], path: Path) -> Path:
    import xarray as xr

    kinds = [q.kind for q in req.requirements]
    n = len(trials)

    def val(t: dict[str, Any], k: str) -> float:
        v = t["values"].get(k)
        return np.nan if v is None else float(v)

    ds = xr.Dataset(
        {
            "x": (("trial", "variable"), np.array([t["x"] for t in trials]).reshape(n, len(req.variables)),
                  {"long_name": "the candidate's decision variables (the units of each variable)"}),
            "margin": (("trial", "requirement"), np.array([[t["margins"][k] for k in kinds] for t in trials])
                       .reshape(n, len(kinds)), {"units": "1", "long_name": "worst margin over the runs done"}),
            "value": (("trial", "requirement"), np.array([[val(t, k) for k in kinds] for t in trials])
                      .reshape(n, len(kinds)),
                      {"long_name": "worst value (torque: largest peak over its bound; tracking: rad; eps)"}),
            "first_run_value": (("trial", "requirement"), np.array([[_first(t, k, "value") for k in kinds]
                                                                    for t in trials]).reshape(n, len(kinds)),
                                {"long_name": "value on the first search run (the same conditions for every trial)"}),
            "first_run_margin": (("trial", "requirement"), np.array([[_first(t, k, "margin") for k in kinds]
                                                                      for t in trials]).reshape(n, len(kinds)),
                                 {"units": "1", "long_name": "margin on the first search run"}),
            "objective": ("trial", np.array([np.nan if t["objective"] is None else t["objective"] for t in trials]),
                          {"long_name": f"worst-run {req.objective} value"}),
            "feasible": ("trial", np.array([t["feasible"] for t in trials], dtype=np.int8),
                         {"long_name": "1 when every search run met every requirement"}),
            "runs": ("trial", np.array([t["runs"] for t in trials], dtype=np.int32),
                     {"long_name": "search runs done (early stop at the first miss)"}),
            "generation": ("trial", np.array([t.get("generation", 0) for t in trials], dtype=np.int32)),
        },
        coords={"trial": np.arange(n, dtype=np.int32), "variable": [v.name for v in req.variables],
                "requirement": kinds},
        attrs={"title": f"exo_design tune of {req.name!r}", "optimiser": OPTIMISER, "seed": req.search.seed},
    )  # fmt: skip
    return atomic_write_with(path, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf"))


def _first(t: dict[str, Any], kind: str, what: str) -> float:
    """A trial's value or margin on the first search run (NaN without one: its certificate failed)."""
    if not t.get("per_run"):
        return np.nan
    v = t["per_run"][0][kind] if what == "value" else t["first_run_margins"][kind]
    return np.nan if v is None else float(v)
