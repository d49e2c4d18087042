"""Project hygiene that CI enforces: ruff, no pickle or eval, a light top-level import."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import REPO


def test_ruff_is_clean():
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "exo_design", "tests", "notebooks", "benchmarks"],
                       cwd=REPO, capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr


def test_no_pickle_eval_or_sympify_of_strings():
    bad = re.compile(r"\bimport pickle\b|\bpickle\.|(?<![\w.])(eval|exec|sympify|parse_expr|S)\(\s*[\w'\"]")
    for path in (REPO / "exo_design").rglob("*.py"):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            assert not bad.search(line), f"{path.relative_to(REPO)}:{n}: {line.strip()}"


def test_import_is_light():
    code = "import sys, exo_design; print(' '.join(m for m in ('sympy', 'casadi', 'matplotlib') if m in sys.modules))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == ""


def test_certification_does_not_import_sympy():
    """The design side needs casadi and python-control only; sympy is for the models (start-up time)."""
    code = "import sys, exo_design as ex; ex.certify('paper'); print('sympy' in sys.modules)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "False"
