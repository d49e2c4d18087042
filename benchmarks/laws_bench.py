"""Issue 43's benchmark (``benchmarks/run.py --only laws``): each baseline's shipped design simulating ``clinical``,
beside the paper's law (clinical-tuned) on the same scenario; the target is within 1.5 times its time."""

from __future__ import annotations

from collections.abc import Callable


def bench_laws(quick: bool, median_time: Callable[..., float]) -> list[dict]:
    """Issue 43: each baseline's shipped design simulating ``clinical``, beside the paper's law (clinical-tuned)."""
    from exo_design import load_design
    from exo_design.report.laws import LAW_DESIGNS
    from exo_design.sim import load_scenario, simulate

    sc = load_scenario("clinical")
    reps = 3 if quick else 7
    times = {}
    for label, name in LAW_DESIGNS.items():
        d = load_design(name)
        simulate(scenario=sc, design=d)
        times[label] = (name, median_time(lambda d=d: simulate(scenario=sc, design=d), number=1, repeat=reps))
    paper_name, t_paper = next(iter(times.values()))
    return [{"name": f"simulate 'clinical' with {name} ({label})", "unit": "s", "value": t, "baseline": t_paper,
             "baseline_name": f"the paper's law ({paper_name}) on the same scenario", "target": float("inf"),
             "ratio_target": 1 / 1.5} for label, (name, t) in list(times.items())[1:]]  # fmt: skip
