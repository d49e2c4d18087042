"""The exo-design command line: outputs, files written, one-line errors and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import SHIPPED_CONSTANTS

from exo_design.cli import main


def _run(*args):
    return subprocess.run([sys.executable, "-m", "exo_design.cli", *args], capture_output=True, text=True)


def test_forms_lists_the_three_forms(capsys):
    assert main(["forms"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in ("full", "paper", "printed"))


def test_parameters_json(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["parameters", "--which", "printed", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["which"] == "printed" and data["nominal"]["I13"] == -0.69
    assert any("Im3" in n for n in data["notes"])
    assert "Im3" in capsys.readouterr().out


def test_model_prints_the_reference_values(capsys):
    assert main(["model", "paper", "--q", "0,0,0,0,0", "--qd", "0,0,0,0,0"]) == 0
    out = capsys.readouterr().out
    assert "3.928" in out and "-36.951" in out


def test_tables_writes_markdown_and_json(tmp_path):
    assert main(["tables", "--out", str(tmp_path), "--grid", "13"]) == 0
    md = (tmp_path / "model_tables.md").read_text()
    tables = json.loads((tmp_path / "model_tables.json").read_text())
    assert len(tables) == 3 and "I13" in md
    rows = {(r[0], r[1], r[2]): r[3] for r in tables[1]["rows"]}
    assert rows[("paper", "q = 0", "M11")] == pytest.approx(3.928, abs=1e-4)
    assert rows[("full", "test point", "G5")] == pytest.approx(0.02448, abs=1e-4)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["model", "puma"], "full, paper, printed"),
        (["model", "full", "--q", "1,2,3"], "5 finite comma-separated numbers"),
        (["model", "full", "--q", "1,2,3,4,x"], "5 comma-separated numbers"),
        (["parameters", "--which", "best"], "invalid choice"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, needle):
    r = _run(*args)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr and "Traceback" not in r.stderr


def test_bad_parameter_file_exits_2_naming_file_and_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(SHIPPED_CONSTANTS.read_text().replace("value = -37.2", "value = nan", 1))
    r = _run("parameters", "--file", str(f))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert str(f) in r.stderr and "constants.g1.value" in r.stderr
    r = _run("model", "full", "--params", str(tmp_path / "none.toml"))
    assert r.returncode == 2 and "no such file" in r.stderr


def test_version():
    r = _run("--version")
    assert r.returncode == 0 and "exo_design" in r.stdout
