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


def test_every_name_the_benchmarks_and_notebooks_import_from_the_package_exists():
    """`make bench` and the notebooks import inside functions and cells, where ruff cannot see a name that a refactor
    removed (the law move took `controller_step_function` out of exo_design.sim.sampled and `make bench` failed on
    it): every ``from exo_design... import name`` there names something the module has."""
    import ast
    import importlib.util

    missing = []
    for path in [*(REPO / "benchmarks").glob("*.py"), *(REPO / "notebooks").glob("*.py")]:  # percent format: Python
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("exo_design"):
                module = importlib.import_module(node.module)
                package = hasattr(module, "__path__")  # a name there may be a submodule not imported yet
                missing += [f"{path.name}:{node.lineno}: {node.module}.{a.name}" for a in node.names
                            if not hasattr(module, a.name)
                            and not (package and importlib.util.find_spec(f"{node.module}.{a.name}"))]  # fmt: skip
    assert not missing, missing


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


def test_every_data_file_the_package_tracks_is_in_its_package_data():
    """A wheel carries only what ``[tool.setuptools.package-data]`` names: every non-Python file git tracks under
    exo_design/ must match one of its globs (resolved as setuptools does, relative to the package's folder), or a
    non-editable install would miss it (the anthropometric and range tables once did)."""
    import tomllib

    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    globs = config["tool"]["setuptools"]["package-data"]
    covered = set()
    for package, patterns in globs.items():
        root = REPO / package.replace(".", "/")
        for pattern in patterns:
            covered |= {p.relative_to(REPO).as_posix() for p in root.glob(pattern) if p.is_file()}
    tracked = subprocess.run(["git", "ls-files", "exo_design"], cwd=REPO, capture_output=True, text=True,
                             check=True).stdout.split()
    data = {f for f in tracked if not f.endswith(".py")}
    assert data, "git lists no data files under exo_design/"
    assert data <= covered, f"not in package-data: {sorted(data - covered)}"
