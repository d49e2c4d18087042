"""Render executed notebooks into one PDF with nbconvert through XeLaTeX.

Used by ``make report``: ``python -m exo_design.report BUILD_DIR OUT.pdf`` takes the executed
notebooks ``BUILD_DIR/NN_*.ipynb`` (not the ``*.source.ipynb`` inputs), in name order, joins them,
hides the code, and writes ``OUT.pdf`` atomically. Needs the ``notebooks`` extra and a TeX
installation with XeLaTeX (``tools/ensure_tex.sh``).
"""

from __future__ import annotations

import datetime as _dt
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from . import __version__
from .errors import ConfigError

__all__ = ["executed_notebooks", "render_pdf", "main"]


def executed_notebooks(build_dir: str | Path) -> list[Path]:
    """The executed notebooks of ``build_dir`` in report order."""
    paths = sorted(p for p in Path(build_dir).glob("*.ipynb") if not p.name.endswith(".source.ipynb"))
    if not paths:
        raise ConfigError("no executed notebooks found", file=str(build_dir))
    return paths


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def render_pdf(notebooks: list[Path], out: str | Path) -> Path:
    """Join ``notebooks`` and render them to ``out`` (PDF, code hidden)."""
    import nbformat
    from nbconvert import PDFExporter

    parts = [nbformat.read(str(p), as_version=4) for p in notebooks]
    book = parts[0]
    for nb in parts[1:]:
        book.cells.extend(nb.cells)
    date = _dt.date.today().isoformat()
    book.metadata["title"] = f"exo_design design report (version {__version__}, commit {_git_commit()}, {date})"
    # nbconvert escapes the title but not the authors: write the underscore for LaTeX.
    book.metadata["authors"] = [{"name": r"exo\_design"}]
    exporter = PDFExporter()
    exporter.exclude_input = True
    exporter.exclude_input_prompt = True
    exporter.exclude_output_prompt = True
    pdf, _ = exporter.from_notebook_node(book)
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    with os.fdopen(fd, "wb") as fh:
        fh.write(pdf)
    os.chmod(tmp, 0o644)
    os.replace(tmp, target)
    return target


def main(argv: list[str] | None = None) -> int:
    """``python -m exo_design.report BUILD_DIR OUT.pdf``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m exo_design.report BUILD_DIR OUT.pdf", file=sys.stderr)
        return 2
    try:
        path = render_pdf(executed_notebooks(args[0]), args[1])
    except ConfigError as exc:
        print(f"exo_design.report: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
