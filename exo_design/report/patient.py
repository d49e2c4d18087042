"""The report's section on the patient (issue 33): what a wearer costs the joints, for which wearers the design
holds in simulation and what its certificate covers, and tracking under a spastic catch.

Every number comes from the package's models and runs: the loaded plant is :func:`exo_design.patient.wearing`
of the clinical scenario's plant, the runs are :func:`exo_design.sim.simulate` of the clinical scenario with the
wearer strapped to the links (``[patient]``), the catch is an ``[[interaction]]`` row of kind ``spasticity``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..fmt import fmt

__all__ = ["WEARERS", "POPULATION", "needed_torques", "needed_table", "needed_figure", "population_need",
           "drive_sizing", "population_table", "wearer_runs", "envelope_table", "spastic_runs", "spastic_figure",
           "SPASTIC_CATCH"]  # fmt: skip

#: The wearers the section reviews: (body mass kg, stature m, sex), from a light woman to a heavy man.
WEARERS = ((45.0, 1.55, "female"), (60.0, 1.63, "female"), (75.0, 1.75, "male"), (90.0, 1.80, "male"),
           (105.0, 1.85, "male"), (120.0, 1.90, "male"))  # fmt: skip
#: Issue 33's population: body mass (kg) and stature (m) ranges, drawn uniformly, and the sexes, drawn evenly.
POPULATION = {"body_mass": (45.0, 120.0), "stature": (1.50, 1.95), "sex": ("female", "male")}
#: The spastic catch of the section: the elbow resists beyond 0.2 rad/s, four times as hard near 1 rad.
SPASTIC_CATCH = {"gain": (0.0, 0.0, 8.0, 0.0, 0.0), "threshold": (0.0, 0.0, 0.2, 0.0, 0.0),
                 "catch_angle": (0.0, 0.0, 1.0, 0.0, 0.0), "catch_width": 0.1, "catch_gain": 3.0}  # fmt: skip


def _patient(w: tuple[float, float, str]) -> Any:
    from ..patient import Patient

    return Patient(body_mass=w[0], stature=w[1], sex=w[2])


def _exact_torque(model: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """|M(q) qdd + C(q, qd) qd + G(q)| at each sample (rows; N m): the torque following the samples exactly takes."""
    return np.abs(np.einsum("kij,kj->ki", model.inertia(q), qdd) + np.einsum("kij,kj->ki", model.coriolis(q, qd), qd)
                  + model.gravload(q))  # fmt: skip


def needed_torques(wearers: tuple = WEARERS, *, scenario: str = "clinical", samples: int = 701) -> list[dict]:
    """Per wearer (and the bare arm first), the largest |M qdd_d + C qd_d + G| along the scenario's reference on
    its plant carrying the wearer (N m per joint): what following the reference exactly takes, before a fault."""
    from ..patient import wearing
    from ..sim.hybrid import bare_plant
    from ..sim.reference import reference_values
    from ..sim.scenario import load_scenario

    sc = load_scenario(scenario)
    base = bare_plant(sc)  # the arm alone: the scenario's own wearer is not added to the drawn one
    end = max(sc.reference.times) if sc.reference.times else sc.horizon
    q, qd, qdd = reference_values(sc.reference, np.linspace(0.0, end, samples))
    out = []
    for w in (None, *wearers):
        model = base if w is None else wearing(base, _patient(w))
        out.append({"wearer": "none" if w is None else _patient(w).label(), "body_mass": 0.0 if w is None else w[0],
                    "need": _exact_torque(model, q, qd, qdd).max(axis=0)})  # fmt: skip
    return out


def population_need(bounds: tuple[float, ...], *, population: dict = POPULATION,
                    rho: tuple[float, float] = (0.75, 0.95), fault_time: tuple[float, float] = (4.0, 6.0),
                    draws: int = 300, seed: int = 2026, scenario: str = "clinical", sets: tuple[str, ...] = (),
                    samples: int = 701) -> dict[str, Any]:  # fmt: skip
    """Wearers and faults drawn as a campaign draws them (uniform body mass, stature, rho and fault time; the sex
    evenly), and for each the torque following the scenario's reference exactly takes on the nominal plant carrying
    the wearer: |M qdd_d + C qd_d + G| as is before the fault and divided by rho after it (N m per joint). A draw
    whose need exceeds ``bounds`` on a joint cannot be served by any controller within them.

    Returns
    -------
    dict
        ``draws`` (per draw: ``patient``, ``rho``, ``fault_time``, ``need``, ``over``), ``fraction`` (per joint, the
        share of draws over the bound), ``any`` (over on some joint), ``strata`` (per sex and body-mass band, the share
        the bounds serve, as :func:`exo_design.patient.population.patient_strata`) and the inputs.
    """
    from ..patient import Patient, wearing
    from ..patient.population import patient_strata
    from ..sim.hybrid import bare_plant
    from ..sim.reference import reference_values
    from ..sim.scenario import load_scenario

    sc = load_scenario(scenario, list(sets))
    base = bare_plant(sc)  # the arm alone: the scenario's own wearer is not added to the drawn one
    end = max(sc.reference.times) if sc.reference.times else sc.horizon
    t = np.linspace(0.0, end, samples)
    q, qd, qdd = reference_values(sc.reference, t)
    rng = np.random.default_rng(seed)
    limit = np.asarray(bounds, dtype=float)
    rows = []
    for _ in range(draws):
        who = Patient(body_mass=float(rng.uniform(*population["body_mass"])),
                      stature=float(rng.uniform(*population["stature"])),
                      sex=str(population["sex"][rng.integers(len(population["sex"]))]))  # fmt: skip
        r, tf = float(rng.uniform(*rho)), float(rng.uniform(*fault_time))
        tau = _exact_torque(wearing(base, who), q, qd, qdd)
        before, after = tau[t < tf], tau[t >= tf]
        b, a = before.max(axis=0, initial=0.0), after.max(axis=0, initial=0.0)
        need = np.maximum(b, a / r)
        rows.append({"patient": {"body_mass": who.body_mass, "stature": who.stature, "sex": who.sex}, "rho": r,
                     "fault_time": tf, "need": need.tolist(), "over": (need > limit).tolist(),
                     "before": b.tolist(), "after": a.tolist()})  # fmt: skip
    over = np.array([row["over"] for row in rows], dtype=bool).reshape(len(rows), limit.size)
    strata = patient_strata({"inputs": {"patient": row["patient"]}, "meets": not any(row["over"])} for row in rows)
    return {"draws": rows, "fraction": over.mean(axis=0).tolist(), "any": float(over.any(axis=1).mean()),
            "strata": strata, "bounds": limit.tolist(), "rho": list(rho), "fault_time": list(fault_time),
            "population": {k: list(v) for k, v in population.items()}, "seed": seed, "scenario": scenario}


def drive_sizing(ratings: tuple[float, ...], *, rhos: tuple[float, ...] = (0.75, 0.6), draws: int = 300,
                 seed: int = 2026, scenario: str = "clinical", sets: tuple[str, ...] = ()) -> dict[str, Any]:
    """Why the clinical drives are rated as they are (issue 41, item 3): for each loss ``rho``, the largest torque
    following the scenario's reference exactly takes over :data:`POPULATION`'s wearers (:func:`population_need`
    with rho fixed, the fault time drawn in [4, 6] s; N m per joint), and the share of each rating it leaves for the
    feedback, 1 - need / rating.

    Returns
    -------
    dict
        ``ratings``, and per rho (keys "0.75", ...) ``need`` (per joint, N m) and ``room`` (per joint, a fraction).
    """
    out: dict[str, Any] = {"ratings": [float(x) for x in ratings], "draws": draws, "seed": seed}
    # one pass: a draw's need at any rho is max(before, after / rho), the same wearers and fault times for every rho
    res = population_need(tuple(ratings), rho=(rhos[0], rhos[0]), draws=draws, seed=seed, scenario=scenario,
                          sets=sets)  # fmt: skip
    before = np.array([d["before"] for d in res["draws"]])
    after = np.array([d["after"] for d in res["draws"]])
    for r in rhos:
        need = np.maximum(before, after / r).max(axis=0)
        out[f"{r:g}"] = {"need": need.tolist(), "room": (1.0 - need / np.asarray(ratings, dtype=float)).tolist()}
    return out


def population_table(res: dict[str, Any]) -> str:
    """Per stratum of sex and body mass, the share of drawn wearers the bounds serve, and the share over each
    joint's bound over all draws."""
    lines = ["| stratum | draws | served by the bounds |", "|---|---:|---:|"]
    for s in res["strata"]:
        lines.append(f"| {s['stratum']} | {s['runs']} | {fmt(100 * s['fraction'], digits=3)} % |")
    over = ", ".join(f"joint {j + 1} {fmt(100 * f, digits=3)} %" for j, f in enumerate(res["fraction"]) if f > 0)
    lines.append(f"| all | {len(res['draws'])} | {fmt(100 * (1 - res['any']), digits=3)} % (over: {over or 'none'}) |")
    return "\n".join(lines)


def needed_table(rows: list[dict], limits: tuple[float, ...], rho: float) -> str:
    """The needed torque per joint, fault-free and after a loss to ``rho`` (need / rho), against the limits."""
    joints = " | ".join(f"joint {j + 1}" for j in range(len(limits)))
    head = f"| wearer (N m: fault-free / after the loss) | {joints} |"
    lines = [head, "|---|" + "---:|" * len(limits)]
    for r in rows:
        cells = []
        for j, lim in enumerate(limits):
            a, b = r["need"][j], r["need"][j] / rho
            mark = " (over)" if b > lim else ""
            cells.append(f"{fmt(a, digits=3)} / {fmt(b, digits=3)}{mark}")
        lines.append(f"| {r['wearer']} | " + " | ".join(cells) + " |")
    lines.append("| limit | " + " | ".join(fmt(x, digits=3) for x in limits) + " |")
    return "\n".join(lines)


def needed_figure(rows: list[dict], limits: tuple[float, ...], rho: float, joints: tuple[int, ...] = (2, 3, 5)) -> Any:
    """The needed torque of ``joints`` against body mass, fault-free and after the loss, with the limits."""
    from matplotlib.figure import Figure

    worn = [r for r in rows if r["body_mass"] > 0]
    m = np.array([r["body_mass"] for r in worn])
    fig = Figure(figsize=(9.0, 2.8), layout="constrained")  # no pyplot state: shown once, by review.show
    axes = fig.subplots(1, len(joints))
    for ax, j in zip(np.atleast_1d(axes), joints, strict=True):
        need = np.array([r["need"][j - 1] for r in worn])
        ax.plot(m, need, "o-", label="fault-free")
        ax.plot(m, need / rho, "s--", label=f"after the loss (ρ = {rho:g})")
        ax.axhline(rows[0]["need"][j - 1], color="0.6", lw=0.8, label="bare arm")
        ax.axhline(limits[j - 1], color="C3", lw=1.0, label="limit")
        ax.set_xlabel("body mass (kg)")
        ax.set_ylabel(f"joint {j} (N m)")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    return fig


def wearer_runs(design: Any, wearers: tuple = WEARERS, *, fast: bool = False) -> dict[str, Any]:
    """The clinical scenario with each wearer on the links (its full horizon, or 6 s when ``fast``)."""
    from ..sim import simulate
    from ..sim.scenario import load_scenario

    out = {}
    for w in wearers:
        sets = [f"patient.body_mass={w[0]}", f"patient.stature={w[1]}", f'patient.sex="{w[2]}"']
        if fast:
            sets.append("horizon=6.0")
        out[_patient(w).label()] = simulate(design=design, scenario=load_scenario("clinical", sets), compile_c=not fast)
    return out


def envelope_table(runs: dict[str, Any], cert: Any, *, bound: float = 1e-2, settle: float = 1.0) -> str:
    """Per wearer: the peak torque against the limits, ||x1|| from ``settle`` on against ``bound`` (the clinical
    requirements' tracking), the wearer's ranges of motion, and what the certificate covers."""
    from ..sim.scenario import load_scenario

    limits = load_scenario("clinical").torque_limits
    prem = cert["premises"]
    covered = ("no: the premises are assumed (typed into the design)" if prem["kind"] != "derived" else
               "no: the premises' plant set holds the arm's constants, not a wearer's load")  # fmt: skip
    lines = ["| wearer | peak torque / limit (worst joint) | max ‖x₁‖ after 1 s (rad) | within 1e-2 | "
             "ranges of motion |", "|---|---:|---:|:---:|---|"]  # fmt: skip
    for label, r in runs.items():
        use = np.abs(r.tau).max(axis=0) / np.asarray(limits)
        j = int(np.argmax(use))
        x1 = float(np.linalg.norm(r.x1[r.t >= settle], axis=1).max())
        rom = r.metrics.get("range_of_motion") or {}
        inside = "inside" if rom.get("inside") else f"left on joint {rom.get('joint')}"
        lines.append(f"| {label} | {fmt(use[j], digits=3)} (joint {j + 1}) | {fmt(x1, digits=3)} | "
                     f"{'yes' if x1 <= bound and use.max() < 1.0 else 'no'} | {inside} |")  # fmt: skip
    lines.append("")
    lines.append(f"Certified for a wearer: {covered}.")
    return "\n".join(lines)


def spastic_runs(design: Any, *, fast: bool = False) -> tuple[Any, Any]:
    """The clinical scenario without and with the section's spastic catch at the elbow (:data:`SPASTIC_CATCH`)."""
    from ..patient.torques import Interaction
    from ..sim import simulate
    from ..sim.scenario import load_scenario

    sc = load_scenario("clinical", ["horizon=6.0"] if fast else [])
    catch = Interaction(kind="spasticity", **SPASTIC_CATCH)
    bare = simulate(design=design, scenario=sc, compile_c=not fast)
    spastic = simulate(design=design, scenario=dataclasses.replace(sc, interactions=(catch,)), compile_c=not fast)
    return bare, spastic


def spastic_figure(bare: Any, spastic: Any) -> Any:
    """||x1|| without and with the catch, and the elbow's resistance and drive torque."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 4.2), layout="constrained")
    a, b = fig.subplots(2, 1, sharex=True)
    a.semilogy(bare.t, np.linalg.norm(bare.x1, axis=1) + 1e-12, label="no catch")
    a.semilogy(spastic.t, np.linalg.norm(spastic.x1, axis=1) + 1e-12, label="spastic catch at the elbow")
    a.set_ylim(bottom=1e-6)
    a.set_ylabel("‖x₁‖ (rad)")
    a.legend(fontsize=7)
    b.plot(spastic.t, spastic.interaction[:, 2], label="the wearer's resistance τ_h,3")
    b.plot(spastic.t, spastic.tau[:, 2], label="the elbow's drive τ₃")
    b.plot(bare.t, bare.tau[:, 2], color="0.6", lw=0.8, label="the drive without the catch")
    b.set_xlabel("t (s)")
    b.set_ylabel("N m")
    b.legend(fontsize=7)
    return fig
