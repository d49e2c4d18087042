"""The model API: ``build_model(form, params)`` and the numeric :class:`Model` it returns.

Every numeric method takes one state (arrays of shape (5,)) or a batch (shape (..., 5); the
leading dimensions of the arguments broadcast against each other) and works in SI units:
angles in rad, rates in rad/s, torques in N m, inertias in kg m^2, energies in J.
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from ..cache import build_once
from ..errors import ConfigError, ModelError, UnknownFormError
from ..parameters import ParameterSet, load_parameters
from .chain import Chain, chain_of, load_arm
from .compiled import FUNCTION_INPUTS, CompiledModel, compile_model, load_by_source, record_source, source_entry
from .links import LinkTable

if TYPE_CHECKING:
    from .symbolic import SymbolicModel

__all__ = ["Model", "build_model", "FORMS", "ENGINES"]

#: The model forms :func:`build_model` knows: the explicit ones (``forms.FORM_BUILDERS``; a test
#: holds the two lists equal), and "links" (derived). Spelled out so that the model starts without sympy.
FORMS: tuple[str, ...] = ("full", "paper", "printed", "links")

#: A batch of states runs through maps of this many states with the constants shared (and one map of the rest):
#: casadi builds such a map in a time proportional to its size (0.1 s for 20 000 states of fdyn, more than the
#: evaluation), so a fixed size, built once per function and process, serves every batch and every parameter set.
_CHUNK = 1024
_MAX_REMAINDERS = 16  # maps of the remainders' sizes kept per function (one per batch size seen)
_maps: dict[int, tuple[ca.Function, OrderedDict[int, ca.Function]]] = {}
_maps_lock = threading.Lock()


def _keep_recent(sizes: OrderedDict[int, Any]) -> None:
    """Drop the least recently used remainder's entry once ``sizes`` holds more than :data:`_MAX_REMAINDERS` of
    them (the :data:`_CHUNK` entry stays)."""
    if len(sizes) > _MAX_REMAINDERS + 1:
        sizes.pop(next(k for k in sizes if k != _CHUNK))


def _shared_map(f: ca.Function, n: int, shared: int) -> ca.Function:
    """``f`` mapped over n states with its input ``shared`` (the constants) common to all: one per function and
    size in the process, whatever the constants (they stay an input)."""
    with _maps_lock:
        hit = _maps.get(id(f))
        if hit is None or hit[0] is not f:  # an id reused by another function: start again
            if len(_maps) > 256:
                _maps.clear()
            hit = _maps[id(f)] = (f, OrderedDict())
        sizes = hit[1]
        if n in sizes:
            sizes.move_to_end(n)
            return sizes[n]
    fm = f.map(f"{f.name()}_map{n}", "serial", n, [shared], [])
    with _maps_lock:
        sizes[n] = fm
        _keep_recent(sizes)
    return fm


class _Evaluator:
    """Calls one casadi Function with the constants bound, through casadi's buffer interface.

    The buffer interface copies no data and skips casadi's DM conversion: a call from Python
    costs a few microseconds. A batch of N states runs through maps of :data:`_CHUNK` states (and one of the
    remainder) with the constants shared, each handed a contiguous (chunk, 5) block of the states, which is
    casadi's column-major (5, chunk). The maps are the process's (:func:`_shared_map`), the buffers this
    evaluator's, per thread.
    """

    def __init__(self, f: ca.Function, p: np.ndarray) -> None:
        self.f = f
        self.p = np.ascontiguousarray(p, dtype=float)
        self.n_state = f.n_in() - 1  # the constants are always the last input
        self.sizes = [f.size1_in(i) for i in range(self.n_state)]
        self.out_rows = f.size1_out(0)
        self.out_cols = f.size2_out(0)
        self._local = threading.local()

    def _single(self) -> tuple[list[np.ndarray], np.ndarray, Any, Any]:
        slot = getattr(self._local, "single", None)
        if slot is None:
            buf, ev = self.f.buffer()
            ins = [np.zeros(self.f.nnz_in(i)) for i in range(self.n_state)]
            out = np.zeros(self.f.nnz_out(0))
            for i, a in enumerate(ins):
                buf.set_arg(i, memoryview(a))
            buf.set_arg(self.n_state, memoryview(self.p))
            buf.set_res(0, memoryview(out))
            slot = (ins, out, buf, ev)
            self._local.single = slot
        return slot

    def _mapped(self, n: int) -> tuple[list[np.ndarray], np.ndarray, Any, Any]:
        """The map of n states with its buffer, its input blocks (n, size) and its output (n r c), this thread's."""
        slots: OrderedDict[int, Any] = getattr(self._local, "mapped", None)
        if slots is None:
            slots = self._local.mapped = OrderedDict()
        if n in slots:
            slots.move_to_end(n)
            return slots[n]
        buf, ev = _shared_map(self.f, n, self.n_state).buffer()
        ins = [np.zeros((n, size)) for size in self.sizes]
        out = np.zeros(n * self.out_rows * self.out_cols)
        for i, a in enumerate(ins):
            buf.set_arg(i, memoryview(a.reshape(-1)))
        buf.set_arg(self.n_state, memoryview(self.p))
        buf.set_res(0, memoryview(out))
        slots[n] = (ins, out, buf, ev)
        _keep_recent(slots)
        return slots[n]

    def __call__(self, *args: Any) -> np.ndarray:
        arrays = [np.asarray(a, dtype=float) for a in args]
        for name, a, n in zip(self.f.name_in(), arrays, self.sizes, strict=False):
            if a.ndim == 0 or a.shape[-1] != n:
                raise ConfigError(f"expected an array of shape (..., {n}), found shape {a.shape}", key=name)
        batch = np.broadcast_shapes(*(a.shape[:-1] for a in arrays))
        r, c = self.out_rows, self.out_cols
        if batch == ():
            ins, out, _, ev = self._single()
            for dst, src in zip(ins, arrays, strict=True):
                dst[:] = src
            ev()
            res = out.reshape(c, r).T  # casadi is column-major
            return res[:, 0].copy() if c == 1 and r > 1 else (res.copy() if r > 1 else np.float64(res[0, 0]))
        n = math.prod(batch)
        flat = [np.broadcast_to(a, (*batch, size)).reshape(n, size) for a, size in zip(arrays, self.sizes,
                                                                                        strict=True)]  # fmt: skip
        result = np.empty(n * r * c)
        lo = 0
        while lo < n:
            m = _CHUNK if n - lo >= _CHUNK else n - lo
            ins, out, _, ev = self._mapped(m)
            for dst, src in zip(ins, flat, strict=True):
                dst[:] = src[lo : lo + m]
            ev()
            result[lo * r * c : (lo + m) * r * c] = out
            lo += m
        blocks = result.reshape(n, c, r)  # block b holds column-major (r, c)
        if c == 1:
            res = blocks[:, 0, :]
            return res.reshape((*batch, r)) if r > 1 else res[:, 0].reshape(batch)
        return np.swapaxes(blocks, -1, -2).reshape((*batch, r, c))


@dataclass(frozen=True, eq=False)
class Model:
    """A compiled model form with a parameter set bound: eq. (1), M qdd + C qd + G = tau.

    Build one with :func:`build_model`. The symbolic description is :attr:`sym`; the numeric
    methods below evaluate the compiled casadi Functions of :attr:`compiled`.

    Attributes
    ----------
    form : str
        ``"full"``, ``"paper"``, ``"printed"`` or ``"links"``.
    params : ParameterSet
        The constants bound to the numeric methods.
    sym : SymbolicModel
        The sympy expressions (``sym.M``, ``sym.C``, ``sym.G``, ``sym.V``; ``sym.q``, ...).
    compiled : CompiledModel
        The casadi Functions, with the constants as their last input ``p``.
    links : LinkTable or None
        The link table of a ``"links"`` model.
    """

    form: str
    params: ParameterSet
    symbolic: SymbolicModel | None
    compiled: CompiledModel
    links: LinkTable | Chain | None = None
    meta: dict[str, Any] = field(default_factory=dict, repr=False)
    _evals: dict[str, _Evaluator] = field(default_factory=dict, init=False, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    @property
    def sym(self) -> SymbolicModel:
        """The sympy expressions (built on first use when the model came from the start-up index)."""
        if self.symbolic is None:
            built = _links_symbolic(self.links, True) if self.links is not None else _symbolic(self.form)
            object.__setattr__(self, "symbolic", built)
        return self.symbolic  # type: ignore[return-value]

    @property
    def description(self) -> str:
        """One line on what the form is."""
        return str(self.meta["description"]) if "description" in self.meta else self.sym.spec.description

    @property
    def n_joints(self) -> int:
        """Number of joints (5 for the exoskeleton)."""
        return int(self.meta["n_joints"]) if "n_joints" in self.meta else len(self.sym.q)

    @property
    def has_potential(self) -> bool:
        """True when G is the gradient of a potential, so :meth:`energy` exists."""
        return bool(self.meta["has_potential"]) if "has_potential" in self.meta else self.sym.V is not None

    @property
    def p(self) -> np.ndarray:
        """The bound constants as a vector, in the order of ``params.names``."""
        return self.params.vector()

    def function(self, name: str) -> ca.Function:
        """The compiled casadi Function ``name`` (constants ``p`` as its last input)."""
        try:
            return self.compiled.functions[name]
        except KeyError:
            raise self._missing(name) from None

    def _missing(self, name: str) -> ModelError:
        if name in ("potential", "energy"):
            return ModelError(
                f"model form {self.form!r} has no potential: its G is not a gradient"
                " (frozen-wrist gravity, MODEL_NOTES section 4, item 13); use kinetic() or form 'full'"
            )
        return ModelError(f"no function {name!r} (expected one of: {', '.join(FUNCTION_INPUTS)})")

    def _eval(self, name: str) -> _Evaluator:
        ev = self._evals.get(name)
        if ev is None:
            with self._lock:
                ev = self._evals.get(name)
                if ev is None:
                    ev = _Evaluator(self.function(name), self.params.vector())
                    self._evals[name] = ev
        return ev

    def _shaped(self, value: Any, *args: Any, dims: int) -> np.ndarray:
        """An n x n (dims 2) or n (dims 1) result of a batch of states, also for a one-joint arm
        (whose 1 x 1 results casadi hands back as scalars)."""
        if self.n_joints != 1:
            return value
        batch = np.broadcast_shapes(*(np.shape(a)[:-1] for a in args))
        return np.reshape(value, (*batch, *((1, 1) if dims == 2 else (1,))))

    def inertia(self, q: Any) -> np.ndarray:
        """Inertia matrix M(q) of eq. (1), kg m^2; shape (..., n, n) for q of shape (..., n)."""
        return self._shaped(self._eval("inertia")(q), q, dims=2)

    def coriolis(self, q: Any, qd: Any) -> np.ndarray:
        """Coriolis/centrifugal matrix C(q, qd) of eq. (1), kg m^2/s; C qd is the torque in N m."""
        return self._shaped(self._eval("coriolis")(q, qd), q, qd, dims=2)

    def gravload(self, q: Any) -> np.ndarray:
        """Gravity torque G(q) of eq. (1), N m."""
        return self._shaped(self._eval("gravload")(q), q, dims=1)

    def fdyn(self, q: Any, qd: Any, tau: Any) -> np.ndarray:
        """Joint accelerations qdd (rad/s^2) solving M(q) qdd + C(q, qd) qd + G(q) = tau (N m)."""
        return self._shaped(self._eval("fdyn")(q, qd, tau), q, qd, tau, dims=1)

    def kinetic(self, q: Any, qd: Any) -> np.ndarray | np.float64:
        """Kinetic energy qd^T M(q) qd / 2, J."""
        return self._eval("kinetic")(q, qd)

    def potential(self, q: Any) -> np.ndarray | np.float64:
        """Potential energy V(q) with dV/dq = G, J (forms with a potential only)."""
        return self._eval("potential")(q)

    def energy(self, q: Any, qd: Any) -> np.ndarray | np.float64:
        """Total energy, kinetic plus potential, J (forms with a potential only)."""
        return self._eval("energy")(q, qd)

    @property
    def engine(self) -> str:
        """"recursive" for a model of :mod:`exo_design.model.recursive`, else "symbolic"."""
        return str(self.meta.get("engine", "symbolic"))

    def torque_expression(self, q: Any, qd: Any, qdd: Any, p: Any | None = None) -> Any:
        """The casadi expression of M(q) qdd + C(q, qd) qd + G(q) (N m), eq. (1): one RNEA pass for a recursive
        model (O(n)), the compiled M, C and G otherwise (the closed forms' expressions, as they were audited)."""
        pc = ca.DM(self.p) if p is None else p
        if "rnea" in self.compiled.functions:
            return self.function("rnea")(q, qd, qdd, pc)
        return (ca.mtimes(self.function("inertia")(q, pc), qdd) + ca.mtimes(self.function("coriolis")(q, qd, pc), qd)
                + self.function("gravload")(q, pc))  # fmt: skip

    def with_params(self, params: ParameterSet) -> Model:
        """The same compiled form with other constants bound (no recompilation)."""
        _check_params(params, self.params.names)
        return Model(form=self.form, params=params, symbolic=self.symbolic, compiled=self.compiled, links=self.links,
                     meta=self.meta)  # fmt: skip


@cache
def _symbolic(form: str) -> SymbolicModel:
    from .forms import FORM_BUILDERS
    from .symbolic import SymbolicModel

    return SymbolicModel.from_spec(FORM_BUILDERS[form]())


def _meta(sym: SymbolicModel) -> dict[str, Any]:
    return {"n_joints": len(sym.q), "has_potential": sym.spec.has_potential,
            "constants": [c.name for c in sym.constants], "default_parameters": sym.spec.default_parameters,
            "description": sym.spec.description}  # fmt: skip


_quick: dict[str, tuple[CompiledModel, dict[str, Any]]] = {}


def _explicit_quick(form: str) -> tuple[CompiledModel, dict[str, Any]] | None:
    """The start-up index's entry of a form (or of a derived arm, ``links:<fingerprint>``), or None."""
    with _lock:
        hit = _quick.get(form)
    if hit is None:
        hit = load_by_source(form)
        if hit is not None:
            with _lock:
                _quick[form] = hit
    return hit


def _explicit(form: str, use_cache: bool) -> tuple[SymbolicModel | None, CompiledModel, dict[str, Any]]:
    """An explicit form: from the start-up index without sympy when it is there, else compiled and indexed."""
    def quick() -> tuple[SymbolicModel | None, CompiledModel, dict[str, Any]] | None:
        hit = _explicit_quick(form)
        return None if hit is None else (None, hit[0], hit[1])

    def compile_form() -> tuple[SymbolicModel | None, CompiledModel, dict[str, Any]]:
        sym = _symbolic(form)
        compiled = _compile(form, sym, use_cache)
        meta = _meta(sym)
        if use_cache:
            record_source(form, compiled.key, meta)
        return sym, compiled, meta

    # another process compiling the same form: wait for it, then read it
    return build_once(source_entry(form), quick, compile_form) if use_cache else compile_form()


_lock = threading.Lock()
_compiled: dict[tuple[str, bool], CompiledModel] = {}
_derived: dict[tuple[str, bool], SymbolicModel] = {}


def _compile(tag: str, sym: SymbolicModel, use_cache: bool) -> CompiledModel:
    with _lock:
        hit = _compiled.get((tag, use_cache))
        if hit is None:
            hit = compile_model(sym, use_cache=use_cache)
            _compiled[(tag, use_cache)] = hit
        return hit


def _links_symbolic(table: LinkTable | Chain, use_cache: bool) -> SymbolicModel:
    from .derive import derived_form, joint_symbols
    from .symbolic import SymbolicModel
    from .symbols import Symbols

    key = (table.fingerprint(), use_cache)
    with _lock:
        hit = _derived.get(key)
    if hit is None:
        spec, _, _ = derived_form(table, use_cache=use_cache)
        q, qd = joint_symbols(table.n_joints)
        hit = SymbolicModel(spec=spec, symbols=Symbols(q=q, qd=qd, constants=()))
        with _lock:
            _derived[key] = hit
    return hit


def _check_params(params: Any, names: tuple[str, ...]) -> None:
    if not isinstance(params, ParameterSet):
        raise ConfigError(f"expected a ParameterSet (see load_parameters), found {type(params).__name__}", key="params")
    if params.names != names:
        raise ConfigError("parameter set does not hold the model's constants in canonical order", key="params")


ENGINES = ("symbolic", "recursive")


def default_engine(table: LinkTable | Chain) -> str:
    """The engine an arm gets unless one is asked for: "symbolic" for a link table, "recursive" for a URDF's chain
    (or any :class:`~exo_design.model.chain.Chain`)."""
    return "symbolic" if isinstance(table, LinkTable) else "recursive"


def _recursive(table: LinkTable | Chain) -> Model:
    """A ``links`` model whose functions are the recursive algorithms of :mod:`exo_design.model.recursive`."""
    from .recursive import recursive_functions

    chain = chain_of(table)
    key, functions = recursive_functions(chain)
    meta = {"n_joints": chain.n_joints, "has_potential": True, "constants": [], "engine": "recursive",
            "description": f"{chain.name}: recursive dynamics (RNEA, ABA) of the chain, in casadi"}  # fmt: skip
    return Model(form="links", params=ParameterSet.empty(table.source), symbolic=None,
                 compiled=CompiledModel(key=key, functions=functions, from_cache=False), links=table, meta=meta)


def build_model(
    form: str,
    params: ParameterSet | None = None,
    *,
    links: LinkTable | Chain | str | Path | None = None,
    tip: str | None = None,
    locked: tuple[str, ...] = (),
    use_cache: bool = True,
    engine: str | None = None,
) -> Model:
    """Build a model form of eq. (1) and bind a parameter set to it.

    Parameters
    ----------
    form : {"full", "paper", "printed", "links"}
        ``"full"``: the consistent wrist-dependent model (MODEL_NOTES section 5), C by
        Christoffel symbols, G = dV/dq. ``"paper"``: the printed model with its typos corrected
        (section 3), with the paper's C and frozen-wrist G. ``"printed"``: the paper read
        literally (for the audit). ``"links"``: derived by the Lagrangian from a link table
        (:mod:`exo_design.model.derive`); its numbers come from the table, so it takes no
        ``params``.
    params : ParameterSet, optional
        Default: ``load_parameters(which="printed")`` for ``"printed"``, the corrected
        constants for ``"full"`` and ``"paper"``.
    links : LinkTable, Chain or path, optional
        For ``"links"`` only: the arm, as a link table (TOML) or a URDF file (``.urdf``,
        :mod:`exo_design.model.urdf`); default: the shipped AKB PUMA 560, joint 6 locked.
    tip, locked : str, tuple of str, optional
        For a URDF file: the link the chain ends at, and the joints held at q = 0, by name.
    use_cache : bool
        Use the on-disk caches of derivations and compiled functions (default True).
    engine : {"symbolic", "recursive"}, optional
        For ``"links"`` only: the Lagrangian derivation in exact arithmetic (the ground truth, for the audit),
        or the recursive algorithms in casadi (:mod:`exo_design.model.recursive`: RNEA and ABA, O(n) per call,
        no sympy), which the loop, the sampled controller and the C export use for any arm. Default: the
        derivation for a link table (the AKB arm's is the audit's ground truth), the recursive algorithms for a
        URDF or a chain (a published robot's derivation can take minutes; ask for "symbolic" to have it).

    Returns
    -------
    Model

    Raises
    ------
    UnknownFormError
        For a form not in :data:`FORMS`; the message lists the valid ones.
    ConfigError
        For ``params`` given to ``"links"``, ``links`` given to another form, or a bad table.
    """
    if form not in FORMS:
        raise UnknownFormError(f"unknown model form {form!r} (expected one of: {', '.join(FORMS)})", key="form")
    if form == "links":
        if params is not None:
            raise ConfigError("the 'links' form takes its numbers from the link table, not a parameter set",
                              key="params")  # fmt: skip
        if engine is not None and engine not in ENGINES:
            raise ConfigError(f"unknown engine {engine!r} (expected one of: {', '.join(ENGINES)})", key="engine")
        table = links if isinstance(links, (LinkTable, Chain)) else load_arm(links, tip=tip, locked=locked)
        if engine is None:
            engine = default_engine(table)
        if engine == "recursive":
            return _recursive(table)
        tag = f"links:{chain_of(table).fingerprint()}"  # the arm's every number: the key of its derivation

        def quick() -> Model | None:  # compiled before: neither the polynomials nor sympy are needed
            hit = _explicit_quick(tag)
            return None if hit is None else Model(form=form, params=ParameterSet.empty(table.source), symbolic=None,
                                                  compiled=hit[0], links=table, meta=hit[1])  # fmt: skip

        def derive() -> Model:
            sym = _links_symbolic(table, use_cache)
            compiled = _compile(tag, sym, use_cache)
            meta = _meta(sym)
            if use_cache:
                record_source(tag, compiled.key, meta)
            return Model(form=form, params=ParameterSet.empty(table.source), symbolic=sym, compiled=compiled,
                         links=table, meta=meta)  # fmt: skip

        return build_once(source_entry(tag), quick, derive) if use_cache else derive()
    if links is not None or tip is not None or locked:
        raise ConfigError(f"a link table is only used by the 'links' form, not {form!r}", key="links")
    if engine not in (None, "symbolic"):
        raise ConfigError(f"the engine is chosen for the 'links' form only, not {form!r}", key="engine")
    sym, compiled, meta = _explicit(form, use_cache)
    if params is None:
        params = load_parameters(which=meta["default_parameters"])
    _check_params(params, tuple(meta["constants"]))
    return Model(form=form, params=params, symbolic=sym, compiled=compiled, meta=meta)
