"""Every notebook executes with its fast parameters, and the PDF report builds from them."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import jupytext
import nbformat
import papermill
import pytest
from conftest import REPO

NOTEBOOKS = sorted((REPO / "notebooks").glob("*.py"))


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """Execute every notebook once (fast); name -> executed notebook path."""
    build = tmp_path_factory.mktemp("build")
    out = {}
    for path in NOTEBOOKS:
        nb = jupytext.read(path)
        src = build / f"{path.stem}.source.ipynb"
        nbformat.write(nb, src)
        dst = build / f"{path.stem}.ipynb"
        params = {"fast": True}
        if path.stem == "05_robustness":
            params["campaign_dir"] = str(build / "campaign")
        papermill.execute_notebook(str(src), str(dst), parameters=params, progress_bar=False, cwd=str(REPO))
        out[path.stem] = dst
    return build, out


def test_there_are_the_seven_notebooks():
    assert [p.stem for p in NOTEBOOKS] == ["01_model", "02_gains", "03_closed_loop", "04_safety", "05_robustness",
                                          "06_device", "07_tuned"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_a_clean_thin_source(path):
    nb = jupytext.read(path)
    assert any("parameters" in c.metadata.get("tags", []) for c in nb.cells), "no parameters cell"
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code")
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert not re.search(r"^\s*(def|class) ", code, re.M), "a notebook owns no logic: no functions or classes"


def test_notebooks_execute_without_errors(executed):
    _, paths = executed
    for name, path in paths.items():
        nb = nbformat.read(path, as_version=4)
        errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
        assert not errors, name
        figures = sum("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
        assert figures >= 1, name


def test_the_pdf_report_builds_and_holds_what_it_should(executed, tmp_path):
    if not shutil.which("xelatex") or not shutil.which("pdftotext"):
        pytest.fail("xelatex and pdftotext are needed (make test installs them: tools/ensure_tex.sh)")
    build, _ = executed
    pdf = tmp_path / "report.pdf"
    r = subprocess.run([sys.executable, "-m", "exo_design.report", str(build), str(pdf), "--design", "paper",
                        "--scenarios", "paper"], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    info = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True).stdout
    pages = int(re.search(r"Pages:\s+(\d+)", info).group(1))
    assert 10 <= pages <= 80, pages
    text = subprocess.run(["pdftotext", str(pdf), "-"], capture_output=True, text=True, check=True).stdout
    for title in ("Contents", "The exoskeleton model", "Gains and certificate", "experiment", "Safety", "Robustness",
                  "Audit against the derivation from link data", "claims against the measurements",
                  "The controller on the device", "Tuned design"):  # fmt: skip
        assert title in text, title
    cert = subprocess.run([sys.executable, "-m", "exo_design.cli", "certify", "paper"], capture_output=True, text=True)
    eps = re.search(r"eps\* \(casadi\)\s+(\S+)", cert.stdout).group(1)
    assert eps in text, f"the certified eps* {eps} is not in the report"
    assert "ε" in text and "θ" in text  # Greek letters survive in the prose
    assert "exo_design version" in text and "git commit" in text
    log = (tmp_path / "latex" / "report.log").read_text(errors="replace")
    assert "Missing character" not in log
