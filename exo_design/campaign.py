"""Robustness campaigns: many runs of a scenario with varied plants, faults and initial states, on Dask.

A campaign file (TOML; shipped example ``paper-tolerances``)::

    [about]   name = "..."  description = "..."
    scenario = "paper"                 # a scenario file (relative to the campaign) or shipped name
    scenario_set = ["horizon=10.0"]    # optional overrides of the scenario (section.key=value)
    runs = 100
    seed = 2013
    [vary]
    plant = "tolerances"               # or "nominal": the plant's constants uniform within Tables 1-2
    fault_time = [3.0, 6.0]            # s, uniform: every fault of the scenario moves to this time
    rho = [1.0, 1.4]                   # the effectiveness fault's level (all joints), uniform
    friction = [0.0, 1.0]              # N m, the friction fault's level (all joints), uniform
    initial_q = 0.2                    # rad, uniform spread around the scenario's q0, per joint

Run i draws its values, in a fixed order, from ``numpy.random.default_rng(SeedSequence([seed, i]))``,
so every run is the same whichever worker runs it and however many there are. Runs execute on a
Dask cluster (an in-process ``LocalCluster`` sized to the machine by default, or an existing
scheduler); the driver writes each run's row as JSON into ``DIR/runs/`` (atomically) as it
completes, so an interrupted campaign resumes with the same command and redoes only the missing
runs. A run that raises :class:`~exo_design.errors.SimulationError` is recorded as failed, with
its seed and the reason, and the campaign goes on; so does any other error inside a run (recorded
with its type), so that no worker prints a traceback.

A resumed campaign proves that the rows in ``DIR`` are its own: every row and ``DIR/campaign.json``
carry the campaign's key, the SHA-256 of the *effective* campaign (after ``--set``: the seed, the
variations, the scenario's content and overrides, the design's content; everything but ``runs``,
since row i depends only on the rest and on i). A folder that holds rows of another campaign is
refused with exit code 2 instead of being mixed into the table.

Limits (README): runs <= :data:`MAX_RUNS`; workers in [0, :data:`MAX_WORKERS`]; a scheduler address
``tcp://host:port`` that answers within :data:`SCHEDULER_TIMEOUT` seconds; rho within (0, 1e3],
friction within [0, 1e4] N m, initial_q within 10 rad.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import logging
import os
import re
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .campaign_summary import CampaignSummary, campaign_table, write_outputs
from .config import check_keys, describe, get_number, get_range, get_string, read_input, shipped_names
from .design.spec import set_fields
from .errors import ConfigError, ExoDesignError, SimulationError
from .io import atomic_write_json, check_output_dir, read_input_json
from .patient.population import POPULATION_KEYS, Population, parse_population

__all__ = ["Campaign", "load_campaign", "shipped_campaigns", "run_campaign", "run_one", "campaign_table",
           "load_rows", "write_outputs", "CampaignSummary"]  # fmt: skip


MAX_RUNS = 100_000
MAX_WORKERS = 64
SCHEDULER_TIMEOUT = 5.0  # s
#: The ranges of the campaign's numbers: ``[vary]`` intervals (rho, friction in N m, fault_time in s) and spread
#: (initial_q, rad), and the top level's whole numbers.
LIMITS: dict[str, tuple[float, float]] = {"rho": (1e-9, 1e3), "friction": (0.0, 1e4), "fault_time": (0.0, 3600.0),
                                          "initial_q": (0.0, 10.0), "runs": (1, MAX_RUNS),
                                          "seed": (0, 2**63 - 1), "interaction": (0.0, 100.0)}  # fmt: skip
#: table -> (required keys, optional keys) of a campaign file ("" is the top level); the JSON Schema
#: (:mod:`exo_design.formats`) is built from this table and :data:`LIMITS`.
SECTIONS: dict[str, tuple[frozenset[str], frozenset[str]]] = {
    "": (frozenset({"scenario", "runs"}), frozenset({"about", "scenario_set", "seed", "vary"})),
    "about": (frozenset(), frozenset({"name", "description"})),
    "vary": (frozenset(), frozenset({"plant", "fault_time", "rho", "friction", "initial_q", "patient", "interaction"})),
    "vary.patient": POPULATION_KEYS,
}
#: The choices of ``[vary] plant``: the scenario's constants, or each run's drawn within Tables 1-2.
VARY_PLANT = ("nominal", "tolerances")


@dataclass(frozen=True)
class Campaign:
    """A parsed, checked campaign (see the module docstring)."""

    name: str
    description: str
    scenario: str
    scenario_set: tuple[str, ...]
    runs: int
    seed: int
    vary_plant: bool
    fault_time: tuple[float, float] | None
    rho: tuple[float, float] | None
    friction: tuple[float, float] | None
    initial_q: float
    source: str
    sha256: str
    key: str = ""  # SHA-256 of the effective campaign (everything but runs); rows carry it
    patient: Population | None = None  # [vary] patient: each run draws a wearer (exo_design.patient.population)
    interaction: tuple[float, float] | None = None  # [vary] interaction: a factor on the scenario's wearer's torques


def shipped_campaigns() -> tuple[str, ...]:
    """Names of the campaigns shipped in ``exo_design/data/campaigns``."""
    return shipped_names("campaigns")


def _range(t: dict[str, Any], key: str, file: str, *, low: float | None = None) -> tuple[float, float] | None:
    if key not in t:
        return None
    v = t[key]
    if not isinstance(v, list) or len(v) != 2:
        raise ConfigError(f"expected [low, high], found {v!r}", file=file, key=f"vary.{key}")
    lo, hi = (get_number({"v": x}, "v", file=file, where=f"vary.{key}") for x in v)
    a, b = LIMITS[key]
    if hi < lo or lo < a or hi > b:
        raise ConfigError(f"expected {a:g} <= low <= high <= {b:g}, found [{lo}, {hi}]", file=file, key=f"vary.{key}")
    return (lo, hi)


def parse_campaign(doc: dict[str, Any], *, source: str, base: Path | None, sha256: str = "") -> Campaign:
    """Check a parsed campaign document."""
    check_keys(doc, file=source, where="", required=SECTIONS[""][0], optional=SECTIONS[""][1])
    scen = get_string(doc, "scenario", file=source, where="")
    if base is not None and not Path(scen).is_absolute():
        # A relative path is looked up in the campaign's folder only (never the current directory).
        from .sim.scenario import shipped_scenarios

        if (base / scen).exists():
            scen = str(base / scen)
        elif scen not in shipped_scenarios():
            raise ConfigError(f"no scenario file {scen!r} in the campaign's folder {base} (looked for {base / scen}), "
                              f"and not a shipped scenario ({', '.join(shipped_scenarios())})", file=source,
                              key="scenario")  # fmt: skip
    sset = doc.get("scenario_set", [])
    if not isinstance(sset, list) or not all(isinstance(x, str) for x in sset):
        raise ConfigError(f"expected a list of section.key=value strings, found {sset!r}", file=source,
                          key="scenario_set")  # fmt: skip
    runs = doc["runs"]
    if isinstance(runs, bool) or not isinstance(runs, int) or not LIMITS["runs"][0] <= runs <= LIMITS["runs"][1]:
        raise ConfigError(f"expected an integer in [1, {MAX_RUNS}], found {describe(runs)}", file=source, key="runs")
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not LIMITS["seed"][0] <= seed <= LIMITS["seed"][1]:
        raise ConfigError(f"expected an integer in [0, 2^63), found {describe(seed)}", file=source, key="seed")
    vary = doc.get("vary", {})
    check_keys(vary, file=source, where="vary", required=SECTIONS["vary"][0], optional=SECTIONS["vary"][1])
    plant = get_string(vary, "plant", file=source, where="vary", default="nominal")
    if plant not in VARY_PLANT:
        raise ConfigError(f"expected nominal or tolerances, found {plant!r}", file=source, key="vary.plant")
    initial_q = (get_range(vary, "initial_q", file=source, where="vary", low=0.0, high=LIMITS["initial_q"][1],
                           unit="rad") if "initial_q" in vary else 0.0)  # fmt: skip
    about = doc.get("about", {})
    check_keys(about, file=source, where="about", optional=SECTIONS["about"][1])
    patient = parse_population(vary["patient"], file=source) if "patient" in vary else None
    camp = Campaign(
        name=get_string(about, "name", file=source, where="about", default=Path(source).stem),
        description=get_string(about, "description", file=source, where="about"), scenario=scen,
        scenario_set=tuple(sset), runs=runs, seed=seed, vary_plant=plant == "tolerances",
        fault_time=_range(vary, "fault_time", source), rho=_range(vary, "rho", source),
        friction=_range(vary, "friction", source), initial_q=initial_q, source=source, sha256=sha256,
        patient=patient, interaction=_range(vary, "interaction", source),
    )  # fmt: skip
    try:
        sc = _scenario(camp)  # the scenario must load, and the varied faults must exist in it
    except ConfigError as exc:
        raise ConfigError(f"names a scenario that cannot be used: {exc}", file=source, key="scenario") from None
    if patient is not None:  # the scenario's arm must say where a wearer is strapped
        from .model.chain import chain_of, load_arm
        from .patient import segment_parts
        from .sim.fitting import check_wearer_joints

        path, tip, locked = sc.plant_arm if (sc.plant_form == "links" and sc.plant_arm) else (None, None, ())
        table = load_arm(path, tip=tip, locked=locked)
        try:
            segment_parts(chain_of(table), patient.at(0.5, 0.5, 0))
        except ConfigError as exc:
            raise ConfigError(exc.detail, file=source, key="vary.patient") from None
        check_wearer_joints(table, source, "vary.patient")  # refused here, not by every run
    if camp.interaction is not None and not sc.interactions:
        raise ConfigError(f"the scenario {camp.scenario!r} has no [[interaction]] rows to vary", file=source,
                          key="vary.interaction")  # fmt: skip
    camp = dataclasses.replace(camp, key=_effective_key(camp, sc))
    kinds = {f.kind for f in sc.faults}
    for key, kind in (("rho", "effectiveness"), ("friction", "friction"), ("fault_time", None)):
        if getattr(camp, key) is not None and ((kind and kind not in kinds) or not sc.faults):
            raise ConfigError(f"the scenario {camp.scenario!r} has no {kind or ''} fault to vary".replace("  ", " "),
                              file=source, key=f"vary.{key}")  # fmt: skip
    if camp.fault_time is not None and camp.fault_time[1] >= sc.horizon:
        raise ConfigError(f"fault times must end before the horizon {sc.horizon} s", file=source, key="vary.fault_time")
    return camp


def _effective_key(c: Campaign, sc: Any) -> str:
    """SHA-256 of what a run's row depends on: the campaign after overrides (but runs), the scenario, the design."""
    fields = dataclasses.asdict(c)
    for k in ("runs", "source", "sha256", "key", "scenario"):
        fields.pop(k)
    for k in ("patient", "interaction"):  # not varied: the key of the campaigns before they could be
        if fields[k] is None:
            fields.pop(k)
    fields["scenario_content"] = sc.sha256
    fields["scenario_source"] = sc.source
    fields["design"] = sc.design.canonical_sha256()
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def load_campaign(campaign: str | Path, overrides: Iterable[str] = ()) -> Campaign:
    """Load a campaign file, or a shipped campaign by name, with ``key=value`` overrides (``runs=20``)."""
    doc, raw, source, base = read_input(campaign, "campaigns", "campaign")
    doc = set_fields(doc, overrides, source=source, sections={"about", "vary"}, top_level=True)
    return parse_campaign(doc, source=source, base=base, sha256=hashlib.sha256(raw).hexdigest())


def _scenario(c: Campaign) -> Any:
    from .sim.scenario import load_scenario

    return load_scenario(c.scenario, c.scenario_set)


def draw(c: Campaign, i: int) -> dict[str, Any]:
    """The varied inputs of run ``i`` (deterministic: its own seed sequence, a fixed draw order)."""
    from .parameters import load_parameters

    rng = np.random.default_rng(np.random.SeedSequence([c.seed, i]))
    out: dict[str, Any] = {"run": i, "seed": [c.seed, i]}
    params = load_parameters()
    out["plant"] = dict(zip(params.names, params.sample(rng).values, strict=True)) if c.vary_plant else None
    out["fault_time"] = float(rng.uniform(*c.fault_time)) if c.fault_time else None
    out["rho"] = float(rng.uniform(*c.rho)) if c.rho else None
    out["friction"] = float(rng.uniform(*c.friction)) if c.friction else None
    out["dq0"] = rng.uniform(-c.initial_q, c.initial_q, 5).tolist() if c.initial_q > 0 else [0.0] * 5
    if c.patient is not None:  # drawn after the rest, so that adding a wearer leaves every other draw as it was
        from .patient.population import patient_inputs

        out["patient"] = patient_inputs(c.patient.draw(rng))
    if c.interaction is not None:
        out["interaction_scale"] = float(rng.uniform(*c.interaction))
    return out


def _variant(c: Campaign, inputs: dict[str, Any]) -> Any:
    sc = _scenario(c)
    faults = []
    for f in sc.faults:
        if inputs["fault_time"] is not None:
            f = dataclasses.replace(f, time=inputs["fault_time"])
        if f.kind == "effectiveness" and inputs["rho"] is not None:
            f = dataclasses.replace(f, rho=(inputs["rho"],) * 5)
        if f.kind == "friction" and inputs["friction"] is not None:
            f = dataclasses.replace(f, f=(inputs["friction"],) * 5)
        faults.append(f)
    q0 = tuple(float(a + b) for a, b in zip(sc.q0, inputs["dq0"], strict=True))
    overrides = tuple(inputs["plant"].items()) if inputs["plant"] else sc.plant_overrides
    extra: dict[str, Any] = {}
    if inputs.get("patient"):
        from .patient.population import patient_from_inputs

        extra["patient"] = patient_from_inputs(inputs["patient"])
    if inputs.get("interaction_scale") is not None:
        s = float(inputs["interaction_scale"])
        extra["interactions"] = tuple(dataclasses.replace(r, torque=tuple(s * x for x in r.torque),
                                                          gain=tuple(s * x for x in r.gain),
                                                          amplitude=tuple(s * x for x in r.amplitude))
                                      for r in sc.interactions)  # fmt: skip
    return dataclasses.replace(sc, faults=tuple(faults), q0=q0, plant_overrides=overrides, **extra)


def run_one(c: Campaign, i: int) -> dict[str, Any]:
    """Run ``i`` of the campaign: its inputs, and its metrics or the reason it failed (a JSON row)."""
    from .sim import simulate

    inputs = draw(c, i)
    row = {"campaign": c.name, "inputs": inputs}
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            result = simulate(scenario=_variant(c, inputs), parametric_plant=True)
    except SimulationError as exc:
        row.update(status="failed", reason=str(exc), failure_time=exc.time)
        return row
    except ExoDesignError as exc:  # a sampled plant refused (M not positive definite), a failed computation
        row.update(status="failed", reason=f"{type(exc).__name__}: {exc}", failure_time=None)
        return row
    except Exception as exc:
        row.update(status="failed", reason=f"internal error: {type(exc).__name__}: {exc}", failure_time=None)
        return row
    m = dict(result.metrics)
    m.pop("wall_time", None)
    m.pop("integration_time", None)  # timings are not results: rows are equal whatever the machine
    row.update(status="ok", metrics=json.loads(json.dumps(m)), eps_star=result.eps_star)
    return row


def _row_path(out: Path, i: int) -> Path:
    return out / "runs" / f"run_{i:06d}.json"


def _read_row(p: Path) -> dict[str, Any] | None:
    try:
        row = read_input_json(p, what="campaign row")
    except ConfigError:
        return None  # a damaged row (a kill mid-write cannot make one: rows are renamed into place)
    return row if isinstance(row, dict) else None


def _done(out: Path, c: Campaign) -> set[int]:
    """Runs already written for this campaign (their rows carry its key)."""
    done = set()
    for i in range(c.runs):
        row = _read_row(_row_path(out, i))
        if row is not None and row.get("campaign_key") == c.key and row.get("inputs", {}).get("run") == i:
            done.add(i)
    return done


#: Without ``--workers`` or ``--scheduler``, a batch of fewer runs than this runs in this process. A local cluster's
#: start costs its workers' imports and compiled functions: on two cores a clinical check of 20 runs took 4.6 s (4.5 s
#: of CPU) in one process and 8.1 s (14 s of CPU) on two workers; the cluster pays from some 30 such runs on.
LOCAL_RUNS = 32


def resolve_workers(runs: int, *, workers: int | None, scheduler: str | None) -> int | None:
    """The workers a batch of ``runs`` runs gets: ``workers`` when given (0: this process); 0 as well for fewer than
    :data:`LOCAL_RUNS` runs without a scheduler; otherwise None (a local cluster of the cores)."""
    if workers is None and scheduler is None and runs < LOCAL_RUNS:
        return 0
    return workers


def check_run_options(*, workers: int | None, scheduler: str | None) -> None:
    """Refuse a worker count outside [0, MAX_WORKERS] or a scheduler address that is not tcp://host:port."""
    if workers is not None and not 0 <= workers <= MAX_WORKERS:
        raise ConfigError(f"expected a number of workers in [0, {MAX_WORKERS}], found {workers}", key="--workers")
    if scheduler is not None and not re.fullmatch(r"(tcp|tls)://[A-Za-z0-9_.\-\[\]:]+:\d{1,5}", scheduler):
        raise ConfigError(f"expected a Dask scheduler address tcp://host:port, found {scheduler!r}", key="--scheduler")


def check_resumable(c: Campaign, out: str | Path) -> None:
    """Refuse an output folder that holds another campaign's rows (exit 2), before any run.

    Raises
    ------
    ConfigError
        Naming the folder, when ``campaign.json`` or any row there carries another key.
    """
    outp = Path(out)
    meta = outp / "campaign.json"
    if meta.exists():
        try:
            old = read_input_json(meta, what="campaign record")
        except ConfigError:
            old = {}
        if not isinstance(old, dict) or old.get("key") != c.key:
            raise ConfigError("holds the rows of another campaign (another seed, variation, scenario or design "
                              "than this one after --set): give another --out, or remove the folder",
                              file=str(outp), key="--out")  # fmt: skip
    rows = outp / "runs"
    if rows.is_dir():
        for p in sorted(rows.glob("run_*.json")):
            row = _read_row(p)
            if row is not None and row.get("campaign_key") != c.key:
                raise ConfigError(f"holds a row of another campaign ({p.name}): give another --out, or remove the "
                                  "folder", file=str(outp), key="--out")  # fmt: skip


@contextlib.contextmanager
def dask_client(*, scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A Dask client: of an in-process LocalCluster (``workers`` processes, default the cores, one thread each,
    logs silenced) or of the scheduler at ``scheduler``; closed (and the cluster with it) on exit.

    Raises
    ------
    ConfigError
        When no scheduler answers at ``scheduler`` within :data:`SCHEDULER_TIMEOUT` seconds.
    """
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler is None:
        n = workers or os.cpu_count() or 1
        # No dashboard: dashboard_address=None alone still binds the scheduler's HTTP server to port 8787 (and
        # warns when another cluster holds it); its routes go on a free port of the loopback instead.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                               silence_logs=logging.CRITICAL)  # fmt: skip
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"no Dask scheduler answered within {SCHEDULER_TIMEOUT:g} s "
                              f"({type(exc).__name__})", file=scheduler, key="--scheduler") from None  # fmt: skip
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_campaign(c: Campaign, out: str | Path, *, scheduler: str | None = None, workers: int | None = None,
                 progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:  # fmt: skip
    """Run (or resume) a campaign into ``out``; return every row, in run order.

    Parameters
    ----------
    c : Campaign
    out : path
        The output folder (``runs/`` per-run rows, then the table and the plots).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``).
    workers : int, optional
        Workers of the in-process LocalCluster (default: the machine's cores, or this process for fewer than
        :data:`LOCAL_RUNS` runs to do); 0 runs in this process without Dask.
    progress : callable, optional
        progress(completed, total), called as runs complete.
    """
    outp = Path(out)
    check_output_dir(outp, field="--out")
    check_resumable(c, outp)
    check_run_options(workers=workers, scheduler=scheduler)
    try:
        (outp / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the folder ({exc.strerror})", file=str(outp), key="--out") from None
    atomic_write_json(outp / "campaign.json", {**dataclasses.asdict(c), "exo_design_campaign": 2})
    todo = [i for i in range(c.runs) if i not in _done(outp, c)]
    workers = resolve_workers(len(todo), workers=workers, scheduler=scheduler)
    completed = c.runs - len(todo)
    if progress:
        progress(completed, c.runs)

    def record(row: dict[str, Any]) -> None:
        nonlocal completed
        row["campaign_sha256"] = c.sha256
        row["campaign_key"] = c.key
        atomic_write_json(_row_path(outp, row["inputs"]["run"]), row)
        completed += 1
        if progress:
            progress(completed, c.runs)

    if todo and workers == 0 and scheduler is None:
        for i in todo:
            record(run_one(c, i))
    elif todo:
        from dask.distributed import as_completed

        with dask_client(scheduler=scheduler, workers=workers) as client:
            futures = client.map(run_one, [c] * len(todo), todo, pure=False)
            index = {fut.key: i for fut, i in zip(futures, todo, strict=True)}
            for fut in as_completed(futures):
                try:
                    row = fut.result()
                except ExoDesignError:
                    raise  # a bad input or a failed computation found on a worker: as in this process (exit 2, 3)
                except Exception as exc:  # a worker that died (KilledWorker): the run is recorded
                    i = index[fut.key]
                    row = {"campaign": c.name, "inputs": draw(c, i), "status": "failed", "failure_time": None,
                           "reason": f"the worker running it was lost ({type(exc).__name__})"}  # fmt: skip
                record(row)
    return [read_input_json(_row_path(outp, i), what="campaign row") for i in range(c.runs)]


def load_rows(out: str | Path, c: Campaign) -> list[dict[str, Any]]:
    """The rows of a finished campaign in ``out`` (``ConfigError`` when runs are missing)."""
    outp = Path(out)
    done = _done(outp, c)
    missing = [i for i in range(c.runs) if i not in done]
    if missing:
        raise ConfigError(f"{len(missing)} of {c.runs} runs are missing (run the campaign first)", file=str(outp))
    return [read_input_json(_row_path(outp, i), what="campaign row") for i in range(c.runs)]
