"""Compile casadi Functions to C once per machine, and load them from a disk cache.

``compiled(f)`` generates C code for ``f`` with casadi's code generator, builds a shared library
with the system C compiler (``$CC``, else ``cc``) and returns the library's function through
``casadi.external``: the same inputs, outputs and numbers, about twice as fast as casadi's
virtual machine on the package's kernels. The library is cached in the package cache
(``<cache>/jit/<key>.so``), keyed by a hash of the function's casadi serialisation, the compiler
commands and the casadi version, and written atomically; processes that need the same library at
once (the workers of a Dask campaign) compile it once, under the entry's lock
(:func:`exo_design.cache.exclusive`). Without a working compiler, or with
``EXO_DESIGN_JIT=0``, the function is returned unchanged: slower, never wrong. So is a function
of more than :data:`MAX_INSTRUCTIONS` operations (the closed loop of a seven-joint arm derived
from URDF, some 25 MB of C that the compiler would take many minutes and gigabytes over); casadi's
virtual machine runs it at once.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path
from typing import Any

__all__ = ["compiled", "jit_enabled"]

#: -O1: the paper's closed loop (12k lines of C) compiles in 1.05 s against -O2's 1.57 s, and its 20 s run takes
#: the same time (0.230 s against 0.236 s, medians of 7): the integrator's own work dominates the right-hand side's.
_FLAGS = ("-O1", "-shared", "-fPIC")
#: The Jacobian (:func:`compiled` with ``jacobian=True``) is its own translation unit, compiled without optimisation:
#: it is nine tenths of the closed loop's C (10k of 11k lines) and the integrator evaluates it only when it refreshes
#: its Newton matrix. The paper's loop then compiles in 0.99 s against 2.11 s, and its 20 s run takes the same time.
#: Neither level reorders floating-point arithmetic (no -ffast-math), so the numbers do not depend on the split.
_JACOBIAN_FLAGS = ("-O0", "-c", "-fPIC")
#: Functions with more operations than this run in casadi's virtual machine (the paper's
#: five-joint closed loop has some 10^4; a derived seven-joint arm's, about 10^6).
MAX_INSTRUCTIONS = 50_000
_lock = threading.Lock()
_loaded: dict[str, Any] = {}


def _compiler() -> str | None:
    cc = os.environ.get("CC", "cc")
    return cc if shutil.which(cc) else None


def jit_enabled() -> bool:
    """True when functions are compiled to C (a compiler exists and EXO_DESIGN_JIT is not 0)."""
    return os.environ.get("EXO_DESIGN_JIT", "1") != "0" and _compiler() is not None


def compiled(f: Any, *, jacobian: bool = False) -> Any:
    """``f`` compiled to C and loaded from the cache (``f`` itself when compilation is unavailable).

    Parameters
    ----------
    f : casadi.Function
    jacobian : bool
        Also compile ``f.jacobian()`` into the library, so that solvers that need derivatives of
        the loaded function (an integrator's Newton iterations) find them.

    Returns
    -------
    casadi.Function
    """
    import casadi as ca

    from .cache import cache_dir, exclusive

    cc = _compiler()
    if cc is None or not jit_enabled():
        return f
    try:
        size = f.n_instructions()
    except (RuntimeError, AttributeError):  # not an SX function: its size is unknown
        size = 0
    if size > MAX_INSTRUCTIONS:
        return f
    h = hashlib.sha256()
    for part in (f.serialize(), cc, " ".join(_FLAGS), " ".join(_JACOBIAN_FLAGS), ca.__version__, str(jacobian)):
        h.update(part.encode())
        h.update(b"\x00")
    key = h.hexdigest()[:32]
    with _lock:
        if key in _loaded:
            return _loaded[key]
        folder = cache_dir() / "jit"
        lib = folder / f"{f.name()}-{key}.so"
        if not lib.exists():
            with exclusive(lib):  # another process compiling the same library: wait for it, then load it
                if not lib.exists() and not _build(f, cc, folder, lib, jacobian):
                    return f
        try:
            out = ca.external(f.name(), str(lib))
        except RuntimeError:
            lib.unlink(missing_ok=True)  # a damaged library: rebuild next time, use the VM now
            return f
        _loaded[key] = out
        return out


def _build(f: Any, cc: str, folder: Path, lib: Path, jacobian: bool) -> bool:
    import casadi as ca

    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder, prefix=".build-") as tmp:
            src = Path(tmp) / f"{f.name()}.c"
            gen = ca.CodeGenerator(src.name, {"with_header": False})
            gen.add(f)
            gen.generate(str(Path(tmp)) + os.sep)
            units = [str(src)]
            if jacobian:  # its own unit (helpers prefixed by its generator's name), linked into the same library
                jac = Path(tmp) / "derivatives.c"
                gen = ca.CodeGenerator(jac.name, {"with_header": False})
                gen.add(f.jacobian())
                gen.generate(str(Path(tmp)) + os.sep)
                obj = Path(tmp) / "derivatives.o"
                if subprocess.run([cc, *_JACOBIAN_FLAGS, str(jac), "-o", str(obj)], capture_output=True).returncode:
                    return False
                units.append(str(obj))
            out = Path(tmp) / lib.name
            proc = subprocess.run([cc, *_FLAGS, *units, "-o", str(out), "-lm"], capture_output=True, text=True)
            if proc.returncode != 0:
                return False
            os.replace(out, lib)
        return True
    except (OSError, RuntimeError):
        return False
