"""The ``exo-design`` command line.

Exit codes (also in the README and docs/guide/command-line.md):

* 0  success;
* 1  the command ran and its verdict is negative (certification and verification commands);
* 2  invalid input: a bad file, field or argument, named in one line on standard error;
* 3  a computation failed (named in one line);
* 4  an internal error (a bug: one line, and the traceback with ``EXO_DESIGN_DEBUG=1``);
* 130  interrupted by SIGINT (Ctrl-C) or SIGTERM; temporary files are removed, nothing
  half-written is left.

An output path that cannot be written (``--out``, ``--json``, ``--markdown``) is refused with
exit 2 before any work; standard output closed by its reader (a pipe into ``head``) is exit 2
too, in one line.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from .errors import ComputationError, ConfigError, ExoDesignError
from .io import check_output, check_output_dir, read_input_json
from .version import __version__

__all__ = ["main"]

_STARTED = time.perf_counter()  # the command's start, for the total wall time simulate prints

EXIT_OK, EXIT_NEGATIVE, EXIT_INPUT, EXIT_COMPUTE, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def _vector(text: str) -> list[float]:
    """Parse comma-separated numbers, one per joint (no evaluation of expressions; the command
    checks the count against its model)."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, found {text!r}") from None
    if not 1 <= len(values) <= 64 or not all(abs(v) < float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"expected 1 to 64 finite comma-separated numbers, found {text!r}")
    return values


def _cmd_parameters(args: argparse.Namespace) -> int:
    from .parameters import load_parameters
    from .report.tables import constants_table

    if args.json is not None:
        check_output(args.json, field="--json")
    params = load_parameters(args.file, which=args.which)
    if args.json is not None:
        from .io import atomic_write_json

        atomic_write_json(
            args.json,
            {"source": params.source, "which": params.which, "nominal": dict(params.nominal),
             "tolerance": dict(params.tolerance), "notes": list(params.notes)},
        )  # fmt: skip
    if args.which == "corrected":
        print(constants_table(params).to_markdown())
    else:
        for name in params.names:
            print(f"{name:>5} = {params[name]: .6g} +- {params.tolerance[name]:.6g}")
    for note in params.notes:
        print(f"note: {note}")
    return EXIT_OK


def _cmd_model(args: argparse.Namespace) -> int:
    import numpy as np

    from .model import build_model
    from .model.validity import check_finite, check_inertia
    from .parameters import load_parameters

    params = None
    if args.params:
        params = load_parameters(args.params, which="printed" if args.form == "printed" else "corrected")
    engine = {"engine": args.engine} if args.form == "links" else {}
    if args.engine is not None and args.form != "links":
        raise ConfigError(f"the engine is chosen for the form links only, not {args.form!r}", key="--engine")
    if args.links or args.tip or args.lock:
        model = build_model(args.form, params, links=args.links, tip=args.tip, locked=tuple(args.lock or ()),
                            **engine)  # fmt: skip
    else:
        model = build_model(args.form, params, **engine)
    n = model.n_joints
    for name in ("q", "qd"):
        given = getattr(args, name)
        if given is not None and len(given) != n:
            raise ConfigError(f"expected {n} numbers (the model has {n} joints), found {len(given)}", key=f"--{name}")
    q = np.asarray(args.q) if args.q is not None else np.resize([0.5, 0.4, -0.9, 0.6, -0.7], n)
    qd = np.asarray(args.qd) if args.qd is not None else np.resize([0.3, -0.2, 0.5, 0.1, -0.4], n)
    if args.params:
        check_inertia(model, file=args.params, key="constants", extra=[q])
    with np.errstate(all="ignore"):
        values = {"M(q)": model.inertia(q), "C(q, qd) qd": model.coriolis(q, qd) @ qd, "G(q)": model.gravload(q),
                  "kinetic energy": model.kinetic(q, qd)}  # fmt: skip
        if model.has_potential:
            values["total energy"] = model.energy(q, qd)
    check_finite(values, what=f"form {model.form!r} at q = {q.tolist()}", file=args.params, key="--q, --qd")
    with np.printoptions(precision=6, suppress=True, linewidth=120):
        print(f"form {model.form!r}: {model.description}")
        if model.links is not None:
            from .model.chain import chain_of

            for note in chain_of(model.links).findings():
                print(f"note: {note}")
        print(f"q  = {q} rad\nqd = {qd} rad/s")
        print(f"M(q) [kg m^2] =\n{values['M(q)']}")
        print(f"C(q, qd) qd [N m] = {values['C(q, qd) qd']}")
        print(f"G(q) [N m] = {values['G(q)']}")
        print(f"kinetic energy [J] = {float(values['kinetic energy']):.6g}")
        if model.has_potential:
            print(f"total energy [J] = {float(values['total energy']):.6g}")
    return EXIT_OK


#: The file kinds ``exo-design schema`` describes (those of :data:`exo_design.formats.KINDS`; a test holds them
#: equal, so that the parser does not import the loaders to build its choices).
SCHEMA_KINDS = ("design", "scenario", "campaign", "requirements", "certificate")


def _cmd_schema(args: argparse.Namespace) -> int:

    from .formats import schema

    print(json.dumps(schema(args.kind), indent=2))
    return EXIT_OK


def _cmd_tables(args: argparse.Namespace) -> int:
    from .report.tables import write_model_tables

    if not 2 <= args.grid <= 1001:
        raise ConfigError(f"expected points per axis in [2, 1001], found {args.grid}", key="--grid")
    check_output_dir(args.out, field="--out")
    for path in write_model_tables(args.out, n_grid=args.grid):
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_audit(args: argparse.Namespace) -> int:
    from .audit import run_audit
    from .audit.render import summary_lines, write_report

    for path, field in ((args.json, "--json"), (args.markdown, "--markdown")):
        if path:
            check_output(path, field=field)
    report = run_audit(args.links, tip=args.tip, locked=tuple(args.lock or ()))
    for line in summary_lines(report):
        print(line)
    for path in write_report(report, json_path=args.json, markdown_path=args.markdown):
        print(f"wrote {path}")
    return EXIT_OK


def _lmi_summary(lmi: dict) -> str:
    if lmi["eps_star"] is None:
        return "none (the LMI verified at no eps of its scan)"
    ev = {e["eps"]: e for e in lmi["evidence"]}
    margin = ev[lmi["eps_star"]]["margin"] if lmi["eps_star"] in ev else float("nan")
    return (f"{lmi['eps_star']:.6g} (to {lmi['resolution']:g} relative; evidence margin {margin:.2g}; "
            f"{len(lmi['failures'])} solver failure(s) recorded)")  # an infeasible point is an answer, not a failure


def _sampled_summary(sm: dict) -> str:
    rate = f"{sm['sample_rate']:g} Hz ({sm['rate_from']}), delay {sm['delay']}, {sm['observer']} observer"
    low = "stable for every eps scanned" if sm["eps_min"] is None else f"eps_min = {sm['eps_min']:.4g}"
    window = "empty" if sm["window"] is None else f"({sm['window'][0]:.4g}, {sm['window'][1]:.6g})"
    return f"{rate}: {low}; certified eps window {window}"


def _certificate_summary(cert: object) -> list[str]:
    from .design.certificate.safe_set import safe_set_words
    from .design.premises import rests_on
    from .design.premises.feasibility import feasibility_words

    d = cert.to_dict()  # type: ignore[attr-defined]
    g, nm, sw, lc = d["gains"], d["norms"], d["switching"], d["linear_check"]
    eps = "unbounded" if d["eps_star"] is None else f"{d['eps_star']:.6g}"
    cf = "unbounded" if d["eps_star_closed_form"] is None else f"{d['eps_star_closed_form']:.6g}"
    lin = ("stable for every eps scanned" if lc["eps_max_stable"] is None
           else f"stable up to eps = {lc['eps_max_stable']:.6g}")  # fmt: skip
    rows = [
        ("design", f"{d['design']['about']['name']} ({d['source']})"),
        ("gains", f"k1 = {g['k1']:.6g}, k2 = {g['k2']:.6g}, l1 = {g['l1']:.6g}, l2 = {g['l2']:.6g}"),
        ("norms", f"||P_K|| = {nm['P_K']:.6g}, ||P_L|| = {nm['P_L']:.6g}, ||K|| = ||BK|| = {nm['K']:.6g}"),
        ("M, m", f"{d['M']:.6g}, {d['m']:.6g}"),
        ("sigma", f"{d['sigma']:.6g}"),
        ("Lyapunov residual", f"{d['lyapunov_residual']:.3g}"),
        ("eps* (casadi)", eps),
        ("eps* (closed form)", f"{cf} (relative difference {d['eps_star_relative_difference']:.2g})"),
        ("worst case", f"rho = {d['worst_rho']:.6g}, c' = {d['worst_c']:.6g}"),
        ("d", f"{d['d']:.6g}" + (" (optimised" + (", at a bound)" if d["d_at_bound"] else ")") if d["d_optimized"]
                                 else "")),
        ("switching", f"theta0 = {sw['theta0']:.6g}; eps < eps* after {sw['switches_to_certified']} switch(es); "
                      f"dead zone 2 M varsigma = {sw['dead_zone_constant']:.6g}"),
        ("linear closed loop", lin),
        ("eps*_LMI", _lmi_summary(d["lmi"])),
        ("LMI switching", "-" if d["lmi"]["switches_to_certified"] is None
         else f"eps certified by the LMI after {d['lmi']['switches_to_certified']} switch(es)"),
        ("sampled loop", _sampled_summary(d["sampled"])),
        ("operating eps", "-" if d["operating_eps"] is None else f"{d['operating_eps']:g}"),
        ("verdicts", f"Lemma 1: {d['verdicts']['lemma1']}; LMI: {d['verdicts']['lmi']}"),
        ("premises", rests_on(d)),
        ("guarantee", _guarantee_summary(d.get("guarantee"))),
        ("feasibility", feasibility_words(d.get("feasibility"))),
        ("safe set", safe_set_words(d.get("safe_set"))),
        ("verdict", f"{d['verdict'].upper()} (by {'the LMI' if d['certified_by'] == 'lmi' else 'Lemma 1'}, "
                    f"[check] by): {d['verdict_text']}"),
    ]  # fmt: skip
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines += [f"{'':<{width}}  - {r}" for r in d["reasons"]]
    return lines


def _guarantee_summary(g: dict | None) -> str:
    """Per eps of the supervisor's path: the guaranteed bound on ||x1||, the simulated worst case, their ratio."""
    if not g:
        return "-"
    floor = [r for r in g.get("reasons", ()) if r.startswith("no design can keep")]
    if not g.get("entries"):
        return floor[0] if floor else "-"
    parts = []
    for en in g["entries"]:
        b, w, r = en.get("x1_bound"), en.get("worst_simulated"), en.get("ratio")
        if b is None:
            continue
        tail = f" (simulated worst {w:.3g}, ratio {r:.3g})" if r is not None else ""
        parts.append(f"eps {en['eps']:.4g}: ||x1|| <= {b:.3g} rad{tail}")
    return "; ".join(parts + floor) or "-"


def _cmd_certify(args: argparse.Namespace) -> int:
    from .design.certificate import certify
    from .design.spec import load_design

    if args.json is not None:
        check_output(args.json, field="--json")
    cert = certify(load_design(args.design, args.set or ()))
    for line in _certificate_summary(cert):
        print(line)
    if args.json is not None:
        from .io import atomic_write_text

        atomic_write_text(args.json, cert.to_json())
        print(f"wrote {args.json}")
    return EXIT_OK if cert.certified else EXIT_NEGATIVE


def _number_option(value: str | None, key: str, low: float, high: float, *, unit: str,
                   low_open: bool = False) -> float | None:  # fmt: skip
    """A numeric command-line option within [low, high] (None when not given); exit 2 naming it otherwise."""
    from .config import check_range

    if value is None:
        return None
    try:
        x = float(value)
    except ValueError:
        raise ConfigError(f"expected a number ({unit}), found {value!r}", key=key) from None
    return check_range(x, low, high, file="command line", key=key, low_open=low_open, unit=unit)


def _cmd_export(args: argparse.Namespace) -> int:
    from .design.spec import LIMITS, load_design
    from .export import export_controller

    check_output_dir(args.out, field="--out")
    from .sim.scenario import LIMITS as SCENARIO_LIMITS

    rate = _number_option(args.sample_rate, "--sample-rate", *LIMITS["implementation.sample_rate"], unit="Hz")
    u_max = _number_option(args.u_max, "--u-max", *SCENARIO_LIMITS["saturation"], unit="rad/s^2", low_open=True)
    design = load_design(args.design, args.set or ())
    for path in export_controller(design, args.out, sample_rate=rate, u_max=u_max,
                                  saturate_estimates=args.saturate_estimates):  # fmt: skip
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_noise(args: argparse.Namespace) -> int:
    from .design.spec import load_design
    from .noise import noise_study, write_study
    from .report.review_plots import fig_noise
    from .sim import load_scenario

    check_output_dir(args.out, field="--out")
    try:
        points = int(args.points)
    except ValueError:
        raise ConfigError(f"expected a whole number, found {args.points!r}", key="--points") from None
    sc = load_scenario(args.scenario, args.set or ())
    study = noise_study(load_design(args.design), sc, points=points)
    for p in study.points:
        state = (f"RMS ||x1|| {p.x1_rms:.3g} rad, RMS ||tau|| {p.tau_rms:.4g} N m" if p.stable
                 else f"blew up at t = {p.blowup_time:.4g} s")  # fmt: skip
        print(f"eps = {p.eps:<10.4g} {state}")
    for path in write_study(study, args.out, figure=fig_noise):
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_verify(args: argparse.Namespace) -> int:
    from .design.certificate import verify

    diffs = verify(args.certificate)
    failures = [x for x in diffs if not x.startswith("note:")]
    for x in diffs:
        print(x)
    if failures:
        print(f"{args.certificate}: INVALID: {len(failures)} field(s) differ from the recomputation", file=sys.stderr)
        return EXIT_NEGATIVE
    print(f"{args.certificate}: valid (every number recomputed from the embedded design)")
    return EXIT_OK


def _metrics_lines(m: dict) -> list[str]:
    def fmt(x: object, unit: str = "") -> str:
        if x is None:
            return "never"
        if isinstance(x, float):
            return f"{x:.4g}{unit}"
        return f"{x}{unit}"

    from .sim.results import certified_phrase, premise_phrase, settle_phrase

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
    from .sim import load_scenario, simulate

    scenario = load_scenario(args.scenario, args.set or ())
    if args.out is not None:
        check_output(args.out, field="--out")
        check_output(args.out + ".metrics.json", field="--out")
    design = None
    if args.design:
        from .design.spec import load_design

        design = load_design(args.design)
    bar = None
    if not args.quiet:
        bar = _Progress(f"simulating {scenario.name}", "s", round(scenario.horizon, 3),
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s simulated [{elapsed}]")

        def progress(t: float, horizon: float) -> None:
            bar.update_to(round(t, 3))
    else:
        progress = None  # type: ignore[assignment]
    from .sim.envelope import envelope_warning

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
        from .sim.joint_ranges import joint_range_lines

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
    from .report.plotting import write_figures
    from .sim import load_result

    check_output_dir(args.out, field="--out")
    result = load_result(args.result)
    paths = write_figures(result, args.out)
    print(f"wrote {len(paths)} files into {args.out}")
    return EXIT_OK


def _cmd_claims(args: argparse.Namespace) -> int:
    from .report.claims import claims_text, run_claims, to_dict

    if args.json is not None:
        check_output(args.json, field="--json")
    claims, _, _ = run_claims()
    print(claims_text(claims), end="")
    if args.json is not None:
        from .io import atomic_write_json

        atomic_write_json(args.json, to_dict(claims))
        print(f"wrote {args.json}")
    return EXIT_OK


class _Progress:
    """Progress on standard error: a bar redrawn in place on a terminal (it goes when the command ends, so that
    what stays is the result or the one-line error); when standard error is not a terminal (a log file, a pipe,
    CI), one start line and one end line instead, as pip and Dask do, so that a log holds no partial lines."""

    def __init__(self, desc: str, unit: str, total: float, bar_format: str | None = None) -> None:
        self.desc, self.unit, self.total, self.n = desc, unit, total, 0.0
        self._t0 = time.perf_counter()
        self._bar = None
        try:
            tty = sys.stderr.isatty()
        except (AttributeError, ValueError):
            tty = False
        if tty:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, leave=False, bar_format=bar_format)
        else:
            print(f"{desc}: started (total {_fmt_total(total)} {unit})", file=sys.stderr, flush=True)

    def update_to(self, n: float, total: float | None = None) -> None:
        """The count reached (and the total, when it changes)."""
        self.n = n
        if total is not None:
            self.total = total
        if self._bar is not None:
            self._bar.total = self.total
            self._bar.n = n
            self._bar.refresh()

    def close(self, ok: bool = True) -> None:
        """Remove the bar, or print the end line (on success: a failure's one line is its error)."""
        if self._bar is not None:
            self._bar.close()
            return
        if ok:
            print(f"{self.desc}: done, {_fmt_total(self.n)} of {_fmt_total(self.total)} {self.unit} in "
                  f"{time.perf_counter() - self._t0:.3g} s", file=sys.stderr, flush=True)  # fmt: skip


def _fmt_total(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


@contextlib.contextmanager
def _counter(desc: str, unit: str, total: int, quiet: bool) -> Iterator[Callable[[int, int], None]]:
    """Progress on standard error counting ``unit``s (:class:`_Progress`), and its callback progress(done, total)."""
    if quiet:
        yield lambda done, total: None
        return
    bar = _Progress(desc, unit, total)
    ok = False
    try:
        yield lambda done, total: bar.update_to(done, total)
        ok = True
    finally:
        bar.close(ok)


def _cmd_campaign(args: argparse.Namespace) -> int:
    from .campaign import check_resumable, check_run_options, load_campaign, run_campaign, write_outputs
    from .report.campaign_plots import write_campaign_figures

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
    from .campaign import check_run_options
    from .check import check_design, check_text
    from .design.spec import load_design
    from .requirements import load_requirements

    req = load_requirements(args.requirements)
    design = load_design(args.design)
    runs = _int_option(args.runs, "--runs", 1, 100_000) if args.runs is not None else None
    seed = _int_option(args.seed, "--seed", 0, 2**62) if args.seed is not None else None
    check_run_options(workers=args.workers, scheduler=args.scheduler)
    if args.json is not None:
        check_output(args.json, field="--json")
    from .check import envelope_note, preflight

    preflight(req, design)  # the requirements, the design and the conditions, before any run is sent out
    note = envelope_note(req, design)
    if note:
        print(note, file=sys.stderr)
    with _counter(f"check {design.name}", "run", runs or req.conditions.runs, args.quiet) as progress:
        res = check_design(req, design, runs=runs, seed=seed, scheduler=args.scheduler, workers=args.workers,
                           progress=progress)  # fmt: skip
    print(check_text(res), end="")
    if args.json is not None:
        from .io import atomic_write_json

        atomic_write_json(args.json, res.to_dict())
        print(f"wrote {args.json}")
    return EXIT_OK if res.passed else EXIT_NEGATIVE


def _int_option(text: str, field: str, low: int, high: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise ConfigError(f"expected an integer in [{low}, {high}], found {text!r}", key=field) from None
    if not low <= v <= high:
        raise ConfigError(f"expected an integer in [{low}, {high}], found {v}", key=field)
    return v


def _cmd_tune(args: argparse.Namespace) -> int:
    from .campaign import check_run_options
    from .report.tune_plots import write_tune_figures
    from .requirements import load_requirements
    from .tune import check_tune_folder, preflight_tune, tune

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


def _cmd_forms(args: argparse.Namespace) -> int:
    from .model.forms import FORM_BUILDERS

    for name, builder in FORM_BUILDERS.items():
        print(f"{name:8s} {builder().description}")
    print(f"{'links':8s} derived by the Lagrangian from a link table (modified DH; default: the shipped AKB PUMA 560, "
          "joint 6 locked) or a URDF; --links FILE for another arm")  # fmt: skip
    return EXIT_OK


def _arm_arguments(s: argparse.ArgumentParser, lead: str) -> None:
    """--links FILE, --tip LINK and --lock JOINT: an arm as a link table or a URDF."""
    s.add_argument("--links", metavar="FILE", help=f"{lead}a link table TOML or a URDF file (default: the shipped AKB "
                                                   "PUMA 560, joint 6 locked)")  # fmt: skip
    s.add_argument("--tip", metavar="LINK", help="URDF: the link the chain ends at (when the tree branches)")
    s.add_argument("--lock", action="append", metavar="JOINT[=VALUE]",
                   help="URDF: hold this joint at q = 0, or at VALUE (rad or m; repeatable; on or off the chain)")


def _cmd_links(args: argparse.Namespace) -> int:
    from .model.chain import load_arm
    from .model.urdf import write_urdf

    check_output(args.urdf, field="--urdf")
    source = None if args.file in (None, "akb") else args.file
    table = load_arm(source, tip=args.tip, locked=tuple(args.lock or ()))
    worn = ""
    if args.body_mass is not None:  # the wearer's segments composed into the links (exo_design.patient.worn)
        from .patient import worn as wear

        patient = _patient_arguments(args)
        table = wear(table, patient, where="--body-mass")
        worn = f", worn by a patient: {patient.label()}"
    elif args.stature is not None or args.sex is not None:
        raise ConfigError("a wearer needs a body mass", key="--body-mass")
    out = write_urdf(table, args.urdf)
    print(f"wrote {out} ({table.n_joints} moving joints, from {table.source}{worn})")
    return EXIT_OK


def _patient_arguments(args: argparse.Namespace) -> Any:
    """The patient of ``--body-mass``, ``--stature``, ``--sex`` (and ``--table`` where the command has it); a bad
    one exits 2 naming the option."""
    from .patient import parse_patient

    given = {k: getattr(args, k, None) for k in ("body_mass", "sex", "stature", "table")}
    try:
        return parse_patient({k: v for k, v in given.items() if v is not None}, file="the command line",
                             where="patient")  # fmt: skip
    except ConfigError as exc:  # name the option, not the table's field
        raise ConfigError(exc.detail, key="--" + (exc.key or "patient").split(".")[-1].replace("_", "-")) from None


def _cmd_patient(args: argparse.Namespace) -> int:
    from .patient.report import segment_table, segment_text

    if args.json is not None:
        check_output(args.json, field="--json")
    doc = segment_table(_patient_arguments(args))
    if args.json is not None:
        from .io import atomic_write_json

        atomic_write_json(args.json, doc)
    print(segment_text(doc))
    if args.json is not None:
        print(f"wrote {args.json}")
    return EXIT_OK


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="exo-design",
        description="Design, certify and review the exoskeleton's adaptive output-feedback controller.",
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"exo_design {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("parameters", help="print the model constants (Tables 1-2) with tolerances")
    s.add_argument("--file", help="a parameter TOML file (default: the shipped constants)")
    s.add_argument("--which", choices=("corrected", "printed"), default="corrected")
    s.add_argument("--json", metavar="OUT", help="also write the set as JSON")
    s.set_defaults(run=_cmd_parameters)

    s = sub.add_parser("model", help="evaluate a model form at one state")
    s.add_argument("form", help="full, paper, printed or links")
    _arm_arguments(s, "for the form links: ")
    s.add_argument("--q", type=_vector, help="joint angles, rad (one per joint; default 0.5, 0.4, -0.9, 0.6, -0.7, "
                                              "repeated)")  # fmt: skip
    s.add_argument("--qd", type=_vector, help="joint rates, rad/s (default 0.3, -0.2, 0.5, 0.1, -0.4, repeated)")
    s.add_argument("--params", help="a parameter TOML file (default: the shipped constants)")
    s.add_argument("--engine", choices=("symbolic", "recursive"), default=None,
                   help="for the form links: the exact Lagrangian derivation (the audit's ground truth; default for "
                        "a link table) or the recursive algorithms (RNEA, ABA; no sympy; default for a URDF)")
    s.set_defaults(run=_cmd_model)

    s = sub.add_parser("links", help="link tables and URDF: export an arm as URDF")
    lsub = s.add_subparsers(dest="links_command", required=True, parser_class=_Parser)
    e = lsub.add_parser("export", help="write a link table (or a URDF's chain) as URDF")
    e.add_argument("file", nargs="?", help="a link table TOML or a URDF (default, or 'akb': the shipped AKB table)")
    e.add_argument("--urdf", required=True, metavar="OUT", help="the URDF file to write")
    e.add_argument("--tip", metavar="LINK", help="URDF input: the link the chain ends at")
    e.add_argument("--lock", action="append", metavar="JOINT", help="URDF input: hold this joint at q = 0")
    e.add_argument("--body-mass", type=float, metavar="KG", help="write the arm worn by a patient of this body mass "
                                                                  "(kg; exo-design patient; a link table with "
                                                                  "[[wearer]] rows)")  # fmt: skip
    e.add_argument("--stature", type=float, metavar="M", help="the patient's stature (m)")
    e.add_argument("--sex", help="the patient's sex (female or male; default male)")
    e.set_defaults(run=_cmd_links)

    s = sub.add_parser("patient", help="a wearer's arm segments (mass, length, centre of mass, inertia) from an "
                                       "anthropometric table (de Leva 1996)")
    s.add_argument("--body-mass", type=float, required=True, metavar="KG", help="body mass, kg (20 to 300)")
    s.add_argument("--stature", type=float, metavar="M", help="stature, m (1 to 2.5; default: the table's "
                                                             "reference subject of that sex)")  # fmt: skip
    s.add_argument("--sex", default="male", help="female or male (default male)")
    s.add_argument("--table", default="de_leva_1996", help="the anthropometric table (default de_leva_1996)")
    s.add_argument("--json", metavar="OUT", help="also write the segment table as JSON")
    s.set_defaults(run=_cmd_patient)

    s = sub.add_parser("schema", help="print the JSON Schema (draft 2020-12) of a file kind")
    s.add_argument("kind", choices=SCHEMA_KINDS, help="the file kind")
    s.set_defaults(run=_cmd_schema)

    s = sub.add_parser("forms", help="list the model forms")
    s.set_defaults(run=_cmd_forms)

    s = sub.add_parser("certify", help="certify a design (Lemma 1, eps*, switching); exit 0 certified, 1 not")
    s.add_argument("design", help="a design TOML file, or a shipped design name (paper)")
    s.add_argument("--json", metavar="OUT", help="write the certificate as JSON")
    s.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a design field (TOML value)")
    s.set_defaults(run=_cmd_certify)

    s = sub.add_parser("export", help="generate the controller as C99 code (one step function) for the device")
    s.add_argument("design", help="a design TOML file, or a shipped design name (paper)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (exo_controller.c/.h, README.md)")
    s.add_argument("--sample-rate", metavar="HZ", help="the controller's rate (default: the design's, else 1000)")
    s.add_argument("--u-max", metavar="RAD_S2", help="anti-peaking: bound the command u on every joint (rad/s^2)")
    s.add_argument("--saturate-estimates", action="store_true",
                   help="anti-peaking: hold the estimates in the certified region at the current eps")
    s.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a design field (TOML value)")
    s.set_defaults(run=_cmd_export)

    s = sub.add_parser("noise", help="the noise study: steady ||x1|| and torque RMS against eps (Remark 5), on the "
                                      "sampled loop")  # fmt: skip
    s.add_argument("design", help="a design TOML file, or a shipped design name (paper)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (noise.json, noise.png, noise.pdf)")
    s.add_argument("--scenario", default="device", help="a scenario with [implementation] (default: device)")
    s.add_argument("--points", default="12", help="points of the log grid over the certified eps window (2 to 200)")
    s.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a scenario field (TOML value)")
    s.set_defaults(run=_cmd_noise)

    s = sub.add_parser("verify", help="recompute a certificate from its embedded design; exit 1 if any number differs")
    s.add_argument("certificate", help="a certificate JSON written by exo-design certify --json")
    s.set_defaults(run=_cmd_verify)

    s = sub.add_parser("simulate", help="simulate a scenario (closed loop, switching, faults); print the metrics")
    s.add_argument("scenario", help="a scenario TOML file, or a shipped name (paper, paper-no-adaptation, nominal, "
                                    "clinical, paper-saturated, device)")  # fmt: skip
    s.add_argument("--out", metavar="RUN.nc", help="write the result as NetCDF (and RUN.nc.metrics.json)")
    s.add_argument("--design", help="use this design (file or shipped name) instead of the scenario's")
    s.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE", help="override a scenario field (TOML value)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(run=_cmd_simulate)

    s = sub.add_parser("plot", help="write the paper's figures (Figs. 3-16) of a result as PNG and PDF")
    s.add_argument("result", metavar="RUN.nc", help="a result written by exo-design simulate --out")
    s.add_argument("--out", required=True, metavar="DIR", help="output directory")
    s.set_defaults(run=_cmd_plot)

    s = sub.add_parser("claims", help="the paper's claims beside what the shipped scenarios measure")
    s.add_argument("--json", metavar="FILE", help="also write the table as JSON")
    s.set_defaults(run=_cmd_claims)

    s = sub.add_parser("campaign", help="a Monte Carlo campaign over tolerances and faults, on Dask (resumable)")
    s.add_argument("campaign", help="a campaign TOML file, or a shipped name (paper-tolerances)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (per-run rows, table, plots)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    s.add_argument("--workers", type=int, help="workers of the local cluster (default: the cores; 0: no Dask)")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a campaign field (runs=20)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(run=_cmd_campaign)

    s = sub.add_parser("check", help="evaluate a design against requirements over a campaign; exit 0 when enough "
                                      "runs meet every requirement")  # fmt: skip
    s.add_argument("requirements", help="a requirements TOML file, or a shipped name (clinical)")
    s.add_argument("design", help="a design TOML file, or a shipped design name (paper, clinical-tuned)")
    s.add_argument("--runs", help="runs of the campaign (default: the requirements' conditions.runs)")
    s.add_argument("--seed", help="seed of the campaign (default: the requirements' conditions.seed)")
    s.add_argument("--json", metavar="OUT", help="write every number of the table as JSON")
    s.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    s.add_argument("--workers", type=int, help="workers of the local cluster (default: the cores; 0: no Dask)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(run=_cmd_check)

    s = sub.add_parser("tune", help="synthesise a design from requirements (differential evolution on Dask; "
                                     "resumable)")  # fmt: skip
    s.add_argument("requirements", help="a requirements TOML file, or a shipped name (clinical)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (design.toml, trials.nc, summary.json, "
                                                               "plots)")  # fmt: skip
    s.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    s.add_argument("--workers", type=int, help="workers of the local cluster (default: the cores; 0: no Dask)")
    s.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override a requirements field (search.maxiter=4)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(run=_cmd_tune)

    s = sub.add_parser("audit", help="audit the model forms against the derivation from link data")
    _arm_arguments(s, "the ground truth: ")
    s.add_argument("--json", metavar="FILE", help="write the whole report as JSON")
    s.add_argument("--markdown", metavar="FILE", help="write the whole report as Markdown")
    s.set_defaults(run=_cmd_audit)

    s = sub.add_parser("tables", help="write the model's reference tables (Markdown and JSON)")
    s.add_argument("--out", default="reports", help="output directory (default: reports)")
    s.add_argument("--grid", type=int, default=73, help="points per axis of the (q2, q3) grid")
    s.set_defaults(run=_cmd_tables)
    return p


def _quiet_libraries() -> None:
    """Keep the libraries' own chatter (numpy RuntimeWarnings, casadi, Dask's logs) off the terminal.

    Every condition they warn about is checked by the package and reported in its one line.
    """
    import logging
    import warnings

    if not os.environ.get("EXO_DESIGN_DEBUG"):
        warnings.simplefilter("ignore")
        for name in ("distributed", "tornado", "asyncio", "bokeh", "h5py", "matplotlib"):
            logging.getLogger(name).setLevel(logging.CRITICAL)


def _one_line(exc: BaseException) -> str:
    """An error's message on one line (libraries' messages may hold newlines)."""
    return " ".join(str(exc).split())


def _closed_stdout() -> int:
    """Standard output was closed by its reader (``exo-design audit | head -1``): one line, exit 2."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    print("exo-design: error: standard output was closed by its reader (broken pipe); the rest of the output was "
          "not written", file=sys.stderr)  # fmt: skip
    return EXIT_INPUT


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (see the module docstring)."""
    from . import signals

    parser = _parser()
    args = parser.parse_args(argv)
    if argv is None:
        signals.install()
    _quiet_libraries()
    try:
        code = int(args.run(args))
        sys.stdout.flush()
        return code
    except BrokenPipeError:
        return _closed_stdout()
    except ConfigError as exc:
        print(f"exo-design: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except ExoDesignError as exc:
        print(f"exo-design: error: {_one_line(exc)}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        name = exc.args[0] if isinstance(exc, signals.Interrupted) else "SIGINT"
        print(f"exo-design: interrupted ({name}); nothing half-written was left behind", file=sys.stderr)
        return EXIT_INTERRUPTED
    except MemoryError:
        print("exo-design: error: out of memory (a documented limit, docs/guide/command-line.md, was not enough "
              "here; lower the size of the run)", file=sys.stderr)  # fmt: skip
        return EXIT_COMPUTE
    except Exception as exc:  # a bug: one line unless debugging
        if os.environ.get("EXO_DESIGN_DEBUG"):
            raise
        print(f"exo-design: internal error: {type(exc).__name__}: {_one_line(exc)} (set EXO_DESIGN_DEBUG=1 for the "
              "traceback)",
              file=sys.stderr)  # fmt: skip
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
