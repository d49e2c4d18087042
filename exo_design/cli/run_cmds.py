"""The commands that run designs: simulate, plot, claims, campaign, check, tune."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import ComputationError
from ..io import check_output, check_output_dir, read_input_json
from .common import (
    _STARTED,
    EXIT_NEGATIVE,
    EXIT_OK,
    _counter,
    _int_option,
    _Progress,
)


def _metrics_lines(m: dict) -> list[str]:
    def fmt(x: object, unit: str = "") -> str:
        if x is None:
            return "never"
        if isinstance(x, float):
            return f"{x:.4g}{unit}"
        return f"{x}{unit}"

    from ..sim.results import certified_phrase, premise_phrase, settle_phrase

    rows = [
        ("tracking (the 0.1 mm bound)", settle_phrase(m, "x1")),
        ("max ||x1||, last 5 s", fmt(m["max_x1_last_5s"], " rad")),
        ("switches", f"{m['n_switches']}" + (f" at {', '.join(f'{t:.4g}' for t in m['switch_times'][:6])} s"
                                              if m["switch_times"] else "")),
        ("final eps", f"{m['final_eps']:.4g}: {certified_phrase(m)}"),
        ("peak |tau| per joint", ", ".join(f"{x:.4g}" for x in m["peak_abs_tau"]) + " N m"),
        ("peak observer error ||x - x_hat||", fmt(m["peak_observer_error"])),
        ("estimates", settle_phrase(m, "estimate")),
        ("Assumption 1 (measured)", premise_phrase(m)),
    ]  # fmt: skip
    for f in m["faults"]:
        rows.append((f"fault at {f['fault_time']:g} s", f"re-entry {fmt(f['reentry_time'], ' s')}, max ||x1|| after "
                     f"{f['max_x1_after']:.4g} rad, {f['switches_after']} switch(es) after"))  # fmt: skip

    width = max(len(k) for k, _ in rows)
    return [f"{k:<{width}}  {v}" for k, v in rows]


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..sim import load_scenario, simulate

    scenario = load_scenario(args.scenario, args.set or ())
    if args.out is not None:
        check_output(args.out, field="--out")
        check_output(args.out + ".metrics.json", field="--out")
    design = None
    if args.design:
        from ..design.spec import load_design

        design = load_design(args.design)
    bar = None
    if not args.quiet:
        bar = _Progress(f"simulating {scenario.name}", "s", round(scenario.horizon, 3),
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s simulated [{elapsed}]")

        def progress(t: float, horizon: float) -> None:
            bar.update_to(round(t, 3))
    else:
        progress = None  # type: ignore[assignment]
    from ..sim.envelope import envelope_warning

    note = envelope_warning(scenario, design)
    if note:
        print(note, file=sys.stderr)
    ok = False
    try:
        result = simulate(design=design, scenario=scenario, progress=progress)
        ok = True
    finally:
        if bar is not None:
            bar.close(ok)
    m = dict(result.metrics)
    if result.patient:
        print(f"{'patient on the links':34s} {result.patient}")
        rom = m.get("range_of_motion")
        if rom:
            worst = rom["joints"][rom["joint"] - 1]
            text = (f"inside on every joint (closest: joint {rom['joint']}, {rom['margin']:.3g} rad)" if rom["inside"]
                    else f"LEFT on joint {rom['joint']} by {-rom['margin']:.3g} rad (first at {worst['left_at']:.4g} "
                         "s)")  # fmt: skip
            print(f"{'wearer range of motion (AAOS)':34s} {text}")
    if m.get("joint_ranges"):
        from ..sim.joint_ranges import joint_range_lines

        for line in joint_range_lines(m["joint_ranges"]):
            print(line)
    for line in _metrics_lines(m):
        print(line)
    if args.out is not None:
        for path in result.to_netcdf(args.out):
            print(f"wrote {path}")
    total = time.perf_counter() - _STARTED
    print(f"wall time: integration {m['integration_time']:.3g} s for {m['samples']} samples; simulate() "
          f"{m['wall_time']:.3g} s; the whole command {total:.3g} s")  # fmt: skip
    return EXIT_OK


def _cmd_plot(args: argparse.Namespace) -> int:
    from ..report.plotting import write_figures
    from ..sim import load_result

    check_output_dir(args.out, field="--out")
    result = load_result(args.result)
    paths = write_figures(result, args.out)
    print(f"wrote {len(paths)} files into {args.out}")
    return EXIT_OK


def _cmd_claims(args: argparse.Namespace) -> int:
    from ..report.claims import claims_text, run_claims, to_dict

    if args.json is not None:
        check_output(args.json, field="--json")
    claims, _, _ = run_claims()
    print(claims_text(claims), end="")
    if args.json is not None:
        from ..io import atomic_write_json

        atomic_write_json(args.json, to_dict(claims))
        print(f"wrote {args.json}")
    return EXIT_OK


def _cmd_campaign(args: argparse.Namespace) -> int:
    from ..campaign import check_resumable, check_run_options, load_campaign, run_campaign, write_outputs
    from ..report.campaign_plots import write_campaign_figures

    camp = load_campaign(args.campaign, args.set or ())
    check_run_options(workers=args.workers, scheduler=args.scheduler)
    check_output_dir(args.out, field="--out")
    check_resumable(camp, args.out)
    with _counter(f"campaign {camp.name}", "run", camp.runs, args.quiet) as progress:
        rows = run_campaign(camp, args.out, scheduler=args.scheduler, workers=args.workers, progress=progress)
    paths = write_outputs(rows, args.out, figures=write_campaign_figures)
    summary = read_input_json(Path(args.out, "summary.json"), what="campaign summary")
    print(f"wrote {len(paths)} files into {args.out}")
    if summary["eps_reached"] is None:
        reasons = sorted({str(r.get("reason", ""))[:160] for r in rows})
        raise ComputationError(f"every one of the {summary['runs']} runs failed (the table and summary are written); "
                               f"one reason: {reasons[0]}")  # fmt: skip
    print(f"{summary['runs']} runs, {summary['failed']} failed; {100 * summary['within_bound']:.1f} % within the "
          f"bound over the last 5 s; final eps in [{summary['eps_reached'][0]:.4g}, {summary['eps_reached'][2]:.4g}] "
          f"(eps* {summary['eps_star']:.4g})")  # fmt: skip
    print("worst runs: " + ", ".join(f"{i} ({v:.3g} rad)" for i, v in summary["worst"]))
    return EXIT_OK


def _cmd_check(args: argparse.Namespace) -> int:
    from ..campaign import check_run_options
    from ..check import check_design, check_text
    from ..design.spec import load_design
    from ..requirements import load_requirements

    req = load_requirements(args.requirements)
    design = load_design(args.design)
    runs = _int_option(args.runs, "--runs", 1, 100_000) if args.runs is not None else None
    seed = _int_option(args.seed, "--seed", 0, 2**62) if args.seed is not None else None
    check_run_options(workers=args.workers, scheduler=args.scheduler)
    if args.json is not None:
        check_output(args.json, field="--json")
    from ..check import envelope_note, preflight

    preflight(req, design)  # the requirements, the design and the conditions, before any run is sent out
    note = envelope_note(req, design)
    if note:
        print(note, file=sys.stderr)
    with _counter(f"check {design.name}", "run", runs or req.conditions.runs, args.quiet) as progress:
        res = check_design(req, design, runs=runs, seed=seed, scheduler=args.scheduler, workers=args.workers,
                           progress=progress)  # fmt: skip
    print(check_text(res), end="")
    if args.json is not None:
        from ..io import atomic_write_json

        atomic_write_json(args.json, res.to_dict())
        print(f"wrote {args.json}")
    return EXIT_OK if res.passed else EXIT_NEGATIVE


def _cmd_tune(args: argparse.Namespace) -> int:
    from ..campaign import check_run_options
    from ..report.tune_plots import write_tune_figures
    from ..requirements import load_requirements
    from ..tune import check_tune_folder, preflight_tune, tune

    req = load_requirements(args.requirements, args.set or ())
    check_run_options(workers=args.workers, scheduler=args.scheduler)
    check_tune_folder(req, args.out)
    preflight_tune(req)  # before the progress line and before any candidate is certified or sent out
    with _counter(f"tune {req.name}", "candidate", 1, args.quiet) as progress:
        res = tune(req, args.out, scheduler=args.scheduler, workers=args.workers, progress=progress,
                   figures=write_tune_figures)
    s = res.summary
    print(f"wrote {len(res.paths)} files into {args.out}")
    rate = s["evaluations_per_second"]
    print(f"{s['evaluations']} candidates ({s['feasible_candidates']} feasible) in {s['search_seconds']:.0f} s"
          + (f", {rate:.2f} evaluations/s" if rate else "") + f"; best {s['objective']} "
          f"{s['best']['objective']}" + ("" if s["best"]["feasible"] else " (no candidate met every requirement)"))
    for k, v in s["validation"].items():
        print(f"validation ({k}): {100 * v['fraction']:.1f} % of {v['runs']} held-out runs meet every requirement")
    ok = s["best"]["feasible"] and s["validation"].get("tuned", {}).get("passed", True)
    return EXIT_OK if ok else EXIT_NEGATIVE
