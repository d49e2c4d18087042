"""Files in and out: one door for every input file, and results written completely or not at all.

Reading (:func:`read_input_file`)
    Every file the package reads from a user (TOML designs, scenarios, campaigns, requirements and parameter
    sets, URDF and link tables, certificate and check JSON, NetCDF results and tune trials) comes through
    :func:`read_input_file`. It opens the path without blocking, looks at what it opened (``fstat`` of that very
    descriptor, so nothing can be swapped in between) and accepts a regular file only: a FIFO, a device, a socket
    or a directory is refused with :class:`~exo_design.errors.ConfigError` (exit 2) naming the file, before a byte
    is read. A file larger than the limit of its kind (:data:`INPUT_LIMITS`) is refused by its size, unread.

Writing

Every command that writes checks its output paths with :func:`check_output` before it computes
anything, so that a 20-second simulation is not thrown away because ``--out`` names a folder that
cannot be written. The writers themselves go through a temporary file in the target folder and a
rename: a reader sees the old file or the complete new one, never half of it, and the temporary
file is removed on any failure, including an interrupt (SIGINT, SIGTERM).
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .errors import ConfigError, OutputError

__all__ = ["read_input_file", "read_input_json", "parse_json", "INPUT_LIMITS", "atomic_write_text",
           "atomic_write_json", "atomic_write_with", "check_output", "check_output_dir"]

#: The largest input of each kind, in bytes: an arm's description, a result, a text input (TOML, JSON).
INPUT_LIMITS = {"text": 16 * 2**20, "urdf": 50_000_000, "netcdf": 512 * 2**20}

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))  # fmt: skip


def read_input_file(path: str | Path, *, what: str = "file", limit: str = "text", field: str | None = None) -> bytes:
    """The bytes of an input file: a regular file of at most ``INPUT_LIMITS[limit]`` bytes.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to read.
    what : str
        What the file should be ("design TOML file", "URDF robot description"), for the message.
    limit : {"text", "urdf", "netcdf"}
        Which size limit of :data:`INPUT_LIMITS` holds.
    field : str, optional
        The option or field that named the file (``--links``, ``plant.links``), for the message.

    Returns
    -------
    bytes

    Raises
    ------
    ConfigError
        (exit code 2) Naming the file: no such file, not a regular file (a directory, a FIFO, a device, a
        socket: refused without reading, so a FIFO cannot hang the command and a device cannot fill memory),
        larger than the limit, or unreadable (permissions, ``/proc/self/mem``).
    """
    label = str(path)
    cap = INPUT_LIMITS[limit]
    try:
        fd = os.open(label, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise ConfigError(f"cannot be read: no such file (expected a {what})", file=label, key=field) from None
    except OSError as exc:
        if os.path.isdir(label):
            raise ConfigError(f"is a directory, expected a {what}", file=label, key=field) from None
        raise ConfigError(f"cannot be read ({exc.strerror or type(exc).__name__})", file=label, key=field) from None
    try:
        mode = os.fstat(fd).st_mode
        for test, kind in _KINDS:
            if test(mode):
                raise ConfigError(f"is {kind}, not a regular file: expected a {what}", file=label, key=field)
        if not stat.S_ISREG(mode):
            raise ConfigError(f"is not a regular file, expected a {what}", file=label, key=field)
        size = os.fstat(fd).st_size
        if size > cap:
            raise ConfigError(f"is {size} bytes, more than the {cap} a {what} may have", file=label, key=field)
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, cap + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > cap:  # it grew while being read
                raise ConfigError(f"is larger than the {cap} bytes a {what} may have", file=label, key=field)
    except OSError as exc:
        raise ConfigError(f"cannot be read ({exc.strerror or type(exc).__name__})", file=label, key=field) from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def parse_json(text: str, *, source: str, what: str = "file") -> Any:
    """Parse JSON text as the package reads every JSON input: numbers are finite floats or integers within the
    range of a float.

    Raises
    ------
    ConfigError
        (exit code 2) Naming ``source``: malformed JSON (with its line), NaN or Infinity (JSON has no such
        number), an integer beyond the range of a float (1e309 written out in digits), nesting too deep, a key
        given twice in one object.
    """

    def no_constant(name: str) -> Any:
        raise ConfigError(f"holds {name}, which a {what} never does (JSON has no such number)", file=source)

    def bounded_int(digits: str) -> int:
        value = int(digits) if len(digits) <= 320 else None
        if value is None or abs(value) > _FLOAT_MAX:
            shown = digits if len(digits) <= 24 else f"{digits[:12]}...({len(digits)} digits)"
            raise ConfigError(f"holds the integer {shown}, beyond the range of a float (about 1.8e308)",
                              file=source)  # fmt: skip
        return value

    def unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in pairs:
            if k in out:  # readers disagree about which of two entries counts: refuse both
                raise ConfigError(f"holds the key {k!r} twice in one object (JSON readers disagree about which "
                                  "counts)", file=source, key=k)  # fmt: skip
            out[k] = v
        return out

    try:
        return json.loads(text, parse_constant=no_constant, parse_int=bounded_int, object_pairs_hook=unique)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON ({exc.msg}, line {exc.lineno})", file=source) from None
    except RecursionError:
        raise ConfigError("not valid JSON (nested too deeply)", file=source) from None


_FLOAT_MAX = int(1.7976931348623157e308)


def read_input_json(path: str | Path, *, what: str = "JSON file", field: str | None = None) -> Any:
    """A JSON input file through the one door (:func:`read_input_file`), parsed by :func:`parse_json`."""
    raw = read_input_file(path, what=what, field=field)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text, so not a {what} ({exc.reason})", file=str(path), key=field) from None
    return parse_json(text, source=str(path), what=what)


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _probe(folder: Path, label: str, field: str | None) -> None:
    """Create and remove a temporary file in ``folder``: the only test of writability that holds for root too."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".exo-design-probe.", dir=folder)
    except OSError as exc:
        raise OutputError(f"cannot write into {folder} ({_why(exc)})", file=label, key=field) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(tmp)


def _nearest_existing(path: Path, label: str, field: str | None) -> Path:
    """The nearest ancestor of ``path`` that exists; it must be a folder."""
    p = path
    while not p.exists():
        if p.is_symlink():
            raise OutputError(f"{p} is a dangling symbolic link", file=label, key=field)
        parent = p.parent
        if parent == p:
            break
        p = parent
    if not p.is_dir():
        raise OutputError(f"{p} is not a folder", file=label, key=field)
    return p


def check_output(path: str | Path, *, field: str | None = None) -> Path:
    """Check that a file can be written at ``path`` (before the work that produces it).

    Parameters
    ----------
    path : str or pathlib.Path
        The file to be written.
    field : str, optional
        The option or field that named it (``--out``, ``--json``), for the message.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OutputError
        (exit code 2) When ``path`` is an existing folder, when an ancestor is a file, or when
        the folder it goes into cannot be written (read-only, ``/proc``, permissions).
    """
    target = Path(path)
    label = str(path)
    if str(path) == "" or target.name in ("", ".", ".."):
        raise OutputError("expected a file name", file=label or "''", key=field)
    if target.is_dir():
        raise OutputError("is a folder, expected a file to write", file=label, key=field)
    if target.exists() and not target.is_file():
        raise OutputError("exists and is not a regular file", file=label, key=field)
    _probe(_nearest_existing(target.parent, label, field), label, field)
    return target


def check_output_dir(path: str | Path, *, field: str | None = None) -> Path:
    """Check that ``path`` is, or can be created as, a writable folder; :class:`OutputError` if not."""
    target = Path(path)
    label = str(path)
    if str(path) == "":
        raise OutputError("expected a folder", file="''", key=field)
    if target.exists() and not target.is_dir():
        raise OutputError("exists and is not a folder", file=label, key=field)
    _probe(_nearest_existing(target, label, field), label, field)
    return target


def _mkdir(folder: Path, label: str) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the folder {folder} ({_why(exc)})", file=label) from None


@contextlib.contextmanager
def _temporary(target: Path) -> Iterator[str]:
    """A temporary path beside ``target``, renamed onto it on success, removed on any failure."""
    label = str(target)
    _mkdir(target.parent, label)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise OutputError(f"cannot write into {target.parent} ({_why(exc)})", file=label) from None
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual mode
        os.replace(tmp, target)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise OutputError(f"cannot be written ({_why(exc)})", file=label) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_with(path: str | Path, write: Callable[[str], Any]) -> Path:
    """Write a file through ``write(tmp_path)`` into a temporary file and a rename.

    Raises
    ------
    OutputError
        When the file cannot be written (the temporary file is removed).
    """
    target = Path(path)
    with _temporary(target) as tmp:
        write(tmp)
    return target


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same directory and a rename.

    A reader sees either the old file or the complete new one, never half of it; on failure the
    temporary file is removed and :class:`OutputError` names the path.
    """

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    return atomic_write_with(path, write)


def atomic_write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON (no NaN or infinity allowed) with :func:`atomic_write_text`."""
    return atomic_write_text(path, json.dumps(data, indent=2, allow_nan=False) + "\n")
