"""The exo-design command line: outputs, files written, one-line errors and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import SHIPPED_CONSTANTS
from conftest import cli as _run

from exo_design.cli import main


def test_forms_lists_every_form_build_model_knows(capsys):
    from exo_design.model.core import FORMS
    from exo_design.model.forms import FORM_BUILDERS

    assert (*FORM_BUILDERS, "links") == FORMS  # the spelled-out list of core.py is the forms module's
    assert main(["forms"]) == 0
    listed = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert listed == list(FORMS)


def test_the_readme_python_snippet_runs():
    """The README's five-line API example, executed as written (it once raised NameError)."""
    from conftest import REPO

    text = (REPO / "README.md").read_text()
    block = text.split("## Python API in five lines", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)  # our own README, not user input
    assert scope["qdd"].shape == (5,) and scope["M"].shape == (5, 5)


def test_simulate_and_claims_say_the_same_in_the_same_words():
    from exo_design.cli.run_cmds import _metrics_lines
    from exo_design.report.claims import evaluate_claims
    from exo_design.sim import load_scenario, simulate

    adaptive = simulate(scenario=load_scenario("paper", ["horizon=6.0"]))
    fixed = simulate(scenario=load_scenario("paper-no-adaptation", ["horizon=6.0"]))
    claims = {c.claim: c for c in evaluate_claims(adaptive, fixed)}
    lines = _metrics_lines(dict(adaptive.metrics))
    tracking = next(x for x in lines if x.startswith("tracking"))
    estimates = next(x for x in lines if x.startswith("estimates"))
    assert claims["uncertainties accommodated"].measured in tracking
    assert claims["rates estimated"].measured in estimates
    m = adaptive.metrics
    verdict = claims["uncertainties accommodated"].verdict
    assert (verdict == "reproduced") == (m["settle_time_before_fault"] is not None and m["settle_time_before_fault"] <= 3.5)


def test_audit_findings_on_c_name_the_papers_cells_and_symbols(capsys):
    from exo_design.audit import run_audit

    report = run_audit()
    by = {(f.form, f.entry): f for f in report.findings}
    # h1 = (C qd)_1: the term qd1 qd2 comes from C11 = c1 qd2 of the printed C (section 2.1).
    assert by[("printed", "h1[qd1*qd2]")].paper_symbols == "C11: c1 qd2"
    assert by[("printed", "h4[qd1*qd3]")].paper_symbols == "C43: c11 qd1"
    assert all(f.paper_symbols for f in report.findings if f.form in ("paper", "printed") and f.entry.startswith("h"))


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
        (["model", "full", "--q", "1,2,3"], "expected 5 numbers (the model has 5 joints)"),
        (["model", "full", "--q", "1,2,3,4,x"], "expected comma-separated numbers"),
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


def test_progress_in_a_log_file_is_a_start_line_and_an_end_line(tmp_path):
    """When standard error is not a terminal, no redrawn bar fills the log: `exo-design simulate paper --out X.nc
    2> log` leaves at most 3 lines, counting a carriage return as a line end (issue 25)."""

    log = tmp_path / "log"
    with open(log, "w") as err:
        r = subprocess.run([sys.executable, "-m", "exo_design.cli", "simulate", "paper", "--out", "X.nc"],
                           stdout=subprocess.DEVNULL, stderr=err, cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0
    text = log.read_text()
    lines = text.replace("\r\n", "\n").replace("\r", "\n").splitlines()
    assert len(lines) <= 3, text
    assert lines[0].startswith("simulating paper: started") and "done" in lines[-1], text
