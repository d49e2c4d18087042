"""Calls into casadi that the simulations make many times: on numpy memory, and with what they build kept.

:func:`call_on_buffers` evaluates a Function through casadi's buffer interface (no DM built or converted);
:func:`integrator_window` keeps the continuous loop's CVODES integrators, which take some 10 ms each to build,
per loop and thread instead of per run.
"""

from __future__ import annotations

import threading
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["call_on_buffers", "integrator_window"]

_MAX_STEPS = 50000  # CVODES steps per window (a 1 s window of the paper scenario needs a few thousand)


def call_on_buffers(f: Any, args: list[np.ndarray]) -> list[np.ndarray]:
    """f's outputs for its dense inputs, through a casadi buffer on numpy memory: a C-ordered (c, r) array is the
    column-major (r, c) matrix casadi reads and writes, so each output comes back as its transpose (columns, rows)."""
    buf, trigger = f.buffer()
    args = [np.ascontiguousarray(a, dtype=float) for a in args]
    outs = [np.empty((f.size2_out(i), f.size1_out(i))) for i in range(f.n_out())]
    for i, a in enumerate(args):
        if a.size != f.numel_in(i):
            raise ValueError(f"{f.name()}: input {i} has {a.size} entries, expected {f.numel_in(i)}")
        buf.set_arg(i, memoryview(a))
    for i, o in enumerate(outs):
        buf.set_res(i, memoryview(o))
    trigger()
    return outs


_windows = threading.local()


def integrator_window(dae: Any, reltol: float, abstol: float, k: int) -> Any:
    """An integrator of ``dae`` over s in [0, 1] with k + 1 samples (the continuous loop's windows), kept per
    thread: keyed by the DAE's identity (held, so that the id is never another function's) and the options."""
    cache: dict[tuple, tuple[Any, Any]] = getattr(_windows, "cache", None) or {}
    _windows.cache = cache
    key = (id(dae), reltol, abstol, k)
    hit = cache.get(key)
    if hit is None or hit[0] is not dae:
        if len(cache) > 64:
            cache.clear()
        opts = {"reltol": reltol, "abstol": abstol, "max_num_steps": _MAX_STEPS,
                "disable_internal_warnings": True, "show_eval_warnings": False}  # failures are raised, not printed
        hit = cache[key] = (dae, ca.integrator(f"window{k}", "cvodes", dae, 0.0, np.linspace(0.0, 1.0, k + 1), opts))
    return hit[1]
