"""A Sphinx extension: the command-line reference, generated from the argparse parser so that it cannot drift.

At ``builder-inited`` it writes ``_generated/cli.md``: one section ``exo-design NAME`` per subcommand with the usage
and every option's help, as ``exo-design NAME --help`` prints them.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:  # argparse keeps its subparsers here; there is no public accessor
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _section(name: str, sub: argparse.ArgumentParser, depth: int = 2) -> list[str]:
    out = [f"{'#' * depth} exo-design {name}", "", "```text", sub.format_help().rstrip(), "```", ""]
    for child, p in _subcommands(sub).items():
        out += _section(f"{name} {child}", p, depth + 1)
    return out


def write_reference(out: Path) -> Path:
    """Write the reference page (Markdown) and return its path."""
    from exo_design.cli import _parser

    parser = _parser()
    lines = ["# Command-line reference", "",
             "Generated from the parser of `exo_design.cli` when the documentation is built: each section is what "
             "`exo-design NAME --help` prints.", "", "```text", parser.format_help().rstrip(), "```", ""]  # fmt: skip
    for name, sub in _subcommands(parser).items():
        lines += _section(name, sub)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = "\n".join(lines) + "\n"
    if not out.exists() or out.read_text() != text:
        out.write_text(text)
    return out


def _inited(app: Any) -> None:
    write_reference(Path(app.srcdir) / "_generated" / "cli.md")


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _inited)
    return {"parallel_read_safe": True, "version": "1"}
