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

__all__ = ["read_toml", "read_data_toml", "get_number", "get_string", "check_keys", "shipped_names", "read_input"]


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into a :class:`ConfigError` naming the file.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to read.

    Returns
    -------
    dict
        The parsed document.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ConfigError("no such file", file=str(p)) from None
    except IsADirectoryError:
        raise ConfigError("is a directory, expected a TOML file", file=str(p)) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text ({exc.reason})", file=str(p)) from None
    except OSError as exc:
        raise ConfigError(f"cannot be read ({exc.strerror})", file=str(p)) from None
    return parse_toml(text, str(p))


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
    if path.is_file():
        raw, source, base = path.read_bytes(), str(path), path.parent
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
            expected = ", ".join(sorted(allowed))
            raise ConfigError(f"unknown key (expected one of: {expected})", file=file, key=prefix + key)


def get_number(table: Mapping[str, Any], key: str, *, file: str, where: str) -> float:
    """Return ``table[key]`` as a finite float, or raise :class:`ConfigError`.

    Booleans are rejected (TOML ``true`` is not a number); ``nan`` and ``inf`` are rejected.
    """
    dotted = f"{where}.{key}" if where else key
    if key not in table:
        raise ConfigError("missing", file=file, key=dotted)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"expected a number, found {value!r}", file=file, key=dotted)
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"expected a finite number, found {value!r}", file=file, key=dotted)
    return value


def get_string(table: Mapping[str, Any], key: str, *, file: str, where: str, default: str = "") -> str:
    """Return ``table[key]`` as a string (``default`` when absent), or raise :class:`ConfigError`."""
    if key not in table:
        return default
    value = table[key]
    if not isinstance(value, str):
        dotted = f"{where}.{key}" if where else key
        raise ConfigError(f"expected a string, found {value!r}", file=file, key=dotted)
    return value
