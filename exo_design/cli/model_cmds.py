"""The commands on the model, its tables, the file kinds' schemas, the arms and the wearers."""

from __future__ import annotations

import argparse
import json
from typing import Any

from ..errors import ConfigError
from ..io import check_output, check_output_dir
from .common import (
    EXIT_OK,
)


def _cmd_parameters(args: argparse.Namespace) -> int:
    from ..parameters import load_parameters
    from ..report.tables import constants_table

    if args.json is not None:
        check_output(args.json, field="--json")
    params = load_parameters(args.file, which=args.which)
    if args.json is not None:
        from ..io import atomic_write_json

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

    from ..model import build_model
    from ..model.validity import check_finite, check_inertia
    from ..parameters import load_parameters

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
            from ..model.chain import chain_of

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
SCHEMA_KINDS = ("design", "scenario", "campaign", "requirements", "certificate", "law-certificate")


def _cmd_schema(args: argparse.Namespace) -> int:

    from ..formats import schema

    print(json.dumps(schema(args.kind), indent=2))
    return EXIT_OK


def _cmd_tables(args: argparse.Namespace) -> int:
    from ..report.tables import write_model_tables

    if not 2 <= args.grid <= 1001:
        raise ConfigError(f"expected points per axis in [2, 1001], found {args.grid}", key="--grid")
    check_output_dir(args.out, field="--out")
    for path in write_model_tables(args.out, n_grid=args.grid):
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_audit(args: argparse.Namespace) -> int:
    from ..audit import run_audit
    from ..audit.render import summary_lines, write_report

    for path, field in ((args.json, "--json"), (args.markdown, "--markdown")):
        if path:
            check_output(path, field=field)
    report = run_audit(args.links, tip=args.tip, locked=tuple(args.lock or ()))
    for line in summary_lines(report):
        print(line)
    for path in write_report(report, json_path=args.json, markdown_path=args.markdown):
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_forms(args: argparse.Namespace) -> int:
    from ..model.forms import FORM_BUILDERS

    for name, builder in FORM_BUILDERS.items():
        print(f"{name:8s} {builder().description}")
    print(f"{'links':8s} derived by the Lagrangian from a link table (modified DH; default: the shipped AKB PUMA 560, "
          "joint 6 locked) or a URDF; --links FILE for another arm")  # fmt: skip
    return EXIT_OK


def _cmd_links(args: argparse.Namespace) -> int:
    from ..model.chain import load_arm
    from ..model.urdf import write_urdf

    check_output(args.urdf, field="--urdf")
    source = None if args.file in (None, "akb") else args.file
    table = load_arm(source, tip=args.tip, locked=tuple(args.lock or ()))
    worn = ""
    if args.body_mass is not None:  # the wearer's segments composed into the links (exo_design.patient.worn)
        from ..patient import worn as wear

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
    from ..patient import parse_patient

    given = {k: getattr(args, k, None) for k in ("body_mass", "sex", "stature", "table")}
    try:
        return parse_patient({k: v for k, v in given.items() if v is not None}, file="the command line",
                             where="patient")  # fmt: skip
    except ConfigError as exc:  # name the option, not the table's field
        raise ConfigError(exc.detail, key="--" + (exc.key or "patient").split(".")[-1].replace("_", "-")) from None


def _cmd_patient(args: argparse.Namespace) -> int:
    from ..patient.report import segment_table, segment_text

    if args.json is not None:
        check_output(args.json, field="--json")
    doc = segment_table(_patient_arguments(args))
    if args.json is not None:
        from ..io import atomic_write_json

        atomic_write_json(args.json, doc)
    print(segment_text(doc))
    if args.json is not None:
        print(f"wrote {args.json}")
    return EXIT_OK
