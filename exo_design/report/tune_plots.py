"""The figures of a tune (:mod:`exo_design.tune`): convergence, the requirement margins, the front."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .plotting import _figure

__all__ = ["fig_convergence", "fig_margins", "fig_front", "write_tune_figures"]


def fig_convergence(summary: dict[str, Any]) -> Any:
    """The best feasible objective and the number of feasible candidates against the evaluations."""
    h = summary["history"]
    fig = _figure(6.4, 3.6)
    ax = fig.add_subplot()
    ev = [x["evaluations"] for x in h]
    best = [np.nan if x["best_feasible"] is None else x["best_feasible"] for x in h]
    ax.plot(ev, best, "o-", color="C0", label=f"best feasible {summary['objective']}")
    ax.set_xlabel("candidates evaluated")
    ax.set_ylabel(f"worst-run {summary['objective']} value")
    if np.isfinite(best).any() and np.nanmin(best) > 0:
        ax.set_yscale("log")
    ax2 = ax.twinx()
    ax2.plot(ev, [x["feasible"] for x in h], "s--", color="C1", label="feasible candidates")
    ax2.set_ylabel("feasible candidates")
    lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def fig_margins(summary: dict[str, Any]) -> Any:
    """Paper against the tuned design on the held-out runs: the worst margin of each requirement over the runs
    (left; >= 0 met in every run) and the fraction of the runs that meet it (right)."""
    val = summary["validation"]
    fig = _figure(9.0, 3.4)
    ax0, ax = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    labels = [r["requirement"] for r in next(iter(val.values()))["table"]] if val else []
    w = 0.38
    for j, (name, v) in enumerate(sorted(val.items(), key=lambda kv: kv[0] != "paper")):
        worst = [max(-1.0, r["worst_margin"]) for r in v["table"]]
        ax0.bar(np.arange(len(worst)) + (j - 0.5) * w, worst, w, label=name)
        frac = [100 * r["fraction"] for r in v["table"]] + [100 * v["fraction"]]
        ax.bar(np.arange(len(frac)) + (j - 0.5) * w, frac, w, label=f"{name} ({v['runs']} runs)")
    ax0.axhline(0.0, color="k", lw=0.8)
    ax0.set_xticks(np.arange(len(labels)), labels)
    ax0.set_ylabel("worst margin over the runs (clipped at -1)")
    ax0.set_ylim(-1.05, 1.05)
    ax0.legend(fontsize=8, loc="lower right")
    ax.axhline(100 * summary["pass_fraction"], color="k", lw=0.8, ls="--", label="required")
    ax.set_xticks(np.arange(len(labels) + 1), [*labels, "every one"])
    ax.set_ylabel("runs meeting it (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=8, loc="lower right")
    return fig


def fig_front(summary: dict[str, Any], trials: list[dict[str, Any]]) -> Any:
    """Peak torque utilisation against the objective's value on the first search run (the same conditions for
    every candidate), for the candidates that meet every other requirement there (the front marked); the
    objective's bound as a line."""
    obj = summary["objective"]
    others = [k for k in summary["best"]["margins"] if k not in (obj, "torque")]
    pts = np.array([(t["per_run"][0][obj], t["per_run"][0].get("torque", np.nan)) for t in trials
                    if t.get("per_run") and all(t["first_run_margins"][k] >= 0 for k in others)
                    and t["per_run"][0].get(obj) is not None and t["per_run"][0].get("torque") is not None]
                   ).reshape(-1, 2)  # fmt: skip
    fig = _figure(8.0, 3.8)
    ax = fig.add_subplot()
    if pts.size:
        ax.scatter(pts[:, 0], pts[:, 1], s=10, color="0.6", label="candidates meeting the other requirements")
        order = np.argsort(pts[:, 0])
        front, low = [], np.inf
        for i in order:
            if pts[i, 1] < low:
                front.append(pts[i])
                low = pts[i, 1]
        f = np.array(front)
        ax.step(f[:, 0], f[:, 1], where="post", color="C3", label="front (non-dominated)")
        ax.set_xscale("log")
    b = summary["best"]
    if b.get("first_run") and b["first_run"].get(obj) is not None and b["first_run"].get("torque") is not None:
        ax.plot([b["first_run"][obj]], [b["first_run"]["torque"]], "*", ms=14, color="C2", label="tuned")
    ax.axhline(1.0, color="k", lw=0.8, ls="--", label="torque bound")
    bound = next((r["bound"] for v in summary["validation"].values() for r in v["table"] if r["requirement"] == obj),
                 None)  # fmt: skip
    if isinstance(bound, (int, float)):
        ax.axvline(bound, color="C0", lw=0.8, ls=":", label=f"{obj} bound")
    if obj == "tracking":
        ax.axvline(1e-4, color="C4", lw=0.8, ls="-.", label="the paper's 0.1 mm (1e-4 rad)")
    ax.set_xlabel(f"{obj} value on the first search run (rad)" if obj == "tracking" else
                  f"{obj} value on the first search run")  # fmt: skip
    ax.set_ylabel("peak |tau| / torque bound (worst joint)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(alpha=0.3)
    return fig


def write_tune_figures(summary: dict[str, Any], trials: list[dict[str, Any]], out: str | Path) -> list[Path]:
    """The three figures as PNG and PDF into ``out``."""
    from ..io import atomic_write_with

    paths = []
    for name, make in (("convergence", lambda: fig_convergence(summary)), ("margins", lambda: fig_margins(summary)),
                       ("front", lambda: fig_front(summary, trials))):  # fmt: skip
        fig = make()
        for ext in ("png", "pdf"):
            path = Path(out) / f"{name}.{ext}"
            atomic_write_with(path, lambda tmp, fig=fig, ext=ext: fig.savefig(tmp, dpi=130, format=ext))
            paths.append(path)
    return paths
