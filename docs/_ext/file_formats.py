"""A Sphinx extension: one page per file kind, field by field, generated from its JSON Schema.

At ``builder-inited`` it writes ``_generated/formats/KIND.md`` for every kind of :data:`exo_design.formats.KINDS`
(design, scenario, campaign, requirements, certificate) and an index. The schemas are built from the tables the
loaders check against, so that what a page says a field accepts is what the loader accepts.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

#: What each page says first: the file, who reads it, what its loader checks beyond the schema.
INTRO = {
    "design": ("A controller design (TOML): the gains, Assumption 1-2's bounds, the Lyapunov weight, the switching "
               "law, and optionally the operating eps, the implementation, the controller's extras, the arm and the "
               "premises. `exo-design certify DESIGN` reads it. The loader also checks what a schema cannot say: a "
               "conjugate pair of poles, `rho_max >= rho_min`, `d = \"optimize\"` with `d_bounds`."),
    "scenario": ("What is simulated (TOML): the design, the plant and the controller's model, the reference, the "
                 "initial state, faults, the supervisor, limits, the solver and the implementation. `exo-design "
                 "simulate SCENARIO` reads it. A per-joint field is a number (every joint) or a list of one per "
                 "joint; the loader checks the count (5, or the arm's moving joints), that waypoint times increase, "
                 "that faults come before the horizon, and that `horizon / output_dt` stays within the stored "
                 "samples' limit."),
    "campaign": ("Many runs of a scenario (TOML), with varied plants, faults and initial states, on Dask. "
                 "`exo-design campaign CAMPAIGN --out DIR` reads it. The loader also checks that every interval "
                 "has low <= high, that the scenario has the faults a `[vary]` field moves, and that fault times end "
                 "before the horizon."),
    "requirements": ("What a design must meet on the exoskeleton (TOML), under which conditions (a campaign, in "
                     "`[conditions]`), and the search's settings. `exo-design check` and `exo-design tune` read it. "
                     "The loader also checks that every variable's box gives valid designs at both corners, that "
                     "the objective is one of the file's requirements, and that the validation seed is new."),
    "certificate": ("What `exo-design certify DESIGN --json OUT` writes and `exo-design verify OUT` reads (JSON). "
                    "The reader checks every table below for its required fields and their types; `verify` then "
                    "recomputes every number from the embedded design. A number JSON cannot hold (an unbounded eps) "
                    "is written as `null`."),
    "law-certificate": ("What `exo-design certify DESIGN --json OUT` writes for a baseline law's design (JSON; docs, "
                        "\"Control laws\"), and `exo-design verify OUT` recomputes from its embedded design: each "
                        "claim's verdict (`certified`, `not certified` or `not covered`), its bound and what it rests "
                        "on, and the route's evidence."),
}  # fmt: skip
TOML_KINDS = ("design", "scenario", "campaign", "requirements")


def _describe(field: dict[str, Any]) -> tuple[str, str]:
    """(type, range or choices) of a field's schema, for the table."""
    if "$ref" in field:
        name = field["$ref"].rsplit("/", 1)[-1]
        return ("a design table (the design file)", "") if name == "design-file" else ("table", f"see {_title(name)}")
    if "enum" in field:
        return "one of", ", ".join(f"`{v}`" for v in field["enum"])
    if "const" in field:
        return "constant", f"`{field['const']}`"
    for key in ("anyOf", "oneOf"):
        if key in field:
            parts = [_describe(f) for f in field[key]]
            kinds = list(dict.fromkeys(p[0] for p in parts))  # "table or table or table" reads as "table"
            return " or ".join(kinds), "; ".join(p[1] for p in parts if p[1])
    kind = field.get("type", "")
    if isinstance(kind, list):
        kind = " or ".join(kind)
    if kind == "array":
        item_type, item_range = _describe(field.get("items", {})) if "items" in field else ("any", "")
        size = ""
        if field.get("minItems") == field.get("maxItems") and "minItems" in field:
            size = f" of {field['minItems']}"
        elif "minItems" in field:
            size = f" of {field['minItems']} or more"
        return f"list{size} ({item_type})", item_range
    if kind == "object" and "propertyNames" in field:
        names = ", ".join(f"`{v}`" for v in field["propertyNames"].get("enum", ()))
        value = _describe(field["additionalProperties"]) if isinstance(field.get("additionalProperties"), dict) \
            else ("", "")  # fmt: skip
        return f"table of {value[0] or 'values'}", f"names: {names}" + (f"; each {value[1]}" if value[1] else "")
    lo = field.get("minimum", field.get("exclusiveMinimum"))
    hi = field.get("maximum")
    if lo is None and hi is None:
        return kind, ""
    left = "(" if "exclusiveMinimum" in field else "["
    low = "-inf" if lo is None else f"{lo:g}"
    high = "inf" if hi is None else f"{hi:g}"
    return kind, f"{left}{low}, {high}]"


def _title(name: str) -> str:
    """How a table is named in its file: ``[plant]``, ``[[fault]] kind = "friction"``, ``[requirements.torque]``."""
    head, _, kind = name.partition(".")
    if head == "fault":
        return f'`[[fault]]` with kind = "{kind}"'
    if head == "reference":
        return f'`[reference]` with kind = "{kind}"'
    return f"`[{name}]`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _table(obj: dict[str, Any], *, certificate: bool = False) -> list[str]:
    if certificate:  # written, not typed: every field is there unless marked optional, and no ranges
        lines = ["| field | type | what it is |", "|---|---|---|"]
        for key, field in obj.get("properties", {}).items():
            kind, rng = _describe(field)
            kind = kind.replace("table", "object") + ("" if key in obj.get("required", ()) else " (optional)")
            what = field.get("description", "") + (f" ({rng})" if rng and not rng.startswith("see") else "")
            lines.append(f"| `{key}` | {_cell(kind)} | {_cell(what)} |")
        return [*lines, ""]
    lines = ["| field | required | type | range or choices | unit, notes |", "|---|---|---|---|---|"]
    for key, field in obj.get("properties", {}).items():
        kind, rng = _describe(field)
        req = "yes" if key in obj.get("required", ()) else ""
        lines.append(f"| `{key}` | {req} | {_cell(kind)} | {_cell(rng)} | {_cell(field.get('description', ''))} |")
    return [*lines, ""]


def _tables(schema: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(title, object schema) of every table: the top level, the inline tables, then the schema's $defs."""
    props = schema["properties"]
    inline = {k: v for k, v in props.items() if v.get("type") == "object" and "properties" in v}
    top = {k: v for k, v in props.items() if k not in inline}
    out = []
    if top:
        out.append(("The top level", {"properties": top, "required": [k for k in schema.get("required", ())
                                                                          if k in top],
                                      "additionalProperties": schema.get("additionalProperties")}))  # fmt: skip
    out += [(_title(k), v) for k, v in inline.items()]
    out += [(_title(k), v) for k, v in schema.get("$defs", {}).items() if k != "design-file"]
    return out


def _baseline_part(shape: dict[str, Any]) -> list[str]:
    """A baseline law's design (docs/guide/laws.md): its top level and each law's ``[law]`` table."""
    lines = ["## A baseline law's design", "",
             "A design whose `[law]` names a baseline law in place of the paper's (docs, \"Control laws\") has "
             f"these sections: {', '.join(f'`[{k}]`' for k in shape['properties'])}; required: "
             f"{', '.join(f'`[{k}]`' for k in shape['required'])}. The others are as above; the paper's own "
             "sections are refused.", ""]  # fmt: skip
    laws = shape["properties"]["law"]["oneOf"]
    for law in laws:
        name = law["properties"]["name"]["const"]
        lines += [f"### The `[law]` table, name = \"{name}\"", ""]
        lines += _table({**law, "properties": {k: v for k, v in law["properties"].items() if k != "velocity"}})
    lines += ["### The `[law.velocity]` table", ""]
    lines += _table(laws[0]["properties"]["velocity"])
    return lines


def format_page(kind: str) -> str:
    """The Markdown page of one file kind."""
    from exo_design.formats import schema as schema_of

    schema = schema_of(kind)
    shapes = [x for x in schema.get("anyOf", []) if "properties" in x]
    alternatives = [x["required"] for x in schema.get("anyOf", []) if set(x) == {"required"}]
    if shapes:  # the design file: the paper's law's shape first, then a baseline law's
        schema = {**shapes[0], **{k: v for k, v in schema.items() if k != "anyOf"}}
    elif alternatives:  # the requirements file: a file of its own, or one that extends another
        schema = {**{k: v for k, v in schema.items() if k != "anyOf"}, "required": alternatives[0]}
    certificate = kind in ("certificate", "law-certificate")
    heading = {"certificate": "# The certificate (JSON)", "law-certificate": "# The law certificate (JSON)"}
    lines = [heading.get(kind, f"# The {kind} file"), "", INTRO[kind], "",
             f"Generated from the JSON Schema that `exo-design schema {kind}` prints (draft 2020-12), which is built "
             "from the loader's own tables (`exo_design.formats`). A field that no table lists is refused, naming "
             "the file and the field.", ""]  # fmt: skip
    if kind == "law-certificate":
        lines[4] = ("Generated from the JSON Schema that `exo-design schema law-certificate` prints (draft 2020-12), "
                    "written beside the certificate's writer (`exo_design.formats.law_certificate_schema`); a "
                    "field that no table lists is refused.")
    if kind == "certificate":
        lines[4] = lines[4].replace("the loader's own tables (`exo_design.formats`)", "the table its reader checks "
                                    "(`exo_design.design.certificate.FIELDS`)")  # fmt: skip
    if schema.get("required") and not certificate:
        lines += [f"Required at the top level: {', '.join(f'`{k}`' for k in schema['required'])}."
                  + "".join(f" A file that extends another needs only {', '.join(f'`{k}`' for k in alt)}: the "
                            "other's tables fill in the rest." for alt in alternatives[1:]), ""]  # fmt: skip
    elif certificate:
        lines += ["Every field below is present in every certificate unless it is marked optional; an object "
                  "field's own fields follow in its table.", ""]  # fmt: skip
    for title, obj in _tables(schema):
        lines += [f"## {title.replace('`', '')}" if certificate else f"## {title}", ""]
        if certificate and title != "The top level":
            lines[-2] = f"## The `{title.strip('`[]')}` table"
        lines += _table(obj, certificate=certificate)
    for other in shapes[1:]:
        lines += _baseline_part(other)
    if kind in TOML_KINDS:
        lines += ["## Checking a file in an editor", "",
                  "Write the schema next to your files and point Taplo (or the VS Code extension Even Better TOML, "
                  "which uses it) at it:", "", "```text", f"exo-design schema {kind} > {kind}.schema.json", "```", "",
                  "then either put this line first in the file:", "", "```toml", f"#:schema ./{kind}.schema.json",
                  "```", "", "or add a rule to `.taplo.toml` at the root of your project:", "", "```toml",
                  "[[rule]]", f'include = ["{kind}s/*.toml"]', f'schema = {{ path = "./{kind}.schema.json" }}', "```",
                  "", f"`taplo check {kind}s/*.toml` then validates every file, and the editor completes table and "
                  "field names and shows each field's range.", ""]  # fmt: skip
    else:
        design = "paper" if kind == "certificate" else "clinical-ct"
        lines += ["## Checking a certificate", "", "```text", f"exo-design schema {kind} > {kind}.schema.json",
                  f"exo-design certify {design} --json {design}.json", f"exo-design verify {design}.json", "```", "",
                  "Any JSON Schema validator (draft 2020-12) checks the shape against the schema; `verify` checks "
                  "the numbers.", ""]  # fmt: skip
    lines += ["## The schema", "", "```{code-block} json", ":class: schema", "", json.dumps(schema, indent=2), "```",
              ""]  # fmt: skip
    return "\n".join(lines)


def write_formats(src: Path) -> list[Path]:
    """Write every kind's page and the index into ``src/_generated/formats``."""
    from exo_design.formats import KINDS

    out_dir = src / "_generated" / "formats"
    out_dir.mkdir(parents=True, exist_ok=True)
    pages = {kind: format_page(kind) for kind in KINDS}
    index = "\n".join(["# File formats", "",
                       "Every file the package reads, and the certificate it writes, field by field with units and "
                       "limits. `exo-design schema KIND` prints each kind's JSON Schema.", "", "```{toctree}",
                       ":maxdepth: 1", "", *KINDS, "```", ""])  # fmt: skip
    written = []
    for name, text in [*pages.items(), ("index", index)]:
        path = out_dir / f"{name}.md"
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def _inited(app: Any) -> None:
    write_formats(Path(app.srcdir))


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _inited)
    return {"parallel_read_safe": True, "version": "1"}
