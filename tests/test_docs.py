"""The documentation (issue 25): a README of one screen, the changelog and version, the Sphinx site built with
warnings as errors, its generated command-line reference, and the README's commands run as written."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
import tomllib

from conftest import REPO

from exo_design.version import __version__


def test_the_readme_is_one_screen_with_the_three_commands():
    text = (REPO / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    for cmd in ("make report", "make test", "make docs"):
        assert cmd in text, cmd
    assert "issue 1" not in text and "(issue" not in text  # history lives in the changelog


def test_the_version_and_the_changelog_agree():
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert meta["version"] == __version__ == "0.2.0"
    log = (REPO / "CHANGELOG.md").read_text()
    assert re.search(rf"^## \[{re.escape(__version__)}\] - \d{{4}}-\d\d-\d\d$", log, re.M)
    assert "## [Unreleased]" in log and "Keep a Changelog" in log


def test_the_site_builds_without_a_warning_and_lists_every_subcommand(tmp_path):
    out = tmp_path / "html"
    r = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-W", "--keep-going", "-b", "html", str(REPO / "docs"),
                        str(out), "-d", str(tmp_path / "doctrees")], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stderr.strip() == "", r.stderr  # no warning at all
    assert (out / "index.html").is_file()
    from exo_design.cli import _parser

    parser = _parser()
    names = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction").choices
    cli = (out / "_generated" / "cli.html").read_text()
    for name in names:
        assert f"exo-design {name}" in cli, name
    fmt = (out / "_generated" / "design-format.html").read_text()
    assert "rho_min" in fmt and "design.schema.json" in fmt  # the field table and the editor's how-to
    api = (out / "api.html").read_text()
    assert "build_model" in api and "read_urdf" in api and "recursive_functions" in api


def _tour() -> list[list[str]]:
    """The tour's commands, as the README writes them (indented lines starting with .venv/bin/exo-design)."""
    text = (REPO / "README.md").read_text().split("## A five-minute tour", 1)[1].split("\n## ", 1)[0]
    cmds = []
    for line in text.splitlines():
        line = line.split("  #", 1)[0].strip()
        if line.startswith(".venv/bin/exo-design "):
            cmds.append(shlex.split(line)[1:])
    return cmds


def test_the_readme_tour_runs_as_written(tmp_path):
    """Each command of the tour, in a scratch folder, exits 0 (check: 0 or 1, its verdict); the slow searches run
    with fewer runs (check) or are only parsed (tune: the shipped tune's own tests run it)."""
    cmds = _tour()
    assert [c[0] for c in cmds] == ["certify", "verify", "simulate", "simulate", "plot", "check", "tune", "model",
                                    "export"]  # fmt: skip
    for args in cmds:
        if args[0] == "tune":
            args = [*args, "--help"]
        if args[0] == "check":
            args = [*args, "--runs", "2", "--workers", "0"]
        if args[0] == "model":
            args = ["model", "links", "--links", str(REPO / "exo_design" / "data" / "arms" / "second_arm.urdf"),
                    "--engine", "recursive"]  # the README's my_arm.urdf is the reader's own file
        r = subprocess.run([sys.executable, "-m", "exo_design.cli", *args], capture_output=True, text=True,
                           cwd=tmp_path)  # fmt: skip
        assert r.returncode in ((0, 1) if args[0] == "check" else (0,)), (args, r.stdout[-2000:], r.stderr[-2000:])
