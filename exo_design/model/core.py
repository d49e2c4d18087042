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
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ConfigError, ModelError, UnknownFormError
from ..parameters import ParameterSet, load_parameters
from .compiled import FUNCTION_INPUTS, CompiledModel, compile_model
from .forms import FORM_BUILDERS
from .symbolic import SymbolicModel
from .symbols import N_JOINTS

__all__ = ["Model", "build_model", "FORMS"]

#: The model forms :func:`build_model` knows.
FORMS: tuple[str, ...] = tuple(FORM_BUILDERS)

_MAX_BATCH_SIZES = 8  # mapped functions kept per evaluator (one per batch size seen)


class _Evaluator:
    """Calls one casadi Function with the constants bound, through casadi's buffer interface.

    The buffer interface copies no data and skips casadi's DM conversion: a call from Python
    costs a few microseconds. A batch of N states runs through ``Function.map(N)`` with the
    constants shared, so the states are handed over as one contiguous (N, 5) array, which is
    casadi's column-major (5, N). Buffers are kept per thread.
    """

    def __init__(self, f: ca.Function, p: np.ndarray) -> None:
        self.f = f
        self.p = np.ascontiguousarray(p, dtype=float)
        self.n_state = f.n_in() - 1  # the constants are always the last input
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

    def _mapped(self, n: int) -> tuple[Any, Any, Any]:
        cache: OrderedDict[int, Any] = getattr(self._local, "mapped", None)
        if cache is None:
            cache = self._local.mapped = OrderedDict()
        if n in cache:
            cache.move_to_end(n)
            return cache[n]
        fm = self.f.map(f"{self.f.name()}_map{n}", "serial", n, [self.n_state], [])
        buf, ev = fm.buffer()
        cache[n] = (fm, buf, ev)
        if len(cache) > _MAX_BATCH_SIZES:
            cache.popitem(last=False)
        return cache[n]

    def __call__(self, *args: Any) -> np.ndarray:
        arrays = [np.asarray(a, dtype=float) for a in args]
        for name, a in zip(self.f.name_in(), arrays, strict=False):
            if a.ndim == 0 or a.shape[-1] != N_JOINTS:
                raise ConfigError(f"expected an array of shape (..., {N_JOINTS}), found shape {a.shape}", key=name)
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
        _, buf, ev = self._mapped(n)
        keep = []
        for i, a in enumerate(arrays):
            a = np.ascontiguousarray(np.broadcast_to(a, (*batch, N_JOINTS)), dtype=float)
            keep.append(a)
            buf.set_arg(i, memoryview(a.reshape(-1)))
        buf.set_arg(self.n_state, memoryview(self.p))
        out = np.empty(n * r * c)
        buf.set_res(0, memoryview(out))
        ev()
        blocks = out.reshape(n, c, r)  # block b holds column-major (r, c)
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
        ``"full"``, ``"paper"`` or ``"printed"``.
    params : ParameterSet
        The constants bound to the numeric methods.
    sym : SymbolicModel
        The sympy expressions (``sym.M``, ``sym.C``, ``sym.G``, ``sym.V``; ``sym.q``, ...).
    compiled : CompiledModel
        The casadi Functions, with the constants as their last input ``p``.
    """

    form: str
    params: ParameterSet
    sym: SymbolicModel
    compiled: CompiledModel
    _evals: dict[str, _Evaluator] = field(default_factory=dict, init=False, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    @property
    def has_potential(self) -> bool:
        """True when G is the gradient of a potential, so :meth:`energy` exists."""
        return self.sym.V is not None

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

    def inertia(self, q: Any) -> np.ndarray:
        """Inertia matrix M(q) of eq. (1), kg m^2; shape (..., 5, 5) for q of shape (..., 5)."""
        return self._eval("inertia")(q)

    def coriolis(self, q: Any, qd: Any) -> np.ndarray:
        """Coriolis/centrifugal matrix C(q, qd) of eq. (1), kg m^2/s; C qd is the torque in N m."""
        return self._eval("coriolis")(q, qd)

    def gravload(self, q: Any) -> np.ndarray:
        """Gravity torque G(q) of eq. (1), N m."""
        return self._eval("gravload")(q)

    def fdyn(self, q: Any, qd: Any, tau: Any) -> np.ndarray:
        """Joint accelerations qdd (rad/s^2) solving M(q) qdd + C(q, qd) qd + G(q) = tau (N m)."""
        return self._eval("fdyn")(q, qd, tau)

    def kinetic(self, q: Any, qd: Any) -> np.ndarray | np.float64:
        """Kinetic energy qd^T M(q) qd / 2, J."""
        return self._eval("kinetic")(q, qd)

    def potential(self, q: Any) -> np.ndarray | np.float64:
        """Potential energy V(q) with dV/dq = G, J (forms with a potential only)."""
        return self._eval("potential")(q)

    def energy(self, q: Any, qd: Any) -> np.ndarray | np.float64:
        """Total energy, kinetic plus potential, J (forms with a potential only)."""
        return self._eval("energy")(q, qd)

    def with_params(self, params: ParameterSet) -> Model:
        """The same compiled form with other constants bound (no recompilation)."""
        _check_params(params, self.params.names)
        return Model(form=self.form, params=params, sym=self.sym, compiled=self.compiled)


@cache
def _symbolic(form: str) -> SymbolicModel:
    return SymbolicModel.from_spec(FORM_BUILDERS[form]())


_compiled_lock = threading.Lock()
_compiled: dict[tuple[str, bool], CompiledModel] = {}


def _compile(form: str, use_cache: bool) -> CompiledModel:
    with _compiled_lock:
        hit = _compiled.get((form, use_cache))
        if hit is None:
            hit = compile_model(_symbolic(form), use_cache=use_cache)
            _compiled[(form, use_cache)] = hit
        return hit


def _check_params(params: Any, names: tuple[str, ...]) -> None:
    if not isinstance(params, ParameterSet):
        raise ConfigError(f"expected a ParameterSet (see load_parameters), found {type(params).__name__}", key="params")
    if params.names != names:
        raise ConfigError("parameter set does not hold the model's constants in canonical order", key="params")


def build_model(form: str, params: ParameterSet | None = None, *, use_cache: bool = True) -> Model:
    """Build a model form of eq. (1) and bind a parameter set to it.

    Parameters
    ----------
    form : {"full", "paper", "printed"}
        ``"full"``: the consistent wrist-dependent model (MODEL_NOTES section 5), C by
        Christoffel symbols, G = dV/dq. ``"paper"``: the printed model with its typos corrected
        (section 3), with the paper's C and frozen-wrist G. ``"printed"``: the paper read
        literally (for the audit).
    params : ParameterSet, optional
        Default: ``load_parameters(which="printed")`` for ``"printed"``, the corrected
        constants otherwise.
    use_cache : bool
        Use the on-disk cache of compiled functions (default True).

    Returns
    -------
    Model

    Raises
    ------
    UnknownFormError
        For a form not in :data:`FORMS`; the message lists the valid ones.
    """
    if form not in FORM_BUILDERS:
        raise UnknownFormError(f"unknown model form {form!r} (expected one of: {', '.join(FORMS)})", key="form")
    sym = _symbolic(form)
    if params is None:
        params = load_parameters(which=sym.spec.default_parameters)  # type: ignore[arg-type]
    _check_params(params, tuple(s.name for s in sym.constants))
    return Model(form=form, params=params, sym=sym, compiled=_compile(form, use_cache))
