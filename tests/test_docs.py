"""The documentation (issue 25): a README of one screen, the changelog and version, the Sphinx site built with
warnings as errors, its generated command-line reference, and the README's commands run as written."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from conftest import REPO, once

sys.path.insert(0, str(REPO / "docs" / "_ext"))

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


def build_site(out, **env):
    """Build the site into ``out`` as ``make docs`` does (warnings as errors); the build's stderr."""
    r = subprocess.run([sys.executable, "-m", "sphinx", "-q", "-W", "--keep-going", "-b", "html", str(REPO / "docs"),
                        str(out), "-d", str(out.parent / "doctrees")], capture_output=True, text=True,
                       env={**os.environ, **env})  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stderr.strip() == "", r.stderr  # no warning at all
    assert (out / "index.html").is_file()
    return r.stderr


@pytest.fixture(scope="session")
def site(run_dir):
    """The site, its review notebooks shown as sources (the suite does not run the report); built once a run."""
    return once(run_dir, "site", lambda folder: build_site(folder / "html", EXO_DOCS_NOTEBOOKS="source")) / "html"


def test_the_site_builds_without_a_warning_and_lists_every_subcommand(site):
    out = site
    from exo_design.cli import _parser

    parser = _parser()
    names = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction").choices
    cli = (out / "_generated" / "cli.html").read_text()
    for name in names:
        assert f"exo-design {name}" in cli, name
    api = (out / "api.html").read_text()
    assert "build_model" in api and "read_urdf" in api and "recursive_functions" in api


def test_every_file_kind_has_a_page_naming_every_field_the_loader_accepts(site):
    """The format pages are generated from the schemas, which are built from the loaders' tables: every key of
    every table appears on its kind's page, with the editor's how-to for the TOML kinds."""
    from exo_design import campaign, requirements
    from exo_design.design.certificate import FIELDS
    from exo_design.design.spec import SECTIONS as DESIGN
    from exo_design.formats import KINDS
    from exo_design.formats import schema as law_schema
    from exo_design.sim import scenario_format as scenario

    tables = {"design": DESIGN, "scenario": scenario.SECTIONS, "campaign": campaign.SECTIONS,
              "requirements": requirements.SECTIONS,
              "certificate": {t: (frozenset(), frozenset(k.rstrip("?") for k in f)) for t, f in FIELDS.items()},
              "law-certificate": {"": (frozenset(), frozenset(law_schema("law-certificate")["properties"])),
                                  "claims": (frozenset(), frozenset({"tracking", "disturbed", "torque_limits",
                                                                     "sampled", "equilibrium", "set_point"}))}}
    for kind in KINDS:
        page = (site / "_generated" / "formats" / f"{kind}.html").read_text()
        for section, (req, opt) in tables[kind].items():
            for key in req | opt:
                assert f">{key}<" in page, (kind, section, key)
        assert f"{kind}.schema.json" in page and ("taplo" in page) == ("certificate" not in kind), kind


def test_the_review_notebooks_are_pages(site):
    """Every notebook of the report is a page under "The review", listed in its index; without the report's
    executed notebooks a page shows the source and says how to get the outputs."""
    from review_notebooks import NOTE, review_notebooks

    stems = [p.stem for p in review_notebooks(REPO)]
    assert stems[0] == "00_summary" and len(stems) == 12
    index = (site / "_generated" / "review" / "index.html").read_text()
    for stem in stems:
        page = (site / "_generated" / "review" / f"{stem}.html").read_text()
        assert "This page shows the notebook" in page and "<img" not in page, stem
        assert f'href="{stem}.html"' in index, stem
    assert NOTE.startswith("*This page shows the notebook's source")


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
    """Each command of the tour, in a scratch folder, exits 0 (check and a baseline's certify: 0 or 1, their
    verdicts); the slow searches run
    with fewer runs (check) or are only parsed (tune: the shipped tune's own tests run it)."""
    cmds = _tour()
    assert [c[0] for c in cmds] == ["certify", "verify", "simulate", "simulate", "plot", "check", "tune", "check",
                                    "certify", "model", "export"]  # fmt: skip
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
        verdict = args[0] == "check" or args[:2] == ["certify", "clinical-ct"]  # exit 1 is a verdict: not certified
        assert r.returncode in ((0, 1) if verdict else (0,)), (args, r.stdout[-2000:], r.stderr[-2000:])


# --- the how-to guides' examples, run as written --------------------------------------------------------------------
HOWTO = sorted((REPO / "docs" / "howto").glob("*.md"))
_FENCE = re.compile(r"^```(?:\{code-block\} (?P<lang>\S+)|(?P<console>console))\n(?P<body>.*?)^```$", re.M | re.S)
_EXIT = re.compile(r"#\s*exit (\d+)\s*$")


def _steps(page):
    """The page's files (code blocks with a ``:caption:``, written under that name) and commands (``$`` lines of
    console blocks, each expected to exit 0, or N when it ends in ``# exit N``), in the page's order."""
    steps = []
    for m in _FENCE.finditer(page.read_text()):
        body = m.group("body")
        if m.group("console"):
            for line in body.splitlines():
                if line.startswith("$ "):
                    e = _EXIT.search(line)
                    steps.append(("run", line[2:], int(e.group(1)) if e else 0))
        else:
            head, _, text = body.partition("\n\n")
            name = next((x.split(":", 2)[2].strip() for x in head.splitlines() if x.startswith(":caption:")), None)
            if name:
                steps.append(("file", name, text))
    return steps


def _script(steps):
    """One bash script for a page (background jobs, a scheduler, live across its commands)."""
    out = ["set -u", "trap 'kill $(jobs -p) 2>/dev/null; wait 2>/dev/null' EXIT"]
    for kind, a, b in steps:
        if kind == "file":
            continue
        out.append(a)
        if a.rstrip().endswith("&"):  # a server: wait until the port it names answers (at most 60 s)
            port = re.search(r"--port (\d+)", a)
            if port:
                out.append(f"for i in $(seq 300); do (exec 3<>/dev/tcp/127.0.0.1/{port.group(1)}) 2>/dev/null && "
                           "break; sleep 0.2; done")  # fmt: skip
            continue
        out.append(f"rc=$?; if [ $rc -ne {b} ]; then echo \"exit $rc, expected {b}: \"{shlex.quote(a)} >&2; exit 1; fi")
    return "\n".join(out) + "\n"


def test_every_guide_has_examples_and_the_site_lists_it():
    index = (REPO / "docs" / "index.md").read_text()
    assert {p.stem for p in HOWTO} == {"certify", "arm", "tune", "device", "cluster"}
    for page in HOWTO:
        assert f"howto/{page.stem}" in index
        assert any(k == "run" for k, *_ in _steps(page)), page.name


@pytest.mark.parametrize("page", HOWTO, ids=lambda p: p.stem)
def test_the_guides_examples_run_as_written(page, tmp_path):
    """Each guide in an empty folder: its files written, its commands run in order with the package's
    environment on the PATH, each exiting as the page says."""
    steps = _steps(page)
    for kind, name, text in steps:
        if kind == "file":
            (tmp_path / name).write_text(text)
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "MPLBACKEND": "Agg"}  # fmt: skip
    r = subprocess.run(["bash", "-c", _script(steps)], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=900)  # fmt: skip
    assert r.returncode == 0, (r.stdout[-3000:], r.stderr[-3000:])
