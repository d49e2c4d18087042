"""A Sphinx extension: the pages generated from the code itself, so that they cannot drift from it.

At ``builder-inited`` it writes

* ``_generated/cli.md``: one section ``exo-design NAME`` per subcommand with the usage and every option's help,
  as ``exo-design NAME --help`` prints them (the argparse parser);
* ``_generated/design-format.md``: the design file, field by field, from its JSON Schema
  (:func:`exo_design.design.schema.design_schema`, which reads the loader's own tables), and the schema itself.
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


def _describe(field: dict[str, Any]) -> tuple[str, str]:
    """(type, range or choices) of a field's schema, for the table."""
    if "enum" in field:
        return "one of", ", ".join(f"`{v}`" for v in field["enum"])
    if "const" in field:
        return "constant", f"`{field['const']}`"
    if "anyOf" in field:
        parts = [_describe(f) for f in field["anyOf"]]
        return " or ".join(p[0] for p in parts), "; ".join(p[1] for p in parts if p[1])
    kind = field.get("type", "")
    if kind == "array":
        item_type, item_range = _describe(field.get("items", {}))
        size = ""
        if field.get("minItems") == field.get("maxItems") and "minItems" in field:
            size = f" of {field['minItems']}"
        return f"list{size} ({item_type})", item_range
    lo = field.get("minimum", field.get("exclusiveMinimum"))
    hi = field.get("maximum")
    if lo is None and hi is None:
        return kind, ""
    left = "(" if "exclusiveMinimum" in field else "["
    low = "-inf" if lo is None else f"{lo:g}"
    high = "inf" if hi is None else f"{hi:g}"
    return kind, f"{left}{low}, {high}]"


def write_design_format(out: Path) -> Path:
    """The design file's reference page (Markdown), from its JSON Schema."""
    import json

    from exo_design.design.schema import design_schema

    schema = design_schema()
    lines = ["# The design file", "",
             "Generated from the JSON Schema that `exo-design schema design` prints, which is built from the tables "
             "the loader checks a design against (`exo_design.design.spec.SECTIONS` and `LIMITS`): what this page "
             "says a field accepts is what the loader accepts. The loader also checks what a schema cannot say (a "
             "conjugate pair of poles, `rho_max >= rho_min`, `d = \"optimize\"` with `d_bounds`).", "",
             f"Required sections: {', '.join(f'`[{s}]`' for s in schema['required'])}.", ""]  # fmt: skip
    for section, sub in schema["properties"].items():
        lines += [f"## [{section}]", "", "| field | required | type | range or choices | unit, notes |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for key, field in sub["properties"].items():
            kind, rng = _describe(field)
            req = "yes" if key in sub.get("required", ()) else ""
            note = field.get("description", "").replace("|", "\\|")
            lines.append(f"| `{key}` | {req} | {kind} | {rng.replace('|', '/')} | {note} |")
        lines.append("")
    lines += ["## Checking a design in an editor", "",
              "Write the schema next to your designs and point Taplo (or the VS Code extension Even Better TOML, "
              "which uses it) at it:", "", "```text", "exo-design schema design > design.schema.json", "```", "",
              "then either put this line first in a design file:", "", "```toml",
              "#:schema ./design.schema.json", "```", "",
              "or add a rule to `.taplo.toml` at the root of your project:", "", "```toml", "[[rule]]",
              'include = ["designs/*.toml"]', 'schema = { path = "./design.schema.json" }', "```", "",
              "`taplo check designs/*.toml` then validates every file, and the editor completes section and field "
              "names and shows each field's range.", "", "## The schema", "", "```json",
              json.dumps(schema, indent=2), "```", ""]  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    text = "\n".join(lines)
    if not out.exists() or out.read_text() != text:
        out.write_text(text)
    return out


def _inited(app: Any) -> None:
    write_reference(Path(app.srcdir) / "_generated" / "cli.md")
    write_design_format(Path(app.srcdir) / "_generated" / "design-format.md")


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _inited)
    return {"parallel_read_safe": True, "version": "1"}
