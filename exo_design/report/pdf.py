"""Render the executed review notebooks into one PDF: nbconvert's LaTeX, then XeLaTeX.

Used by ``make report``: ``python -m exo_design.report BUILD_DIR OUT.pdf [--design NAME]
[--scenarios "a b"]`` joins the executed notebooks ``BUILD_DIR/NN_*.ipynb`` (not the
``*.source.ipynb`` inputs) in name order, hides the code, and renders them with the template in
``exo_design/report/template`` (title page with the package version, the git commit and the
date; table of contents; numbered sections; captioned figures; DejaVu fonts, which have the Greek
letters). XeLaTeX runs twice (for the contents) in ``BUILD_DIR/latex``, its log is kept there,
and the PDF is moved into place only when the run succeeded. A failure prints the end of the log.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import shutil
import subprocess
import sys
from pathlib import Path

from ..errors import ConfigError, ExoDesignError
from ..version import __version__

__all__ = ["executed_notebooks", "render_pdf", "main", "ReportError"]

TEMPLATE_DIR = Path(__file__).parent / "template"


class ReportError(ExoDesignError):
    """The LaTeX run failed; the message holds the end of the log."""


def executed_notebooks(build_dir: str | Path) -> list[Path]:
    """The executed notebooks of ``build_dir`` in report order."""
    paths = sorted(p for p in Path(build_dir).glob("*.ipynb") if not p.name.endswith(".source.ipynb"))
    if not paths:
        raise ConfigError("no executed notebooks found", file=str(build_dir))
    return paths


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True,
                             cwd=Path(__file__).parent)  # fmt: skip
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=Path(__file__).parent).stdout.strip()  # fmt: skip
        return out.stdout.strip() + (" (with local changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def render_pdf(notebooks: list[Path], out: str | Path, *, design: str = "paper", scenarios: str = "",
               workdir: str | Path | None = None, baseline: str = "paper") -> Path:  # fmt: skip
    """Join ``notebooks`` and render them to ``out`` (PDF, code hidden); returns ``out``."""
    import nbformat
    from nbconvert import LatexExporter

    parts = [nbformat.read(str(p), as_version=4) for p in notebooks]
    book = parts[0]
    for nb in parts[1:]:
        book.cells.extend(nb.cells)
    book.metadata["title"] = "exo_design design review"
    book.metadata["subtitle"] = "Adaptive output-feedback control of a 5-DOF upper-limb exoskeleton (Kang & Wang 2013)"
    # The summary notebook places the contents after itself (the summary comes first, after the title).
    book.metadata["contents_after_summary"] = Path(notebooks[0]).stem.startswith("00_summary")
    book.metadata["report_facts"] = {
        "design": design, "baseline": baseline, "scenarios": scenarios or "-", "exo_design version": __version__,
        "git commit": _git_commit(), "date": _dt.date.today().isoformat(),
    }  # fmt: skip
    exporter = LatexExporter(template_name="exo_report", extra_template_basedirs=[str(TEMPLATE_DIR)])
    exporter.exclude_input = True
    exporter.exclude_input_prompt = True
    exporter.exclude_output_prompt = True
    body, resources = exporter.from_notebook_node(book, resources={"output_files_dir": "figures"})
    work = Path(workdir) if workdir is not None else Path(out).parent / "latex"
    if work.exists():
        shutil.rmtree(work)
    (work / "figures").mkdir(parents=True)
    (work / "report.tex").write_text(body, encoding="utf-8")
    for name, data in resources.get("outputs", {}).items():
        (work / name).parent.mkdir(parents=True, exist_ok=True)
        (work / name).write_bytes(data)
    for _ in range(2):  # twice: the table of contents
        proc = subprocess.run(["xelatex", "-interaction=nonstopmode", "-halt-on-error", "report.tex"], cwd=work,
                              capture_output=True, text=True)  # fmt: skip
        if proc.returncode != 0:
            log = (work / "report.log").read_text(errors="replace") if (work / "report.log").exists() else proc.stdout
            tail = "\n".join(log.splitlines()[-40:])
            raise ReportError(f"xelatex failed (log: {work / 'report.log'}):\n{tail}")
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp")
    shutil.copyfile(work / "report.pdf", tmp)
    os.chmod(tmp, 0o644)
    os.replace(tmp, target)
    return target


def main(argv: list[str] | None = None) -> int:
    """``python -m exo_design.report BUILD_DIR OUT.pdf [--design NAME] [--baseline NAME] [--scenarios "a b"]``."""
    ap = argparse.ArgumentParser(prog="python -m exo_design.report", description=__doc__.splitlines()[0])
    ap.add_argument("build_dir")
    ap.add_argument("out")
    ap.add_argument("--design", default="paper")
    ap.add_argument("--baseline", default="paper")
    ap.add_argument("--scenarios", default="")
    args = ap.parse_args(argv)
    try:
        path = render_pdf(executed_notebooks(args.build_dir), args.out, design=args.design, scenarios=args.scenarios,
                          baseline=args.baseline)
    except ConfigError as exc:
        print(f"exo_design.report: error: {exc}", file=sys.stderr)
        return 2
    except ReportError as exc:
        print(f"exo_design.report: error: {exc}", file=sys.stderr)
        return 3
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
