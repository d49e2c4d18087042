"""The commands on a design: certify, verify, export, and the noise study."""

from __future__ import annotations

import argparse
import sys

from ..errors import ConfigError
from ..io import check_output, check_output_dir
from .common import (
    EXIT_NEGATIVE,
    EXIT_OK,
    _number_option,
)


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
    from ..design.certificate.safe_set import safe_set_words
    from ..design.premises import rests_on
    from ..design.premises.feasibility import feasibility_words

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
    from ..design.certificate import certify
    from ..design.spec import load_design

    if args.json is not None:
        check_output(args.json, field="--json")
    design = load_design(args.design, args.set or ())
    if design.law is not None:  # a baseline law: what theory gives it (exo_design.design.law_certificate)
        from ..design.law_certificate import certify_law

        cert = certify_law(design)
        lines = cert.lines()
    else:
        cert = certify(design)
        lines = _certificate_summary(cert)
    for line in lines:
        print(line)
    if args.json is not None:
        from ..io import atomic_write_text

        atomic_write_text(args.json, cert.to_json())
        print(f"wrote {args.json}")
    return EXIT_OK if cert.certified else EXIT_NEGATIVE


def _cmd_export(args: argparse.Namespace) -> int:
    from ..design.sections import LIMITS
    from ..design.spec import load_design
    from ..export import export_controller

    check_output_dir(args.out, field="--out")
    from ..sim.scenario_format import LIMITS as SCENARIO_LIMITS

    rate = _number_option(args.sample_rate, "--sample-rate", *LIMITS["implementation.sample_rate"], unit="Hz")
    u_max = _number_option(args.u_max, "--u-max", *SCENARIO_LIMITS["saturation"], unit="rad/s^2", low_open=True)
    design = load_design(args.design, args.set or ())
    for path in export_controller(design, args.out, sample_rate=rate, u_max=u_max,
                                  saturate_estimates=args.saturate_estimates):  # fmt: skip
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_noise(args: argparse.Namespace) -> int:
    from ..design.spec import load_design
    from ..noise import noise_study, write_study
    from ..report.review_plots import fig_noise
    from ..sim import load_scenario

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
        print(f"noise = {p.noise:<10.4g} rad {state}" if study.axis == "noise" else f"eps = {p.eps:<10.4g} {state}")
    for path in write_study(study, args.out, figure=fig_noise):
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_verify(args: argparse.Namespace) -> int:
    from ..design.certificate import verify
    from ..design.law_certificate import SCHEMA, verify_law_certificate
    from ..io import read_input_json

    doc = read_input_json(args.certificate, what="certificate JSON file", field="certificate")
    if isinstance(doc, dict) and doc.get("schema") == SCHEMA:
        diffs = verify_law_certificate(doc, source=str(args.certificate))
    else:
        diffs = verify(args.certificate)
    failures = [x for x in diffs if not x.startswith("note:")]
    for x in diffs:
        print(x)
    if failures:
        print(f"{args.certificate}: INVALID: {len(failures)} field(s) differ from the recomputation", file=sys.stderr)
        return EXIT_NEGATIVE
    print(f"{args.certificate}: valid (every number recomputed from the embedded design)")
    return EXIT_OK
