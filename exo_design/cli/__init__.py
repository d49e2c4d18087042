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
import os
import sys
from collections.abc import Sequence

from ..errors import ConfigError, ExoDesignError
from ..version import __version__
from .common import EXIT_COMPUTE, EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, _vector
from .design_cmds import _cmd_certify, _cmd_export, _cmd_noise, _cmd_verify
from .model_cmds import (
    SCHEMA_KINDS,
    _cmd_audit,
    _cmd_forms,
    _cmd_links,
    _cmd_model,
    _cmd_parameters,
    _cmd_patient,
    _cmd_schema,
    _cmd_tables,
)
from .run_cmds import _cmd_campaign, _cmd_check, _cmd_claims, _cmd_plot, _cmd_simulate, _cmd_tune

__all__ = ["main", "SCHEMA_KINDS"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


#: --workers' help (campaign, check, tune); 32 is exo_design.campaign.LOCAL_RUNS (a test holds them equal).
WORKERS_HELP = "workers of the local cluster (default: the cores, or this process for fewer than 32 runs; 0: no Dask)"

def _arm_arguments(s: argparse.ArgumentParser, lead: str) -> None:
    """--links FILE, --tip LINK and --lock JOINT: an arm as a link table or a URDF."""
    s.add_argument("--links", metavar="FILE", help=f"{lead}a link table TOML or a URDF file (default: the shipped AKB "
                                                   "PUMA 560, joint 6 locked)")  # fmt: skip
    s.add_argument("--tip", metavar="LINK", help="URDF: the link the chain ends at (when the tree branches)")
    s.add_argument("--lock", action="append", metavar="JOINT[=VALUE]",
                   help="URDF: hold this joint at q = 0, or at VALUE (rad or m; repeatable; on or off the chain)")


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
                                      "sampled loop; for a baseline law, against the encoder noise")  # fmt: skip
    s.add_argument("design", help="a design TOML file, or a shipped design name (paper)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (noise.json, noise.png, noise.pdf)")
    s.add_argument("--scenario", default="device", help="a scenario with [implementation] (default: device)")
    s.add_argument("--points", default="12", help="points of the log grid over the certified eps window, or over 1e-5 "
                                                   "to 1e-3 rad of noise for a baseline law (2 to 200)")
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
    s.add_argument("--workers", type=int, help=WORKERS_HELP)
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
    s.add_argument("--workers", type=int, help=WORKERS_HELP)
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(run=_cmd_check)

    s = sub.add_parser("tune", help="synthesise a design from requirements (differential evolution on Dask; "
                                     "resumable)")  # fmt: skip
    s.add_argument("requirements", help="a requirements TOML file, or a shipped name (clinical)")
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (design.toml, trials.nc, summary.json, "
                                                               "plots)")  # fmt: skip
    s.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, tcp://host:port")
    s.add_argument("--workers", type=int, help=WORKERS_HELP)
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
    from .. import signals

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
