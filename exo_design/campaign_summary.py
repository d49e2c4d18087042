"""A campaign's table and summary: the per-run NetCDF table, the headline numbers, and the files they are written to
(:mod:`exo_design.campaign` runs the campaign and reads its rows)."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .io import atomic_write_json, atomic_write_with
from .sim.results import BOUND

__all__ = ["CampaignSummary", "campaign_table", "write_outputs"]


@dataclass(frozen=True)
class CampaignSummary:
    """The headline numbers of a campaign."""

    runs: int
    failed: int
    within_bound: float  # fraction of the successful runs whose ||x1|| stays below the bound over the last 5 s
    worst: tuple[tuple[int, float], ...]  # (run, max ||x1|| over the last 5 s), worst first
    eps_star: float | None  # None when no run succeeded
    eps_reached: tuple[float, float, float] | None  # min, median, max of the final eps (None: no run succeeded)
    below_eps_star: float  # fraction of the successful runs that end with eps < eps*


def campaign_table(rows: list[dict[str, Any]]) -> tuple[Any, CampaignSummary]:
    """The per-run table (an ``xarray.Dataset`` over ``run``) and the summary."""
    import xarray as xr

    n = len(rows)
    ok = np.array([r["status"] == "ok" for r in rows])

    def metric(key: str) -> np.ndarray:
        vals = [r["metrics"][key] if r["status"] == "ok" else None for r in rows]
        return np.array([np.nan if v is None else float(v) for v in vals])

    def inp(key: str) -> np.ndarray:
        return np.array([np.nan if r["inputs"][key] is None else float(r["inputs"][key]) for r in rows])

    peak = np.array([max(r["metrics"]["peak_abs_tau"]) if r["status"] == "ok" else np.nan for r in rows])

    def premise(*keys: str) -> np.ndarray:
        """A number of the run's measured premises (metrics "premises"; NaN for a failed run)."""
        out = []
        for r in rows:
            x = r["metrics"].get("premises") if r["status"] == "ok" else None
            for k in keys:
                x = x.get(k) if isinstance(x, dict) else None
            out.append(np.nan if x is None else float(x))
        return np.array(out)

    data = {
        "status": ("run", np.where(ok, 0, 1).astype(np.int32), {"long_name": "0 ok, 1 failed (SimulationError)"}),
        "fault_time": ("run", inp("fault_time"), {"units": "s", "long_name": "fault time (NaN: not varied)"}),
        "rho": ("run", inp("rho"), {"units": "1", "long_name": "actuator effectiveness after the fault"}),
        "friction": ("run", inp("friction"), {"units": "N m", "long_name": "Coulomb friction after the fault"}),
        "dq0": (("run", "joint"), np.array([r["inputs"]["dq0"] for r in rows]),
                {"units": "rad", "long_name": "offset of the initial joint angles"}),
        "max_x1_last_5s": ("run", metric("max_x1_last_5s"),
                           {"units": "rad", "long_name": "max ||x1|| over the last 5 s"}),
        "max_x1": ("run", metric("max_x1"), {"units": "rad", "long_name": "max ||x1||"}),
        "settle_time": ("run", metric("settle_time"),
                        {"units": "s", "long_name": "||x1|| below 1e-4 rad from (NaN: never)"}),
        "n_switches": ("run", metric("n_switches"), {"units": "1", "long_name": "number of switches"}),
        "final_eps": ("run", metric("final_eps"), {"units": "1", "long_name": "eps at the end of the run"}),
        "peak_abs_tau": ("run", peak, {"units": "N m", "long_name": "largest |tau| over the joints"}),
        "peak_observer_error": ("run", metric("peak_observer_error"), {"units": "1", "long_name": "max ||x - x_hat||"}),
        "premise_violated_fraction": ("run", premise("violated_fraction"),
                                      {"units": "1", "long_name": "samples with ||delta|| above the premise"}),
        "premise_v_needed": ("run", premise("needed", "v_at_c"),
                             {"units": "rad/s^2", "long_name": "smallest v covering the run at the premise's c"}),
    }  # fmt: skip
    plants = [r["inputs"]["plant"] for r in rows]
    if all(p is not None for p in plants) and plants:
        names = list(plants[0])
        data["plant"] = (("run", "constant"), np.array([[p[k] for k in names] for p in plants]),
                         {"long_name": "the plant's constants (kg m^2 or N m)"})  # fmt: skip
    coords = {"run": np.arange(n, dtype=np.int32), "joint": np.arange(1, 6, dtype=np.int32)}
    if "plant" in data:
        coords["constant"] = np.array(names)
    ds = xr.Dataset({k: xr.Variable(*v) for k, v in data.items()}, coords=coords)
    last = metric("max_x1_last_5s")
    eps_star = next((r["eps_star"] for r in rows if r["status"] == "ok"), None)
    fe = metric("final_eps")[ok]
    order = np.argsort(-np.nan_to_num(last, nan=-1.0))
    summary = CampaignSummary(
        runs=n, failed=int((~ok).sum()),
        within_bound=float((last[ok] <= BOUND).mean()) if ok.any() else 0.0,
        worst=tuple((int(i), float(last[i])) for i in order[:5] if ok[i]),
        eps_star=float(eps_star) if eps_star is not None and math.isfinite(eps_star) else None,
        eps_reached=(float(fe.min()), float(np.median(fe)), float(fe.max())) if fe.size else None,
        below_eps_star=float((fe < eps_star).mean()) if fe.size and eps_star is not None else 0.0,
    )  # fmt: skip
    reasons = [r.get("reason", "") for r in rows]
    ds["reason"] = xr.Variable(("run",), np.array(reasons, dtype=f"S{max(1, max(len(x) for x in reasons))}"),
                               {"long_name": "why a failed run failed"})  # fmt: skip
    ds.attrs.update({"title": f"exo_design campaign {rows[0]['campaign']!r}" if rows else "exo_design campaign",
                     "summary": json.dumps(dataclasses.asdict(summary))})  # fmt: skip
    return ds, summary


def write_outputs(rows: list[dict[str, Any]], out: str | Path,
                  figures: Callable[[Any, CampaignSummary, Path], list[Path]] | None = None) -> list[Path]:  # fmt: skip
    """The table (NetCDF) and the summary (JSON) into ``out``, then ``figures(table, summary, out)``
    when given (the CLI passes :func:`exo_design.report.campaign_plots.write_campaign_figures`)."""
    outp = Path(out)
    ds, summary = campaign_table(rows)
    atomic_write_with(outp / "table.nc", lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf"))
    paths = [outp / "table.nc", atomic_write_json(outp / "summary.json", dataclasses.asdict(summary))]
    return paths + (figures(ds, summary, outp) if figures is not None else [])
