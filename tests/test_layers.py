"""The package reads as model -> control -> design -> simulation -> campaign/tune -> report: no import runs back up.

Every import of every module (at the top and inside functions) is read with ``ast`` and resolved to
the package module it names; a module may import its own layer or the layers below it, never one
above. The layers are stated here, apart from the code they check.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from conftest import REPO

PACKAGE = REPO / "exo_design"

#: Top-level module or subpackage of exo_design -> its layer (0 is the bottom).
LAYERS: dict[str, int] = {
    **dict.fromkeys(("version", "errors", "fmt", "io", "config", "cache", "signals", "jit", "parameters", "data"), 0),
    **dict.fromkeys(("model", "patient"), 1),  # the wearer's segments are composed into the model's links
    "audit": 2,
    "control": 3,  # the laws and their parameters' schema: a design names one, the simulation runs it
    "design": 4,
    "sim": 5,
    **dict.fromkeys(("campaign", "campaign_summary", "requirements", "check", "tune", "noise", "export", "formats"),
                   6),
    "report": 7,
    **dict.fromkeys(("cli", "__init__", "__main__"), 8),
}
NAMES = {v: k for k, v in {"base": 0, "model": 1, "audit": 2, "control": 3, "design": 4, "simulation": 5,
                           "campaign/tune": 6, "report": 7, "interface": 8}.items()}  # fmt: skip


def _module_name(path: Path) -> list[str]:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return parts[:-1] if parts[-1] == "__init__" else parts


def _targets(path: Path) -> list[tuple[int, list[str]]]:
    """(line, dotted parts) of every exo_design module that ``path`` imports."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = _module_name(path)
    package = here if path.name == "__init__.py" else here[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name.split(".")) for a in node.names if a.name.split(".")[0] == "exo_design"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                mod = base + (node.module.split(".") if node.module else [])
            else:
                mod = node.module.split(".") if node.module else []
            if mod[:1] != ["exo_design"]:
                continue
            if len(mod) == 1:  # from exo_design import x: the package's facade, or a subpackage x
                out += [(node.lineno, ["exo_design", a.name]) for a in node.names]
            else:
                out.append((node.lineno, mod))
    return out


def _layer(parts: list[str]) -> int:
    top = parts[1] if len(parts) > 1 else "__init__"
    if top not in LAYERS:
        top = "__init__" if not (PACKAGE / top).exists() and not (PACKAGE / f"{top}.py").exists() else top
    assert top in LAYERS, f"exo_design.{top} has no layer in tests/test_layers.py"
    return LAYERS[top]


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer():
    tops = {p.relative_to(PACKAGE).parts[0].removesuffix(".py") for p in MODULES}
    assert tops <= set(LAYERS), sorted(tops - set(LAYERS))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_import_runs_back_up_the_layers(path):
    mine = _layer(_module_name(path))
    upward = [f"line {line}: {'.'.join(t)} ({NAMES[_layer(t)]}) from a {NAMES[mine]} module"
              for line, t in _targets(path) if _layer(t) > mine]  # fmt: skip
    assert not upward, upward


def test_the_walk_sees_relative_and_lazy_imports():
    # The checker itself: a relative import inside a function resolves, and an upward one is caught.
    found = dict(_targets(PACKAGE / "design" / "certificate" / "certify.py"))
    assert ["exo_design", "version"] in found.values()
    assert any(t[:2] == ["exo_design", "design"] for t in found.values())
    assert _layer(["exo_design", "report", "review"]) > _layer(["exo_design", "campaign"])


def test_the_version_comes_from_a_leaf_module():
    # exo_design/version.py imports nothing of the package, and whoever needs the version imports it from there
    assert not _targets(PACKAGE / "version.py")
    for path in MODULES:
        if path.name == "__init__.py" and path.parent == PACKAGE:
            continue
        text = path.read_text(encoding="utf-8")
        assert "from .. import __version__" not in text and "from . import __version__" not in text, path
        assert "exo_design import __version__" not in text, path
