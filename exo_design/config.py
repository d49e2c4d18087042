"""Reading and checking TOML input files.

Every loader of the package (parameter sets now; designs and scenarios later) goes through these
helpers, so that every bad input is reported the same way: a :class:`~exo_design.errors.ConfigError`
naming the file, the dotted key and what was expected.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .io import INPUT_LIMITS

__all__ = ["read_toml", "read_extended", "number_list", "per_joint_schema", "describe", "read_bytes", "get_range",
           "check_range",
           "get_number", "get_string",
           "check_keys",
           "shipped_names", "read_input", "read_data_toml"]  # fmt: skip


def read_toml(path: str | Path, *, what: str = "TOML file") -> dict[str, Any]:
    """Parse a TOML file, turning every failure into a :class:`ConfigError` naming the file.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to read.
    what : str
        What the file should be ("link table TOML file"), for the message.

    Returns
    -------
    dict
        The parsed document.
    """
    p = Path(path)
    try:
        text = read_bytes(p, what=what).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text ({exc.reason})", file=str(p)) from None
    return parse_toml(text, str(p))


MAX_INPUT_BYTES = INPUT_LIMITS["text"]  # an input file (TOML, JSON) larger than 16 MiB is refused unread


def read_bytes(path: str | Path, *, what: str = "file") -> bytes:
    """The bytes of a text input file (TOML, JSON), every failure a :class:`ConfigError` naming the file.

    The package's one door for input files, :func:`exo_design.io.read_input_file`: regular files only (a folder,
    a FIFO or a device is refused unread), at most :data:`MAX_INPUT_BYTES`.
    """
    from .io import read_input_file

    return read_input_file(path, what=what, limit="text")


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parse TOML text; ``source`` names it in error messages."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"malformed TOML: {exc}", file=source) from None


def read_data_toml(name: str) -> tuple[dict[str, Any], str]:
    """Read a TOML file shipped in ``exo_design/data``; return the document and its path."""
    ref = resources.files("exo_design.data").joinpath(name)
    return parse_toml(ref.read_text(encoding="utf-8"), str(ref)), str(ref)


def shipped_names(folder: str) -> tuple[str, ...]:
    """Names of the TOML files shipped in ``exo_design/data/<folder>`` (without the extension)."""
    ref = resources.files("exo_design.data").joinpath(folder)
    return tuple(sorted(p.name.removesuffix(".toml") for p in ref.iterdir() if p.name.endswith(".toml")))


def read_input(arg: str | Path, folder: str, what: str) -> tuple[dict[str, Any], bytes, str, Path | None]:
    """Read an input given as a file path or as the name of a shipped file of ``folder``.

    Returns the parsed document, the raw bytes (for the input's hash), the source label (the path,
    or the shipped name) and the folder relative paths in the input refer to (None if shipped).

    Raises
    ------
    ConfigError
        For a path that is no file and no shipped name (the shipped ones are listed), text that
        is not UTF-8, or malformed TOML.
    """
    path = Path(arg)
    if path.exists() or path.is_symlink():  # through the one door, which names what a non-regular file is
        raw, source, base = read_bytes(path, what=f"{what} TOML file"), str(path), path.parent
    elif str(arg) in shipped_names(folder):
        raw = resources.files("exo_design.data").joinpath(folder, f"{arg}.toml").read_bytes()
        source, base = str(arg), None
    else:
        names = ", ".join(shipped_names(folder))
        raise ConfigError(f"no such file, and not a shipped {what} (shipped: {names})", file=str(arg))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text ({exc.reason})", file=source) from None
    return parse_toml(text, source), raw, source, base


def check_keys(
    table: Mapping[str, Any],
    *,
    file: str,
    where: str,
    required: set[str] | frozenset[str] = frozenset(),
    optional: set[str] | frozenset[str] = frozenset(),
) -> None:
    """Reject missing and unknown keys of a TOML table.

    Parameters
    ----------
    table : Mapping
        The table to check.
    file : str
        The file it came from (for the message).
    where : str
        The dotted path of the table (``""`` for the document root).
    required, optional : set of str
        The keys that must, and that may, be present.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"expected a table, found {type(table).__name__}", file=file, key=where or None)
    prefix = f"{where}." if where else ""
    for key in sorted(required):
        if key not in table:
            raise ConfigError("missing", file=file, key=prefix + key)
    allowed = set(required) | set(optional)
    for key in table:
        if key not in allowed:
            expected = f"expected one of: {', '.join(sorted(allowed))}" if allowed else "this table takes no keys"
            raise ConfigError(f"unknown key ({expected})", file=file, key=prefix + key)


def get_number(table: Mapping[str, Any], key: str, *, file: str, where: str) -> float:
    """Return ``table[key]`` as a finite float, or raise :class:`ConfigError`.

    Booleans are rejected (TOML ``true`` is not a number); ``nan`` and ``inf`` are rejected.
    """
    dotted = f"{where}.{key}" if where else key
    if key not in table:
        raise ConfigError("missing", file=file, key=dotted)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"expected a number, found {describe(value)}", file=file, key=dotted)
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"expected a finite number, found {value!r}", file=file, key=dotted)
    return value


def get_range(
    table: Mapping[str, Any], key: str, *, file: str, where: str, low: float, high: float,
    low_open: bool = False, unit: str = "",
) -> float:
    """``table[key]`` as a finite float in [low, high] (``(low, high]`` with ``low_open``).

    The package's documented limits go through here, so that an extreme number (1e308,
    1e-300) is refused naming the field and the range, instead of overflowing later.
    """
    v = get_number(table, key, file=file, where=where)
    return check_range(v, low, high, file=file, key=f"{where}.{key}" if where else key, low_open=low_open, unit=unit)


def check_range(v: float, low: float, high: float, *, file: str, key: str, low_open: bool = False, unit: str = "",
                what: str = "", magnitude: bool = False) -> float:  # fmt: skip
    """Return ``v`` if it (its magnitude, with ``magnitude``) lies in [low, high], else raise :class:`ConfigError`.

    ``what`` leads the message (``pole 2``); the message names the range and the unit.
    """
    x = abs(v) if magnitude else v
    if not ((x > low if low_open else x >= low) and x <= high):
        lb = "(" if low_open else "["
        u = f" {unit}" if unit else ""
        name = "|value|" if magnitude else "a number"
        lead = f"{what}: " if what else ""
        raise ConfigError(f"{lead}expected {name} in {lb}{low:g}, {high:g}]{u}, found {v!r}", file=file, key=key)
    return v


def describe(value: Any) -> str:
    """A TOML value as a message shows it (a date or time as TOML writes it, not as Python's repr)."""
    import datetime as _dt

    if isinstance(value, (_dt.datetime, _dt.date, _dt.time)):
        kind = "date-time" if isinstance(value, _dt.datetime) else type(value).__name__
        return f"a TOML {kind} {value.isoformat()}"
    if isinstance(value, Mapping):
        return "a table"
    return repr(value)


def get_string(table: Mapping[str, Any], key: str, *, file: str, where: str, default: str = "") -> str:
    """Return ``table[key]`` as a string (``default`` when absent), or raise :class:`ConfigError`."""
    if key not in table:
        return default
    value = table[key]
    if not isinstance(value, str):
        dotted = f"{where}.{key}" if where else key
        raise ConfigError(f"expected a string, found {describe(value)}", file=file, key=dotted)
    return value


def per_joint_schema(item: dict[str, Any], what: str = "") -> dict[str, Any]:
    """The JSON Schema of what :func:`number_list` accepts: a number (every joint) or a list of one per joint of
    ``item`` (the count is the loader's: it depends on the arm)."""
    out: dict[str, Any] = {"anyOf": [item, {"type": "array", "items": item, "minItems": 1}]}
    if what:
        out["description"] = what
    return out


def number_list(v: Any, n: int, *, file: str, key: str) -> tuple[float, ...]:
    """A number (repeated ``n`` times) or a list of ``n`` finite numbers, as floats; else exit 2 naming ``key``.

    The one rule of broadcasting: every per-joint field of every file is read here, and its JSON Schema is
    :func:`per_joint_schema`, so that the schema and the loader accept the same files.
    """
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = [v] * n
    if not isinstance(v, list) or len(v) != n:
        raise ConfigError(f"expected a number or a list of {n} numbers, found {v!r}", file=file, key=key)
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
            raise ConfigError(f"expected finite numbers, found {x!r}", file=file, key=key)
        out.append(float(x))
    return tuple(out)


def read_extended(doc: dict[str, Any], raw: bytes, source: str, base_dir: Path | None, folder: str, what: str,
                  located: tuple[str, ...]) -> tuple[Any, ...]:  # fmt: skip
    """A file that ``extends`` another (of ``folder``, or a path): the other's document with this one's tables and
    keys in place of its own, each whole (its ``[about]`` is never inherited); the raw bytes are both files' (the
    hash covers the two); then, for each table of ``located``, the folder its relative paths refer to (the one of
    the file that gives it)."""
    parent = doc.pop("extends")
    if not isinstance(parent, str) or not parent:
        raise ConfigError(f"expected a {what} file or a shipped name, found {describe(parent)}", file=source,
                          key="extends")  # fmt: skip
    p = Path(parent)
    if base_dir is not None and not p.is_absolute() and (base_dir / p).exists():
        parent = str(base_dir / p)
    try:
        pdoc, praw, psource, pdir = read_input(parent, folder, what)
    except ConfigError as exc:
        raise ConfigError(f"names a file that cannot be read: {exc}", file=source, key="extends") from None
    if "extends" in pdoc:
        raise ConfigError(f"names {psource}, which itself extends another (one level only)", file=source,
                          key="extends")  # fmt: skip
    merged = {k: v for k, v in pdoc.items() if k != "about"}
    merged.update(doc)
    both = raw + b"\n# extends " + psource.encode() + b":\n" + praw
    return (merged, both, *(base_dir if t in doc else pdir for t in located))
