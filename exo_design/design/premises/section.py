"""The certificate's premises section, the plant set's cover, the premise's bound on a run, and its words."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

import numpy as np

from ...fmt import fmt as _fmt
from .region import SAFETY, DerivedPremises, PlantSet, Region


def premises_dict(region: Region, pset: PlantSet) -> dict[str, Any]:
    """The resolved [premises] section of a derived design (its canonical content: conditions applied)."""
    out: dict[str, Any] = {"kind": "derived", **asdict(region), **plant_set_dict(pset)}
    out["q_min"], out["q_max"] = list(region.q_min), list(region.q_max)
    for key in ("torque_max", "qd_joint_max", "qdd_joint_max", "initial_x1_joint"):
        if getattr(region, key) is None:
            del out[key]  # absent: no limits (TOML has no null)
        else:
            out[key] = list(getattr(region, key))
    if region.qddd_max is None:
        del out["qddd_max"]
    if region.range_of_motion is None:
        del out["range_of_motion"]
    del out["rho_min"], out["rho_max"]  # the design's [uncertainty] interval
    if not out["interaction"]:
        del out["interaction"]  # no wearer's torques: absent, as before they existed
    if not out["measurement_max"]:
        del out["measurement_max"]  # exact measurements: absent, as before the field existed
    return out


def premises_section(kind: str, *, c: float, v: float, region: Region | None, pset: PlantSet | None,
                     derived: DerivedPremises | None) -> dict[str, Any]:  # fmt: skip
    """The certificate's ``premises`` section: what the verdict rests on."""
    if kind == "assumed":
        return {"kind": "assumed", "c": c, "v": v, "gamma": 0.0,
                "form": "||delta|| <= c (||x1|| + ||x2||) + v (Assumption 1), typed into the design",
                "checked_against_plant": False}  # fmt: skip
    assert derived is not None and region is not None and pset is not None
    return {"kind": "derived", "c": derived.c, "v": derived.v, "gamma": derived.gamma,
            "form": "||delta|| <= c (||x1|| + ||x2||) + v + gamma ||u||, for every plant of the plant set over the "
                    "region (exo_design.design.premises)",
            "checked_against_plant": True, "region": asdict(region), "plant_set": plant_set_dict(pset),
            "evidence": {"terms": dict(derived.terms), "grid": dict(derived.grid), "safety": SAFETY}}  # fmt: skip


def plant_set_dict(pset: PlantSet) -> dict[str, Any]:
    """The plant set as the certificate records it (a population in the feasibility check as its table; absent
    without one, as before it existed)."""
    out = asdict(pset)
    if not pset.step_after:
        del out["step_after"]  # any time: the plant set as recorded before the field existed
    if pset.feasibility_wearers is None:
        del out["feasibility_wearers"]
    else:
        from .wearers import population_doc

        out["feasibility_wearers"] = population_doc(pset.feasibility_wearers)
    return out


def covers_plant(section: Mapping[str, Any], *, plant_form: str, controller_form: str,
                 constants: Mapping[str, float]) -> bool:
    """Whether a derived premise's plant set holds this plant: the same model forms, every constant within
    nominal +- tolerance x its tabulated half-width (relative slack 1e-12). Assumed premises cover every plant."""
    if section["kind"] != "derived":
        return True
    ps = section["plant_set"]
    if plant_form != ps["plant"] or controller_form != ps["controller"]:
        return False
    from ...parameters import load_parameters

    table = load_parameters(which="corrected")
    for name, x in constants.items():
        if name not in table.nominal:
            return False
        half = float(ps["tolerance"]) * table.tolerance[name]
        if abs(x - table.nominal[name]) > half + 1e-12 * max(1.0, abs(table.nominal[name])):
            return False
    return True


def premise_bound(section: Mapping[str, Any], *, x1: np.ndarray, x2: np.ndarray, e2: np.ndarray, u: np.ndarray,
                  q: np.ndarray, qd_d: np.ndarray, qdd_d: np.ndarray, rho: np.ndarray, friction: np.ndarray,
                  clipped: np.ndarray, interaction: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """The premise's bound on ||delta|| at each sample (rad/s^2); NaN where a derived premise does not apply.

    Arrays are (samples, n) (``clipped``: (samples,) bool, the torque at a limit). Derived premises
    apply where q is in the box, the reference's rate and acceleration and the errors within their
    bounds, rho the same on every joint and in the interval, the friction and the wearer's torques
    (``interaction``, N m) within their levels and the torque inside its limits.
    """
    nx = np.linalg.norm(x1, axis=1) + np.linalg.norm(x2, axis=1)
    c, v, g = float(section["c"]), float(section["v"]), float(section.get("gamma", 0.0))
    bound = c * nx + v + g * np.linalg.norm(u, axis=1)
    if section["kind"] != "derived":
        return bound
    reg, ps = section["region"], section["plant_set"]
    tol = 1e-9
    inside = ((q >= np.asarray(reg["q_min"]) - tol).all(axis=1) & (q <= np.asarray(reg["q_max"]) + tol).all(axis=1)
              & (np.linalg.norm(qd_d, axis=1) <= reg["qd_max"] * (1 + tol))
              & (np.linalg.norm(qdd_d, axis=1) <= reg["qdd_max"] * (1 + tol))
              & (np.linalg.norm(x2, axis=1) <= reg["x2_max"]) & (np.linalg.norm(e2, axis=1) <= reg["e2_max"])
              & (np.ptp(rho, axis=1) <= tol) & (rho[:, 0] >= ps["rho_min"] - tol) & (rho[:, 0] <= ps["rho_max"] + tol)
              & (np.abs(friction) <= ps["friction"] + tol).all(axis=1) & ~clipped)  # fmt: skip
    if interaction is not None:
        inside &= (np.abs(interaction) <= float(ps.get("interaction", 0.0)) + tol).all(axis=1)
    return np.where(inside, bound, np.nan)


def rests_on(cert: Mapping[str, Any]) -> str:
    """One sentence: what the certificate's verdict rests on (premises) and what it guarantees (x1_bound)."""
    p, g = cert["premises"], cert.get("guarantee") or {}
    consts = f"c = {_fmt(p['c'], digits=3)}, v = {_fmt(p['v'], digits=3)}"
    if p["kind"] == "derived":
        ps = p["plant_set"]
        wearer = f", the wearer's torques up to {_fmt(ps['interaction'])} N m" if ps.get("interaction") else ""
        text = (f"premises derived for a plant set (form {ps['plant']}, constants within {_fmt(ps['tolerance'])} x "
                f"their Table 1-2 tolerance, ρ in the design's interval, friction up to {_fmt(ps['friction'])} N m"
                f"{wearer}) "
                f"over a region: {consts}, γ = {_fmt(p['gamma'], digits=3)}")  # fmt: skip
    else:
        text = f"premises assumed ({consts} typed into the design, not checked against a plant)"
    if g.get("x1_bound") is not None:
        text += f"; guaranteed ‖x₁‖ ≤ {_fmt(g['x1_bound'], digits=3)} rad after the last switch"
        if g.get("ratio") is not None:
            text += f" ({_fmt(g['ratio'], digits=3)} times the simulated worst case of the linear loop)"
        if g.get("invariant") is not None:
            text += "; the guaranteed set " + ("stays inside the region" if g["invariant"] else
                                               "leaves the region (no guarantee on the plant)")  # fmt: skip
    return text + "."
