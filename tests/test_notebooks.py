"""Every notebook executes with its fast parameters, and the PDF report builds from them: the summary
first, the sections, the appendix; its tables read as tables; the comparison of two designs builds too."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import jupytext
import nbformat
import papermill
import pytest
from conftest import REPO, once

NOTEBOOKS = sorted((REPO / "notebooks").glob("*.py"))
REPORT_NOTEBOOKS = [p for p in NOTEBOOKS if p.stem[:2].isdigit()]  # the explorer is interactive: not in the PDF


def _execute(path, build, **params):
    nb = jupytext.read(path)
    src = build / f"{path.stem}.source.ipynb"
    nbformat.write(nb, src)
    dst = build / f"{path.stem}.ipynb"
    papermill.execute_notebook(str(src), str(dst), parameters={"fast": True, **params}, progress_bar=False,
                               cwd=str(REPO))  # fmt: skip
    return dst


def executed_notebook(run_dir, stem):
    """The notebook ``stem`` executed (fast) once in this run, by whichever worker asks first; its path."""

    def build(folder):
        params = {}
        if stem == "05_robustness":
            params["campaign_dir"] = str(folder / "campaign")
        if stem in ("00_summary", "07_compare", "10_laws"):
            params["check_dir"] = str(folder / "check")  # none there: computed
        _execute(REPO / "notebooks" / f"{stem}.py", folder, **params)

    return once(run_dir, f"notebook-{stem}", build) / f"{stem}.ipynb"


@pytest.fixture(scope="session")
def executed(run_dir):
    """Every report notebook executed (fast), in one build folder as `make report` lays it out: (folder, name ->
    executed notebook). The explorer apart (not in the PDF)."""

    def build(folder):
        for path in REPORT_NOTEBOOKS:
            (folder / f"{path.stem}.ipynb").symlink_to(executed_notebook(run_dir, path.stem))

    build_dir = once(run_dir, "report-build", build)
    return build_dir, {p.stem: build_dir / f"{p.stem}.ipynb" for p in REPORT_NOTEBOOKS}


def test_there_are_the_report_notebooks_and_the_explorer():
    assert [p.stem for p in NOTEBOOKS] == ["00_summary", "01_model", "02_gains", "03_closed_loop", "04_safety",
                                          "05_robustness", "06_device", "07_compare", "08_arm", "09_patient",
                                          "10_laws", "11_appendix",
                                          "explore"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_a_clean_thin_source(path):
    nb = jupytext.read(path)
    assert any("parameters" in c.metadata.get("tags", []) for c in nb.cells), "no parameters cell"
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code")
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert not re.search(r"^\s*(def|class) ", code, re.M), "a notebook owns no logic: no functions or classes"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes_without_errors(path, run_dir):
    name = path.stem
    nb = nbformat.read(executed_notebook(run_dir, name), as_version=4)
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors, name
    # a library's warning would be typeset into the report: none may reach a cell's output
    warned = [o.get("text", "") for c in nb.cells for o in c.get("outputs", [])
              if o.get("output_type") == "stream" and "Warning" in o.get("text", "")]  # fmt: skip
    assert not warned, (name, warned)
    figures = sum("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
    widgets = sum("application/vnd.jupyter.widget-view+json" in o.get("data", {}) for c in nb.cells
                  for o in c.get("outputs", []))  # fmt: skip
    if name == "explore":
        assert widgets >= 1, name
    elif name not in ("00_summary", "11_appendix"):  # text only: the summary and the reference tables
        assert figures >= 1, name


def _pdf_text(pdf, *args):
    return subprocess.run(["pdftotext", *args, str(pdf), "-"], capture_output=True, text=True, check=True).stdout


def _render(build, pdf, design="paper"):
    if not shutil.which("xelatex") or not shutil.which("pdftotext"):
        pytest.fail("xelatex and pdftotext are needed (make test installs them: tools/ensure_tex.sh)")
    r = subprocess.run([sys.executable, "-m", "exo_design.report", str(build), str(pdf), "--design", design,
                        "--scenarios", "paper"], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    return pdf


@pytest.fixture(scope="session")
def report(executed, run_dir):
    build, _ = executed
    return once(run_dir, "report-pdf", lambda folder: _render(build, folder / "report.pdf")) / "report.pdf"


def test_the_pdf_report_builds_and_holds_what_it_should(report):
    pdf = report
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
    pages = int(re.search(r"Pages:\s+(\d+)", info).group(1))
    assert 10 <= pages <= 80, pages
    text = _pdf_text(pdf)
    for title in ("Contents", "The exoskeleton model", "Gains and certificate", "experiment", "Safety", "Robustness",
                  "Audit against the derivation from link data", "claims against the measurements",
                  "The controller on the device", "Design against baseline", "Reference tables"):  # fmt: skip
        assert title in text, title
    cert = subprocess.run([sys.executable, "-m", "exo_design.cli", "certify", "paper"], capture_output=True, text=True)
    eps = re.search(r"eps\* \(casadi\)\s+(\S+)", cert.stdout).group(1)
    assert eps in text, f"the certified eps* {eps} is not in the report"
    assert "ε" in text and "θ" in text  # Greek letters survive in the prose
    assert "exo_design version" in text and "git commit" in text
    log = (pdf.parent / "latex" / "report.log").read_text(errors="replace")
    assert "Missing character" not in log


def _pages(pdf):
    return _pdf_text(pdf).split("\f")


def test_the_summary_comes_first_and_fits_in_two_pages(report):
    pages = _pages(report)
    assert "design review" in pages[0] and "git commit" in pages[0]  # the title page
    assert pages[1].lstrip().startswith("Summary"), pages[1][:200]
    contents = next(i for i, p in enumerate(pages) if p.lstrip().startswith("Contents"))
    assert contents in (2, 3), f"the summary takes {contents - 1} pages"
    summary = "\n".join(pages[1:contents])
    for part in ("Design", "Verdict:", "Lemma 1", "LMI", "sampled loop", "Certified ε window", "Requirements",
                 "worst value", "tracking", "observer", "The paper’s claims", "Findings that count", "dead zone",
                 "Gains and certificate", "Design against baseline"):  # fmt: skip
        assert part in summary, part
    # The long reference tables are in the appendix, after every section (the body begins after the contents'
    # pages, which the leaders' dots mark)
    end = contents
    while end + 1 < len(pages) and re.search(r"(\. ){4}", pages[end + 1]):
        end += 1
    body = "\n".join(pages[end + 1:])
    appendix = body.index("The long tables the sections refer to")
    assert (body.index("Design against baseline") < body.index("Another arm, given only as URDF")
            < body.index("The patient on the links") < appendix)
    arm = body[body.index("Another arm, given only as URDF"):appendix]
    for part in ("shoulder_yaw", "upper_arm_length", "prismatic", "second-arm", "What n does to the certificate"):
        assert part in arm, part
    assert "Explicit constants: printed" in body[appendix:] and "Explicit constants: printed" not in body[:appendix]
    assert "Model forms at the reference states" in body[appendix:]


def test_no_table_number_runs_into_its_neighbour(executed, report):
    # Every number-only cell of every table the notebooks show is a whole word of the PDF's text: a
    # cell squeezed into its neighbour would come out glued to it ("0.0004322880.00043").
    from exo_design.report.typeset import table_numbers

    _, paths = executed
    words = set(_pdf_text(report).replace("\u2212", "-").split())
    cells = []
    for path in paths.values():
        nb = nbformat.read(path, as_version=4)
        for c in nb.cells:
            for o in c.get("outputs", []):
                data = o.get("data", {})
                if "text/latex" in data and "text/markdown" in data:
                    cells += table_numbers(data["text/markdown"])
    assert len(cells) > 300, len(cells)
    missing = sorted({x for x in cells if x.replace(" %", "") not in words})
    assert not missing, missing[:20]


def test_the_comparison_report_builds(tmp_path):
    # make report DESIGN=clinical-tuned BASELINE=paper at fast parameters: the summary and the comparison.
    build = tmp_path / "build"
    build.mkdir()
    for stem in ("00_summary", "07_compare"):
        params = {"design": "clinical-tuned", "check_dir": str(tmp_path / "check")}
        if stem == "07_compare":
            params["baseline"] = "paper"
        _execute(REPO / "notebooks" / f"{stem}.py", build, **params)
    text = _pdf_text(_render(build, tmp_path / "compare.pdf", design="clinical-tuned"))
    assert "Design clinical-tuned" in text
    assert "clinical-tuned under review, beside the baseline paper" in text
    for row in ("ε* by Lemma 1", "ε* by the LMI", "sampled ε_min", "certified ε window", "every requirement"):
        assert row in text, row
    assert text.count("clinical-tuned") >= 6 and "Both designs on run" in text


def test_the_site_shows_the_executed_notebooks(executed, tmp_path):
    """After the notebooks ran (here fast; `make report` in full), the site's review pages are those executed
    notebooks: their figures and tables, no note about the source, and still no warning."""
    import sys

    sys.path.insert(0, str(REPO / "docs" / "_ext"))
    from test_docs import build_site

    build, _ = executed
    out = tmp_path / "html"
    build_site(out, EXO_DOCS_EXECUTED=str(build))
    pages = {p.stem: (out / "_generated" / "review" / f"{p.stem}.html").read_text() for p in REPORT_NOTEBOOKS}
    assert not [s for s, page in pages.items() if "This page shows the notebook" in page]
    figures = [s for s, page in pages.items() if "<img" in page]
    assert {"01_model", "02_gains", "03_closed_loop", "08_arm"} <= set(figures), figures
    assert "<table" in pages["00_summary"]  # the summary's Markdown tables, parsed as MyST
    assert "every page shows its outputs" in (out / "_generated" / "review" / "index.html").read_text()
