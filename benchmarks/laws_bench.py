"""Issue 43's benchmark (``benchmarks/run.py --only laws``): each baseline's shipped design simulating ``clinical``,
beside the paper's law (clinical-tuned) on the same scenario; the target is within 1.5 times its time."""

from __future__ import annotations

import statistics
import time


def bench_laws(quick: bool) -> list[dict]:
    """Issue 43: each baseline's shipped design simulating ``clinical``, beside the paper's law (clinical-tuned).

    The laws run in rounds, each law once a round (the order turned by one each round), and each time is the median
    of its rounds. This machine's speed drifts by half over seconds (the paper's law took 0.08 s in one block of runs
    and 0.13 s in the next). Timed in a block of its own, each law carried that drift into its ratio: Slotine-Li
    measured 0.99 to 1.87 times the paper's law over five runs of the benchmark. In rounds it measured 1.10 to 1.18
    times over three."""
    from exo_design import load_design
    from exo_design.report.laws import LAW_DESIGNS
    from exo_design.sim import load_scenario, simulate

    sc = load_scenario("clinical")
    rounds = 3 if quick else 9
    designs = {label: load_design(name) for label, name in LAW_DESIGNS.items()}
    for d in designs.values():
        simulate(scenario=sc, design=d)  # compiled and certified before any is timed
    labels = list(designs)
    times: dict[str, list[float]] = {label: [] for label in labels}
    for r in range(rounds):
        for label in labels[r % len(labels):] + labels[: r % len(labels)]:
            t0 = time.perf_counter()
            simulate(scenario=sc, design=designs[label])
            times[label].append(time.perf_counter() - t0)
    med = {label: statistics.median(v) for label, v in times.items()}
    paper = labels[0]
    return [{"name": f"simulate 'clinical' with {LAW_DESIGNS[label]} ({label})", "unit": "s", "value": med[label],
             "baseline": med[paper], "target": float("inf"), "ratio_target": 1 / 1.5,
             "baseline_name": f"the paper's law ({LAW_DESIGNS[paper]}) on the same scenario, in the same rounds"}
            for label in labels[1:]]  # fmt: skip
