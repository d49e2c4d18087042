"""The report's section on an arm given only as URDF (issue 15): its chain, what n does to the
certificate, and the paper's experiment on it. Tables as Markdown; nothing is computed here that
the model, the certificate or the run does not hold."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from ..fmt import fmt

__all__ = ["chain_table", "n_table", "run_table", "scaling_table"]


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


def scaling_table(rows: list[dict[str, float]]) -> str:
    """The recursive dynamics' cost per n (:func:`~exo_design.model.examples.scaling_rows`), with the slopes of
    log(cost) against log(n) and the cost each joint adds (operations of ABA per added joint)."""
    from ..model.examples import slope

    out = ["| n | ABA (operations) | RNEA (operations) | M (operations) | ABA (µs per call) | RNEA (µs per call) |",
           "|---:|---:|---:|---:|---:|---:|"]  # fmt: skip
    for r in rows:
        out.append(f"| {r['n']} | {r['ops_aba']} | {r['ops_rnea']} | {r['ops_inertia']} | "
                   f"{fmt(r['time_aba'] * 1e6, digits=3)} | {fmt(r['time_rnea'] * 1e6, digits=3)} |")  # fmt: skip
    per = [(b["ops_aba"] - a["ops_aba"]) / (b["n"] - a["n"]) for a, b in itertools.pairwise(rows)]
    out.append("")
    out.append(f"Times in casadi's virtual machine. Slopes of log(cost) against log(n): ABA operations "
               f"{slope(rows, 'ops_aba'):.2f}, RNEA operations "
               f"{slope(rows, 'ops_rnea'):.2f}, M {slope(rows, 'ops_inertia'):.2f} (n RNEA passes: O(n²)); ABA time "
               f"{slope(rows, 'time_aba'):.2f}, RNEA time {slope(rows, 'time_rnea'):.2f}. Each added joint costs ABA "
               f"{min(per):.0f} to {max(per):.0f} operations: linear in n, as the algorithm is.")  # fmt: skip
    return "\n".join(out)
