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

__all__ = ["read_toml", "number_list", "describe", "read_bytes", "get_range", "check_range", "get_number", "get_string",
           "check_keys",
           "shipped_names", "read_input", "read_data_toml"]  # fmt: skip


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
        text = read_bytes(p).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text ({exc.reason})", file=str(p)) from None
    return parse_toml(text, str(p))


MAX_INPUT_BYTES = 16 * 2**20  # an input file (TOML, JSON) larger than 16 MiB is refused unread


def read_bytes(path: str | Path, *, what: str = "file") -> bytes:
    """The bytes of an input file, every failure a :class:`ConfigError` naming the file.

    Refuses folders, devices and other non-regular files, files larger than
    :data:`MAX_INPUT_BYTES`, and files that cannot be read (permissions, ``/proc/self/mem``).
    """
    p = Path(path)
    try:
        if not p.exists():
            raise ConfigError("no such file", file=str(p))
        if p.is_dir():
            raise ConfigError(f"is a directory, expected a {what}", file=str(p))
        if not p.is_file():
            raise ConfigError(f"is not a regular file, expected a {what}", file=str(p))
        size = p.stat().st_size
        if size > MAX_INPUT_BYTES:
            raise ConfigError(f"is {size} bytes, more than the {MAX_INPUT_BYTES} an input may have", file=str(p))
        with open(p, "rb") as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot be read ({exc.strerror or type(exc).__name__})", file=str(p)) from None
    if len(data) > MAX_INPUT_BYTES:
        raise ConfigError(f"is larger than the {MAX_INPUT_BYTES} bytes an input may have", file=str(p))
    return data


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
        raw, source, base = read_bytes(path), str(path), path.parent
    elif path.exists():
        raise ConfigError(f"is not a regular file, expected a {what} TOML file", file=str(arg))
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


def number_list(v: Any, n: int, *, file: str, key: str) -> tuple[float, ...]:
    """A number (repeated ``n`` times) or a list of ``n`` finite numbers, as floats; else exit 2 naming ``key``."""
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

