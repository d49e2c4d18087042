"""The report's section on an arm given only as URDF (issue 15): its chain, what n does to the
certificate, and the paper's experiment on it. Tables as Markdown; nothing is computed here that
the model, the certificate or the run does not hold."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..fmt import fmt

__all__ = ["chain_table", "n_table", "run_table"]


def _axis(axis: Any) -> str:
    return "(" + ", ".join(fmt(float(a), "ratio") for a in axis) + ")"


def chain_table(chain: Any) -> str:
    """The moving joints of a chain: name, type, axis, range, the body's mass and rotor inertia."""
    rows = ["| joint | name | type | axis (joint frame) | range | body mass (kg) | Jm G² (kg m²; kg if prismatic) |",
            "|---:|---|---|---|---|---:|---:|"]  # fmt: skip
    for k, i in enumerate(chain.moving, 1):
        b = chain.bodies[i]
        unit = "rad" if b.joint == "revolute" else "m"
        lo, hi = b.range
        rng = "continuous" if not (math.isfinite(lo) and math.isfinite(hi)) else \
            f"[{fmt(lo, 'angle')}, {fmt(hi, 'angle')}] {unit}"  # fmt: skip
        reflected = float(b.motor_inertia * b.gear_ratio**2)
        rows.append(f"| {k} | {b.joint_name} | {b.joint} | {_axis(b.axis)} | {rng} | {fmt(float(b.mass), digits=3)} "
                    f"| {fmt(reflected, digits=3)} |")  # fmt: skip
    fixed = [b.name for b in chain.bodies if b.joint == "fixed"]
    tail = f"\n\nFixed to the chain: {', '.join(fixed)}." if fixed else ""
    notes = "".join(f"\n\n{n[0].upper()}{n[1:]}." for n in chain.findings())
    return "\n".join(rows) + tail + notes


def n_table(certs: dict[str, Any]) -> str:
    """n, sigma, eps* of Lemma 1, the LMI's limit and the verdict of designs side by side."""
    rows = ["| design | n | σ | ε* (Lemma 1) | ε* (LMI) | verdict |", "|---|---:|---:|---:|---:|---|"]
    for name, c in certs.items():
        rows.append(f"| {name} | {c['n_joints']} | {fmt(c['sigma'], digits=4)} | {fmt(c['eps_star'], 'eps')} | "
                    f"{fmt(c['lmi']['eps_star'], 'eps')} | {c['verdict']} |")  # fmt: skip
    return "\n".join(rows)


def run_table(r: Any) -> str:
    """The run's numbers: switches, final eps, the tracking error and the peak torque per joint."""
    m = r.metrics
    peak = np.abs(np.asarray(r.tau)).max(axis=0)
    switches = ", ".join(fmt(s.time, "time") for s in r.switches) or "none"
    return "\n".join([
        "| quantity | value |", "|---|---|",
        f"| switches (s) | {switches} |",
        f"| final ε | {fmt(m['final_eps'], 'eps')} |",
        f"| max ‖x₁‖ (rad; m for the prismatic joint) | {fmt(m['max_x1'], digits=3)} |",
        f"| max ‖x₁‖ over the last 5 s | {fmt(m['max_x1_last_5s'], digits=3)} |",
        f"| peak \\|τ\\| per joint (N m; N) | {', '.join(fmt(float(v), digits=3) for v in peak)} |",
    ])  # fmt: skip
