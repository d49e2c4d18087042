"""Every notebook executes (jupytext source -> papermill, with its fast parameters)."""

from __future__ import annotations

import jupytext
import nbformat
import papermill
import pytest
from conftest import REPO

NOTEBOOKS = sorted((REPO / "notebooks").glob("*.py"))


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, tmp_path):
    nb = jupytext.read(path)
    assert any("parameters" in c.metadata.get("tags", []) for c in nb.cells), "no parameters cell"
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code")
    src = tmp_path / f"{path.stem}.ipynb"
    nbformat.write(nb, src)
    out = tmp_path / f"{path.stem}.out.ipynb"
    papermill.execute_notebook(str(src), str(out), parameters={"fast": True}, progress_bar=False, cwd=str(REPO))
    executed = nbformat.read(out, as_version=4)
    errors = [o for c in executed.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
