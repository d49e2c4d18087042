"""The numeric boundary: casadi Functions compiled from a symbolic model, cached on disk.

Every form is compiled with its constants as an input ``p`` (in the canonical parameter order),
so one compiled set serves every parameter set: nominal, sampled or replaced.

Functions (inputs -> outputs, SI units):

============  =====================  =====================================================
name          inputs                 output
============  =====================  =====================================================
inertia       q, p                   M (5 x 5, kg m^2)
coriolis      q, qd, p               C (5 x 5, kg m^2/s)
gravload      q, p                   G (5, N m)
fdyn          q, qd, tau, p          qdd (5, rad/s^2) solving M qdd + C qd + G = tau, eq. (1)
kinetic       q, qd, p               qd^T M qd / 2 (J)
potential     q, p                   V (J), forms with a potential only
energy        q, qd, p               kinetic + potential (J), forms with a potential only
============  =====================  =====================================================

The cache directory is ``$EXO_DESIGN_CACHE`` if set, else ``$XDG_CACHE_HOME/exo_design``, else
``~/.cache/exo_design``. A compiled set lives in ``models/<key>/``, where the key hashes the
defining expressions, the translator version and the casadi version; it is written to a
temporary directory and renamed into place, so a reader never sees half a set. The files are
casadi's own serialisation (no pickle).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from hashlib import sha256
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import casadi as ca

from ..cache import cache_dir

if TYPE_CHECKING:
    from .symbolic import SymbolicModel

__all__ = ["CompiledModel", "compile_model", "cache_dir", "FUNCTION_INPUTS", "source_key", "source_entry",
           "load_by_source", "record_source"]  # fmt: skip

#: Bumped whenever the construction below changes (it is part of the cache key).
COMPILE_VERSION = "2"

FUNCTION_INPUTS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "inertia": ("q", "p"),
    "coriolis": ("q", "qd", "p"),
    "gravload": ("q", "p"),
    "fdyn": ("q", "qd", "tau", "p"),
    "kinetic": ("q", "qd", "p"),
    "potential": ("q", "p"),
    "energy": ("q", "qd", "p"),
})  # fmt: skip


@dataclass(frozen=True)
class CompiledModel:
    """The casadi Functions of one symbolic model.

    Attributes
    ----------
    key : str
        The cache key (hex SHA-256).
    functions : Mapping[str, casadi.Function]
        By name; see the module docstring.
    from_cache : bool
        True when the functions were loaded from disk rather than translated.
    """

    key: str
    functions: Mapping[str, ca.Function]
    from_cache: bool


def cache_key(sym: SymbolicModel) -> str:
    """The key of a symbolic model's compiled set."""
    from .translate import TRANSLATOR_VERSION

    h = sha256()
    for part in (sym.fingerprint, TRANSLATOR_VERSION, COMPILE_VERSION, ca.__version__):
        h.update(part.encode())
        h.update(b"\x00")
    return h.hexdigest()


def _build(sym: SymbolicModel) -> dict[str, ca.Function]:
    from .translate import to_casadi

    n = len(sym.q)
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    tau = ca.SX.sym("tau", n)
    p = ca.SX.sym("p", len(sym.constants))
    inputs = {s: q[i] for i, s in enumerate(sym.q)}
    inputs.update({s: qd[i] for i, s in enumerate(sym.qd)})
    inputs.update({s: p[i] for i, s in enumerate(sym.constants)})

    if sym.spec.ring is not None:  # the derived form: straight from its polynomials
        tr, Mp, Cp, Gp, Vp = sym.spec.ring
        polys = [x for row in Mp for x in row] + [x for row in Cp for x in row] + list(Gp) + [Vp]
        out = tr.to_casadi(polys, q, qd)
    else:
        exprs = list(sym.M) + list(sym.C) + list(sym.G) + ([sym.V] if sym.V is not None else [])
        out = to_casadi(exprs, inputs)
    nn = n * n
    M = ca.reshape(ca.vertcat(*out[:nn]), n, n).T  # sympy is row-major, casadi column-major
    C = ca.reshape(ca.vertcat(*out[nn : 2 * nn]), n, n).T
    G = ca.vertcat(*out[2 * nn : 2 * nn + n])
    kin = 0.5 * ca.dot(qd, ca.mtimes(M, qd))
    qdd = ca.solve(M, tau - ca.mtimes(C, qd) - G)

    fns = {
        "inertia": ca.Function("inertia", [q, p], [M], ["q", "p"], ["M"]),
        "coriolis": ca.Function("coriolis", [q, qd, p], [C], ["q", "qd", "p"], ["C"]),
        "gravload": ca.Function("gravload", [q, p], [G], ["q", "p"], ["G"]),
        "fdyn": ca.Function("fdyn", [q, qd, tau, p], [qdd], ["q", "qd", "tau", "p"], ["qdd"]),
        "kinetic": ca.Function("kinetic", [q, qd, p], [kin], ["q", "qd", "p"], ["T"]),
    }
    if sym.V is not None:
        V = out[2 * nn + n]
        fns["potential"] = ca.Function("potential", [q, p], [V], ["q", "p"], ["V"])
        fns["energy"] = ca.Function("energy", [q, qd, p], [kin + V], ["q", "qd", "p"], ["E"])
    return fns


def _load(folder: Path, key: str) -> dict[str, ca.Function] | None:
    manifest = folder / "manifest.json"
    try:
        meta = json.loads(manifest.read_text())
        if meta.get("key") != key:
            return None
        return {name: ca.Function.load(str(folder / f"{name}.casadi")) for name in meta["functions"]}
    except (OSError, ValueError, KeyError, RuntimeError):
        return None


def _store(root: Path, folder: Path, key: str, fns: Mapping[str, ca.Function]) -> None:
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=root))
    except OSError:
        return  # an unwritable cache only costs the next start a translation
    try:
        for name, f in fns.items():
            f.save(str(tmp / f"{name}.casadi"))
        (tmp / "manifest.json").write_text(json.dumps({"key": key, "functions": sorted(fns)}))
        if folder.exists():
            shutil.rmtree(folder, ignore_errors=True)
        os.replace(tmp, folder)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)


def compile_model(sym: SymbolicModel, *, use_cache: bool = True) -> CompiledModel:
    """Compile a symbolic model to casadi Functions, from the disk cache when it is there.

    Parameters
    ----------
    sym : SymbolicModel
        The model to compile.
    use_cache : bool
        Read and write the disk cache (default). False always translates and writes nothing.

    Returns
    -------
    CompiledModel
    """
    key = cache_key(sym)
    root = cache_dir() / "models"
    folder = root / key
    if use_cache:
        fns = _load(folder, key)
        if fns is not None:
            return CompiledModel(key=key, functions=MappingProxyType(fns), from_cache=True)
    fns = _build(sym)
    if use_cache:
        _store(root, folder, key, fns)
    return CompiledModel(key=key, functions=MappingProxyType(fns), from_cache=False)


# --- the start-up path without sympy -------------------------------------------------------------------------------
# The key above hashes the sympy expressions, so finding a compiled set by it means building them
# (sympy's import and the forms: about 0.5 s of every start). The explicit forms are a function of
# the package's source and of sympy's and casadi's versions only, so a second index maps a hash of
# exactly those to the expression key and to what a Model needs without its expressions. Any edit
# of a module that defines a form changes the source key, and the slow path rebuilds the entry.
_FORM_SOURCES = ("forms.py", "symbols.py", "symbolic.py", "christoffel.py", "translate.py", "compiled.py",
                 "derive.py", "trigpoly.py", "chain.py")  # the last three: a derived arm (form "links:<fingerprint>")


def source_key(form: str) -> str:
    """A key of an explicit form from the package's defining source files and library versions (no sympy)."""
    from importlib.metadata import PackageNotFoundError, version

    h = sha256(f"{form}\x00{COMPILE_VERSION}".encode())
    here = Path(__file__).parent
    for name in _FORM_SOURCES:
        h.update((here / name).read_bytes())
        h.update(b"\x00")
    for pkg in ("sympy", "casadi"):
        try:
            h.update(version(pkg).encode())
        except PackageNotFoundError:
            h.update(b"?")
    return h.hexdigest()


def source_entry(form: str) -> Path:
    """The source-index entry of a form (which :func:`load_by_source` reads and :func:`record_source` writes)."""
    return cache_dir() / "models" / "by-source" / f"{source_key(form)}.json"


def load_by_source(form: str) -> tuple[CompiledModel, dict[str, Any]] | None:
    """The compiled set and the model's description from the source index, or None (a miss)."""
    try:
        entry = source_entry(form)
        meta = json.loads(entry.read_text())
        key = meta["key"]
        fns = _load(cache_dir() / "models" / key, key)
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if fns is None:
        return None
    return CompiledModel(key=key, functions=MappingProxyType(fns), from_cache=True), meta


def record_source(form: str, key: str, meta: Mapping[str, Any]) -> None:
    """Write the source-index entry of a form (atomically; an unwritable cache is tolerated)."""
    folder = cache_dir() / "models" / "by-source"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=folder)
        with os.fdopen(fd, "w") as fh:
            json.dump({**meta, "key": key}, fh)
        os.replace(tmp, source_entry(form))
    except OSError:
        pass
