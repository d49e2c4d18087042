"""What the design-review notebooks show: the numbers behind their figures, and how to display them.

The notebooks only call these functions (they own no logic). Numbers come from the package's
models, certificate and simulations; ``show`` and ``show_table`` put figures (with captions the
PDF report keeps) and Markdown tables into a notebook.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..fmt import fmt

__all__ = [
    "show", "show_table", "min_eigenvalue_grid", "energy_check", "t_minors", "eps_star_vs_d", "eps_star_map",
    "linear_vs_lemma", "lmi_evidence_table", "load_runs", "eps_min_table", "eps_min_runs", "saturation_table",
    "noise_table", "metrics_table", "supervisor_comparison", "EnergyCheck", "tune_record", "trials_from_netcdf",
    "requirements_table",
]  # fmt: skip


def show(fig: Any, caption: str) -> None:
    """Display a matplotlib Figure as PNG with a caption (kept as a LaTeX figure caption in the PDF)."""
    from IPython.display import Image, display

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    display(Image(data=buf.getvalue(), format="png"), metadata={"caption": caption})


def show_table(markdown: str) -> None:
    """Display Markdown; its tables also carry fitted LaTeX for the PDF (:mod:`.typeset`)."""
    from .typeset import display_markdown

    display_markdown(markdown)


# -- the model ---------------------------------------------------------------------------------


def min_eigenvalue_grid(form: str = "paper", n: int = 73, block: slice = slice(0, 3)) -> tuple[np.ndarray, ...]:
    """The smallest eigenvalue of M (and of its arm block, joints 1-3) over the (q2, q3) torus.

    Returns (q2 grid, q3 grid, min eig of M, min eig of the arm block), kg m^2, on an n x n grid.
    """
    from ..model import build_model

    g = np.linspace(-np.pi, np.pi, n)
    q = np.zeros((n, n, 5))
    q[..., 1], q[..., 2] = np.meshgrid(g, g, indexing="ij")
    M = build_model(form).inertia(q)
    return g, g, np.linalg.eigvalsh(M)[..., 0], np.linalg.eigvalsh(M[..., block, block])[..., 0]


@dataclass(frozen=True)
class EnergyCheck:
    """An unforced, frictionless run under gravity: energy and its largest relative drift."""

    t: np.ndarray
    energy: np.ndarray
    kinetic: np.ndarray
    drift: float


def energy_check(form: str = "full", horizon: float = 5.0, samples: int = 501) -> EnergyCheck:
    """Integrate the unforced model from a swinging state (DOP853, rtol 1e-12) and track E = T + V."""
    from scipy.integrate import solve_ivp

    from ..model import build_model

    model = build_model(form)
    x0 = np.array([0.3, 0.8, -0.5, 0.7, -0.6, 0.5, -0.3, 0.4, 1.0, -0.8])

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[5:], model.fdyn(x[:5], x[5:], np.zeros(5))])

    sol = solve_ivp(rhs, (0.0, horizon), x0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0.0, horizon, samples))  # fmt: skip
    q, qd = sol.y[:5].T, sol.y[5:].T
    E, T = model.energy(q, qd), model.kinetic(q, qd)
    return EnergyCheck(t=sol.t, energy=E, kinetic=T, drift=float(np.abs(E - E[0]).max() / abs(E[0])))


# -- the certificate ---------------------------------------------------------------------------


def _norms(cert: Any) -> np.ndarray:
    n = cert["norms"]
    return np.array([n["P_K"], n["P_L"], n["K"], n["BK"]])


def t_minors(cert: Any, eps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """T11, T22 and det T of Lemma 1 along ``eps`` at the certificate's worst case (rho, c', d)."""
    from ..design.lemma1 import _functions

    f = _functions()["T"]
    n = cert["norms"]
    out = [f(e, cert["d"], cert["worst_c"], cert["worst_rho"], n["P_K"], n["P_L"], n["K"], n["BK"], 5.0) for e in eps]
    T = np.array([np.array(o[0]) for o in out])
    return T[:, 0, 0], T[:, 1, 1], np.array([float(o[2]) for o in out])


def eps_star_vs_d(design: Any, cert: Any, d: np.ndarray) -> np.ndarray:
    """The worst-case eps* (over rho and c') for each weight d."""
    from ..design.lemma1 import worst_case_many

    N = d.size
    e, _, _ = worst_case_many(np.repeat(_norms(cert)[None], N, axis=0), d, np.full(N, design.c),
                              np.full(N, design.rho_min), np.full(N, design.rho_max))  # fmt: skip
    return e


def eps_star_map(cert: Any, c: np.ndarray, rho: np.ndarray) -> np.ndarray:
    """eps*(d, c, rho) at the certificate's d on a (c, rho) grid: shape (len(c), len(rho))."""
    from ..design.lemma1 import eps_star_casadi

    cc, rr = np.meshgrid(c, rho, indexing="ij")
    return eps_star_casadi(cert["d"], cc, rr, _norms(cert))


def lmi_evidence_table(design: Any, cert: Any) -> str:
    """The LMI's evidence per eps (Markdown): margin, the certified tracking bound of the decay LMI, the bound of
    the guarantee's own SDP (:func:`~exo_design.design.lmi.tight.solve_tight`, the invariant ellipsoid of smallest
    x1 extent) and the simulated worst case of admissible deltas
    (:func:`~exo_design.design.lmi.bounds.worst_case_response`), with the ratios of the bounds to it."""
    from ..design.lmi.bounds import worst_case_response
    from ..design.lmi.tight import solve_tight

    g = cert["gains"]
    k, l = (g["k1"], g["k2"]), (g["l1"], g["l2"])
    seq = {round(x["eps"], 12): x["i"] for x in cert["lmi"]["sequence"]}
    rows = ["| ε | switch | margin | decay LMI: bound on \\|x₁\\| (rad) | tight SDP: bound (rad) | simulated worst "
            "case (rad) | decay / worst | tight / worst |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for e in cert["lmi"]["evidence"]:
        kw = {"c": design.c, "rho_min": design.rho_min, "rho_max": design.rho_max, "v": design.v}
        worst = worst_case_response(k, l, **kw, eps=e["eps"])
        ev = solve_tight(k, l, gamma=0.0, eps=e["eps"], **kw)[0] if design.v > 0 else None
        tight = ev.extents()[0] if ev is not None else None
        i = seq.get(round(e["eps"], 12))
        ratio = f"{fmt(e['tracking_bound'] / worst, digits=3)}" if worst > 0 else "-"
        ratio_t = f"{fmt(tight / worst, digits=3)}" if worst > 0 and tight is not None else "-"
        rows.append(f"| {fmt(e['eps'], digits=6)} | {'-' if i is None else i} | {fmt(e['margin'], digits=2)} | "
                    f"{fmt(e['tracking_bound'], digits=3)} | {'-' if tight is None else fmt(tight, digits=3)} | "
                    f"{fmt(worst, digits=3)} | {ratio} | {ratio_t} |")  # fmt: skip
    return "\n".join(rows) + "\n"


def linear_vs_lemma(design: Any, rates: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each uncertainty rate c: Lemma 1's certified eps*, eps*_LMI and the linear loop's largest stable eps."""
    import dataclasses

    from ..design.certificate import certify_many

    ds = [dataclasses.replace(design, c=float(c), eps=None) for c in rates]
    certs = certify_many(ds)
    lemma = np.array([c.eps_star for c in certs])
    lmi = np.array([c.eps_star_lmi if c.eps_star_lmi > 0 else np.nan for c in certs])
    lin = np.array([np.nan if c["linear_check"]["eps_max_stable"] is None else c["linear_check"]["eps_max_stable"]
                    for c in certs])  # fmt: skip
    return lemma, lmi, lin


# -- the closed loop -----------------------------------------------------------------------------


def load_runs(runs_dir: str | Path | None, scenarios: list[str], *, design: Any = None, fast: bool = False,
              horizon: float | None = None) -> dict[str, Any]:  # fmt: skip
    """The results of ``scenarios``: read from ``runs_dir/<name>.nc`` when there (as written by
    ``make report``), simulated otherwise. A ``horizon`` (s) shortens each run for a fast review,
    but never to less than one second past its last fault (nor beyond its own horizon)."""
    from ..sim import load_result, load_scenario, simulate

    out = {}
    for name in scenarios:
        path = Path(runs_dir) / f"{Path(name).stem}.nc" if runs_dir else None
        if path is not None and path.exists() and not fast:
            out[Path(name).stem] = load_result(path)
        else:
            sc = load_scenario(name)
            if horizon:
                last_fault = max((f.time for f in sc.faults), default=0.0)
                sc = load_scenario(name, [f"horizon={min(sc.horizon, max(horizon, last_fault + 1.0))}"])
            out[Path(name).stem] = simulate(design=design, scenario=sc)
    return out


def metrics_table(runs: dict[str, Any]) -> str:
    """The main metrics of several runs as a Markdown table (a column per run)."""

    def cell(x: Any) -> str:
        return "never" if x is None else (f"{fmt(x, digits=4)}" if isinstance(x, float) else str(x))

    # The settle criterion of `exo-design simulate` and of the claims: stays below the bound from
    # the time shown on, until the first fault (or the end), and to the end.
    labels = {
        "settle_time_before_fault": "‖x₁‖ stays below 1e-4 rad from (s), until the first fault",
        "settle_time": "‖x₁‖ stays below 1e-4 rad from (s), to the end",
        "max_x1_last_5s": "max ‖x₁‖ over the last 5 s (rad)",
        "max_x1": "max ‖x₁‖ (rad)",
        "n_switches": "switches",
        "final_eps": "final ε",
        "peak_observer_error": "peak ‖x − x̂‖",
        "estimation_settle_time_before_fault": "‖x − x̂‖ stays below 1e-3 from (s), until the first fault",
        "estimation_settle_time": "‖x − x̂‖ stays below 1e-3 from (s), to the end",
        "integration_time": "integration wall time (s)",
    }
    rows = ["| metric | " + " | ".join(runs) + " |", "|---|" + "---|" * len(runs)]
    for k, label in labels.items():
        rows.append(f"| {label} | " + " | ".join(cell(r.metrics.get(k)) for r in runs.values()) + " |")
    names = {"lmi": "LMI", "lemma1": "Lemma 1"}
    rows.append("| final ε certified by | " + " | ".join(
        ", ".join(names[x] for x in r.metrics.get("final_eps_certified_by", [])) or "neither proof"
        for r in runs.values()) + " |")  # fmt: skip
    rows.append("| peak abs tau (N m) | " + " | ".join(", ".join(fmt(x, "torque") for x in r.metrics["peak_abs_tau"])
                                                     for r in runs.values()) + " |")  # fmt: skip
    return "\n".join(rows) + "\n"


def supervisor_comparison(scenario: Any, *, design: Any = None) -> dict[str, Any]:
    """The scenario with its tracking supervisor and with the paper's estimation supervisor."""
    import dataclasses

    from ..sim import simulate

    sup = scenario.supervisor
    est = dataclasses.replace(sup, kind="estimation", bound=None, eps_min=0.0)
    track = sup if sup.kind == "tracking" else dataclasses.replace(sup, kind="tracking", bound=0.02, eps_min=0.01)
    return {
        "tracking": simulate(design=design, scenario=dataclasses.replace(scenario, supervisor=track)),
        "estimation": simulate(design=design, scenario=dataclasses.replace(scenario, supervisor=est)),
    }


# -- the controller on the device (issue 12) ------------------------------------------------------------------------


def eps_min_table(design: Any, cert: Any, rates: tuple[float, ...] = (100.0, 1000.0, 10000.0),
                  delays: tuple[int, ...] = (0, 1, 2)) -> str:  # fmt: skip
    """eps_min of the sampled loop (Markdown) for several rates and delays, the design's observer discretisation."""
    from ..design.sampled import eps_min_sampled

    g = cert["gains"]
    obs = cert["sampled"]["observer"]
    top = cert["sampled"]["eps_top"] or 1.0
    rows = ["| rate (Hz) | " + " | ".join(f"delay {d}" for d in delays) + " |", "|---|" + "---|" * len(delays)]
    for r in rates:
        cells = []
        for d in delays:
            e = eps_min_sampled((g["k1"], g["k2"]), (g["l1"], g["l2"]), rho_min=design.rho_min, rho_max=design.rho_max,
                                sample_rate=r, delay=d, observer=obs, eps_top=top).eps_min  # fmt: skip
            cells.append("stable over the scan" if e is None else f"{fmt(e, digits=4)}")
        rows.append(f"| {fmt(r, digits=6)} | " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"


def eps_min_runs(design: Any, cert: Any, *, horizon: float = 20.0) -> str:
    """The paper loop with eps fixed at 0.8 and 1.25 eps_min, sampled as the certificate assumes (Markdown)."""
    from ..errors import SimulationError
    from ..sim import load_scenario, simulate

    sm = cert["sampled"]
    e = sm["eps_min"]
    rows = ["| eps (fixed) | delay | result |", "|---|---|---|"]
    for frac, delay in ((1.25, sm["delay"]), (0.8, sm["delay"]), (0.8, 0)):
        sc = load_scenario("paper-no-adaptation", [f"implementation.sample_rate={sm['sample_rate']!r}",
                                                   f"implementation.delay={delay}", f"supervisor.eps={frac * e!r}",
                                                   f"horizon={horizon!r}"])  # fmt: skip
        try:
            r = simulate(design=design, scenario=sc)
            what = f"converges: max ‖x₁‖ over the last 5 s {fmt(r.metrics['max_x1_last_5s'], digits=3)} rad"
        except SimulationError as exc:
            what = f"blows up at t = {fmt(exc.time, digits=3)} s"
        rows.append(f"| {fmt(frac, digits=6)} eps_min = {fmt(frac * e, digits=4)} | {delay} | {what} |")
    return "\n".join(rows) + "\n"


def saturation_table(runs: dict[str, Any]) -> str:
    """Peak |tau| per joint, max ||x1|| over the last 5 s and the switches of runs with and without saturation."""
    rows = ["| run | peak \\|τ\\| per joint (N m) | max ‖x₁‖, last 5 s (rad) | switches (s) | final ε |",
            "|---|---|---|---|---|"]  # fmt: skip
    for name, r in runs.items():
        m = r.metrics
        taus = ", ".join(fmt(x, digits=4) for x in m["peak_abs_tau"])
        times = ", ".join(fmt(s.time, digits=4) for s in r.switches) or "none"
        rows.append(f"| {name} | {taus} | {fmt(m['max_x1_last_5s'], digits=6)} | {times} | {fmt(r.eps[-1], 'eps')} |")
    return "\n".join(rows) + "\n"


def noise_table(study: Any) -> str:
    """The noise study's points (Markdown): against eps, or against the encoder noise for a baseline law."""
    by_noise = getattr(study, "axis", "eps") == "noise"
    rows = [f"| {'noise (rad)' if by_noise else 'ε (fixed)'} | RMS ‖x₁‖ (rad) | RMS ‖τ‖ (N m) |", "|---|---|---|"]
    for p in study.points:
        x = fmt(p.noise if by_noise else p.eps, digits=4)
        if p.stable:
            rows.append(f"| {x} | {fmt(p.x1_rms, digits=3)} | {fmt(p.tau_rms, digits=4)} |")
        else:
            rows.append(f"| {x} | blew up at t = {fmt(p.blowup_time, digits=3)} s | |")
    return "\n".join(rows) + "\n"


# -- the tuned design (issue 13) ---------------------------------------------------------------


def tune_record(design: str) -> tuple[dict[str, Any], list[dict[str, Any]]] | None:
    """The record of the tune that produced ``design``: its ``summary.json`` and trials, or None.

    A design file's record is beside it (``DIR/design.toml`` of ``exo-design tune --out DIR``); a shipped
    design's in ``exo_design/data/tunes/<name>``.
    """
    from importlib import resources

    p = Path(design)
    folder = p.parent if p.suffix == ".toml" and p.exists() else Path(str(resources.files("exo_design.data")
                                                                         .joinpath("tunes", design)))  # fmt: skip
    summary, trials = folder / "summary.json", folder / "trials.nc"
    if not summary.is_file():
        return None
    from ..io import read_input_json

    return read_input_json(summary, what="tune summary JSON"), trials_from_netcdf(trials) if trials.is_file() else []


def trials_from_netcdf(path: str | Path) -> list[dict[str, Any]]:
    """The trials of ``DIR/trials.nc`` as the records the tune figures read (values, margins, runs, x)."""
    import io

    import xarray as xr

    from ..io import read_input_file

    data = read_input_file(path, what="tune trials NetCDF file", limit="netcdf")
    with xr.open_dataset(io.BytesIO(data), engine="h5netcdf") as ds:
        kinds = [str(k) for k in ds["requirement"].values]
        out = []
        for i in range(ds.sizes["trial"]):
            val = ds["value"].values[i]
            fv, fm = ds["first_run_value"].values[i], ds["first_run_margin"].values[i]
            first = None if np.isnan(fm).all() else [{k: None if np.isnan(fv[j]) else float(fv[j])
                                                       for j, k in enumerate(kinds)}]  # fmt: skip
            out.append({"x": ds["x"].values[i].tolist(), "runs": int(ds["runs"].values[i]), "per_run": first,
                        "first_run_margins": {k: float(fm[j]) for j, k in enumerate(kinds)},
                        "feasible": bool(ds["feasible"].values[i]),
                        "objective": None if np.isnan(ds["objective"].values[i]) else float(ds["objective"].values[i]),
                        "margins": {k: float(ds["margin"].values[i, j]) for j, k in enumerate(kinds)},
                        "values": {k: None if np.isnan(val[j]) else float(val[j]) for j, k in enumerate(kinds)}})
    return out


def requirements_table(req: Any) -> str:
    """The requirements of a file as a Markdown table (what, bound, window)."""
    what = {"torque": "peak $|\\tau_i|$ per joint (N m)", "tracking": "$\\|x_1\\|$ (rad)",
            "observer": "$\\|x - \\hat{x}\\|$", "certified": "final $\\varepsilon$ in the certified window"}
    rows = ["| requirement | measures | bound | window |", "|---|---|---|---|"]
    for q in req.requirements:
        b = (", ".join(f"{fmt(x, digits=6)}" for x in q.bound) if q.bound
             else "LMI evidence, above the sampled $\\varepsilon_{\\min}$")  # fmt: skip
        windowed = q.kind in ("tracking", "observer")
        win = (f"from {fmt(q.settle, 'time')} s, {fmt(q.recovery, 'time')} s to recover after each fault" if windowed
               else "the whole run" if q.kind == "torque" else "the end of the run")  # fmt: skip
        rows.append(f"| {q.kind} | {what[q.kind]} | {b} | {win} |")
    return "\n".join(rows) + "\n"
