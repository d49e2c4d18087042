"""Writing result files completely or not at all, and refusing unusable output paths up front.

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
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .errors import OutputError

__all__ = ["atomic_write_text", "atomic_write_json", "atomic_write_with", "check_output", "check_output_dir"]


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
