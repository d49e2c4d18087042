"""Where exo_design keeps what it computes once: one directory, chosen once, light to import.

Every entry is content-keyed: its key hashes what the result depends on, and :func:`code_key`, the package's own
source, so that an edit of the code that computes an entry can never serve the old result. Processes that need the
same missing entry at once (the workers of a Dask campaign, of the parallel test suite) build it once:
:func:`exclusive` holds a lock per entry while the first builds it, and the others then read it.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["cache_dir", "code_key", "exclusive", "build_once", "memo_arrays"]

T = TypeVar("T")


def cache_dir() -> Path:
    """The root of the on-disk cache (created on first write).

    ``$EXO_DESIGN_CACHE`` if set, else ``$XDG_CACHE_HOME/exo_design``, else ``~/.cache/exo_design``.
    Everything in it can be deleted at any time; it is rebuilt on demand.
    """
    env = os.environ.get("EXO_DESIGN_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "exo_design"


@functools.cache
def code_key() -> str:
    """SHA-256 of the package's source and shipped data (every file under ``exo_design/``, by relative path).

    Part of every cache key whose entry the package's code computes (certificates, premises, derivations), so that
    a changed line recomputes. About 5 ms, once per process.
    """
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        if path.suffix in (".pyc", ".so", ".lock"):
            continue
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\x00")
        h.update(path.read_bytes())
        h.update(b"\x00")
    return h.hexdigest()


@contextlib.contextmanager
def exclusive(entry: Path) -> Iterator[None]:
    """Hold the lock of the cache entry ``entry`` (a file ``entry.lock`` beside it) while building it.

    Another process that asks for the same entry waits here, then finds it built. A cache that cannot be written
    (read-only, no such folder) is no error: the body then runs without a lock, as it would without a cache.
    """
    import fcntl

    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(f"{entry}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def build_once(entry: Path, load: Callable[[], T | None], build: Callable[[], T]) -> T:
    """The cache entry ``entry``: ``load()`` when it finds it, else ``build()`` (which stores it) under the entry's
    lock, after one more ``load()`` (another process may have built it while this one waited)."""
    hit = load()
    if hit is not None:
        return hit
    with exclusive(entry):
        hit = load()
        return hit if hit is not None else build()


def json_entry(entry: Path, read: Callable[[Any], T | None], compute: Callable[[], T],
               write: Callable[[T], Any] = lambda x: x) -> T:
    """A result kept as one JSON file ``entry``: ``read(document)`` when the file is there and ``read`` accepts it
    (None, or an error reading it, counts as damaged), else ``compute()``, stored as ``write(result)`` when the cache
    is writable (a read-only cache computes every time), under the entry's lock (:func:`build_once`)."""
    import json

    from .errors import ConfigError
    from .io import atomic_write_text

    def load() -> T | None:
        try:
            return read(json.loads(entry.read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return None

    def build() -> T:
        out = compute()
        with contextlib.suppress(ConfigError):  # a read-only cache: compute every time
            atomic_write_text(entry, json.dumps(write(out), allow_nan=False))
        return out

    return build_once(entry, load, build)


def memo_arrays(kind: str, library: str, inputs: list[Any], compute: Callable[[], list[Any]]) -> list[Any]:
    """``compute()``'s float64 arrays, kept on disk under ``kind``, the version of the ``library`` that computes them
    and the exact bytes of the ``inputs`` (arrays): a later process reads them back bit for bit instead of importing
    the library (python-control takes a second to import; its results are checked by the caller either way).

    A damaged or unreadable entry is computed again; an unwritable cache is no error. Failures are not kept.
    """
    import json
    from importlib import metadata

    import numpy as np

    try:
        version = metadata.version(library)
    except metadata.PackageNotFoundError:
        return [np.asarray(x, dtype=float) for x in compute()]
    h = hashlib.sha256(f"{kind}\x00{library}\x00{version}".encode())
    for x in inputs:
        a = np.ascontiguousarray(np.asarray(x))
        h.update(f"\x00{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    path = cache_dir() / "memo" / f"{kind}-{h.hexdigest()}.json"

    def load() -> list[Any] | None:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            out = [np.array(item["data"], dtype=float).reshape(item["shape"]) for item in doc["arrays"]]
        except (OSError, ValueError, TypeError, KeyError, AttributeError):
            return None
        return out if out and all(np.isfinite(a).all() for a in out) else None

    def build() -> list[Any]:
        out = [np.asarray(x, dtype=float) for x in compute()]
        if all(np.isfinite(a).all() for a in out):
            from .errors import ConfigError
            from .io import atomic_write_text

            text = json.dumps({"arrays": [{"shape": list(a.shape), "data": a.ravel().tolist()} for a in out]})
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_text(path, text)
            except (ConfigError, OSError):
                pass  # a read-only cache: compute every time
        return out

    return build_once(path, load, build)
