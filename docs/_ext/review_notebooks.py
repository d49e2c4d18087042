"""A Sphinx extension: the review notebooks (``notebooks/NN_name.py``) as pages of the site.

At ``builder-inited`` it writes ``_generated/review/NN_name.ipynb`` for every notebook of the report, and an
index page, for myst-nb to render (its execution is off: the site never runs a notebook):

* when ``make report`` has executed the notebook (``reports/build/NN_name.ipynb``, no older than its source),
  the page is that executed notebook, with its figures and tables as the PDF shows them and each code cell
  folded above its output;
* otherwise it is the notebook's source (jupytext percent format, read with jupytext), its code and text without
  outputs, and the page says how to get them.

The environment variable ``EXO_DOCS_NOTEBOOKS=source`` forces the second (the test suite builds the site this way,
since it does not run the report), and ``EXO_DOCS_EXECUTED=DIR`` reads the executed notebooks from DIR instead.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

_NAME = re.compile(r"^\d\d_[a-z0-9_]+\.py$")
NOTE = ("*This page shows the notebook's source. `make report` executes it (the figures and tables of the PDF); "
        "`make docs` run after it shows them here.*")  # fmt: skip


def review_notebooks(repo: Path) -> list[Path]:
    """The report's notebooks, in order (``notebooks/NN_name.py``; the explorer is not one)."""
    return sorted(p for p in (repo / "notebooks").iterdir() if _NAME.match(p.name))


def _title(nb: Any) -> str | None:
    """The notebook's first level-1 heading in a text cell (None: it has none, its title is an output)."""
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("# "):
                    return line[2:].strip()
    return None


def _slug(heading: str) -> str:
    """The anchor MyST (and pandoc, and JupyterLab) gives a heading: lower case, punctuation dropped, spaces as -."""
    return re.sub(r"\s+", "-", re.sub(r"[^\w\s-]", "", heading.strip().lower()))


def _anchors(nb: Any) -> set[str]:
    out = set()
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            out |= {_slug(m) for m in re.findall(r"^#{1,6} (.+)$", cell.source, flags=re.M)}
    return out


_LOCAL_LINK = re.compile(r"\]\(#([\w-]+)\)")


def _relink(nb: Any, own: set[str], where: dict[str, str]) -> None:
    """Point the report's in-document links (``](#anchor)``) at the page that holds the heading: in the PDF the
    notebooks are one document, on the site each is a page."""

    def fix(text: str) -> str:  # a document's path, which Sphinx resolves (and whose anchor it checks)
        return _LOCAL_LINK.sub(lambda m: m.group(0) if m.group(1) in own or m.group(1) not in where
                               else f"]({where[m.group(1)]}.ipynb#{m.group(1)})", text)  # fmt: skip

    for cell in nb.cells:
        if cell.cell_type == "markdown":
            cell.source = fix(cell.source)
        for out in cell.get("outputs", []):  # Markdown outputs are parsed as MyST too (conf.py)
            data = out.get("data", {})
            if "text/markdown" in data:
                md = data["text/markdown"]
                data["text/markdown"] = fix(md if isinstance(md, str) else "".join(md))


def _page(source: Path, executed: Path, force_source: bool) -> tuple[Any, bool]:
    """The notebook to render, and whether it holds the executed outputs."""
    import jupytext
    import nbformat

    if not force_source and executed.exists() and executed.stat().st_mtime >= source.stat().st_mtime:
        nb = nbformat.read(executed, as_version=4)
        if any("injected-parameters" in c.metadata.get("tags", ()) for c in nb.cells):  # papermill's: what ran
            nb.cells = [c for c in nb.cells if "parameters" not in c.metadata.get("tags", ())]
        for cell in nb.cells:  # the page reads as the report does: the code folded above its output
            if cell.cell_type == "code":
                cell.metadata["tags"] = [*cell.metadata.get("tags", ()), "hide-input"]
        return nb, True
    nb = jupytext.read(source, fmt="py:percent")
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    # the note goes after the title cell, so that the title stays the page's first heading
    nb.cells.insert(1 if nb.cells and nb.cells[0].cell_type == "markdown" else 0, nbformat.v4.new_markdown_cell(NOTE))
    return nb, False


def write_review(src: Path, repo: Path, *, force_source: bool = False,
                 executed_dir: Path | None = None) -> list[Path]:  # fmt: skip
    """Write the notebooks and their index into ``src/_generated/review``; return the notebooks' paths.

    ``executed_dir``: where the executed notebooks are (default ``reports/build``, where ``make report`` writes them).
    """
    import nbformat

    executed_dir = repo / "reports" / "build" if executed_dir is None else executed_dir
    out_dir = src / "_generated" / "review"
    out_dir.mkdir(parents=True, exist_ok=True)
    written, rows = [], []
    pages = [(source, *_page(source, executed_dir / f"{source.stem}.ipynb", force_source))
             for source in review_notebooks(repo)]  # fmt: skip
    where = {a: source.stem for source, nb, _ in reversed(pages) for a in _anchors(nb)}
    for source, nb, executed in pages:
        _relink(nb, _anchors(nb), where)
        if _title(nb) is None:  # the summary writes its title from code: give the page one
            nb.cells.insert(0, nbformat.v4.new_markdown_cell(f"# {source.stem[3:].replace('_', ' ').capitalize()}"))
        nb.metadata.pop("papermill", None)
        nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
        target = out_dir / f"{source.stem}.ipynb"
        text = nbformat.writes(nb)
        if not target.exists() or target.read_text(encoding="utf-8") != text:
            target.write_text(text, encoding="utf-8")
        written.append(target)
        rows.append((source.stem, executed))
    shown = sum(1 for _, e in rows if e)
    lines = ["# The review notebooks", "",
             "The notebooks that make the PDF report (`make report`), one page each, in the report's order. "
             + (f"{shown} of {len(rows)} show the outputs of the last `make report`; " if shown else "")
             + ("the others show their source." if shown < len(rows) else "every page shows its outputs."), "",
             "```{toctree}", ":maxdepth: 1", "", *[stem for stem, _ in rows], "```", ""]  # fmt: skip
    index = out_dir / "index.md"
    text = "\n".join(lines)
    if not index.exists() or index.read_text(encoding="utf-8") != text:
        index.write_text(text, encoding="utf-8")
    stale = {p for p in out_dir.glob("*.ipynb")} - set(written)
    for p in stale:
        p.unlink()
    return written


def _inited(app: Any) -> None:
    src = Path(app.srcdir)
    where = os.environ.get("EXO_DOCS_EXECUTED")
    write_review(src, src.parent, force_source=os.environ.get("EXO_DOCS_NOTEBOOKS") == "source",
                 executed_dir=Path(where) if where else None)  # fmt: skip


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _inited)
    return {"parallel_read_safe": True, "version": "1"}

