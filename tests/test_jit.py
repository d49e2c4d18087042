"""The C compilation of casadi Functions: same numbers as casadi's VM, cached, and optional."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from exo_design import jit
from exo_design.model.compiled import cache_dir


def _function(scale: float = 1.0):
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p")
    y = ca.vertcat(ca.sin(x[0]) * p * scale, ca.exp(-x[1] ** 2) + ca.sqrt(1 + x[2] ** 2), ca.atan2(x[0], x[2]))
    return ca.Function("kernel", [x, p], [y])


@pytest.mark.skipif(not jit.jit_enabled(), reason="no C compiler on this machine")
def test_compiled_function_equals_the_vm_and_is_cached(rng):
    f = _function()
    g = jit.compiled(f)
    assert g is not f and "External" in repr(g)
    for _ in range(50):
        x, p = rng.uniform(-2, 2, 3), rng.uniform(-2, 2)
        # The C compiler may contract a*b+c into one fused multiply-add on another CPU: 1e-14, not bits.
        np.testing.assert_allclose(np.array(g(x, p)), np.array(f(x, p)), rtol=1e-14, atol=1e-15)
    assert jit.compiled(f) is g  # loaded once per process
    assert list((cache_dir() / "jit").glob("kernel-*.so"))


def test_jit_can_be_switched_off(monkeypatch):
    monkeypatch.setenv("EXO_DESIGN_JIT", "0")
    f = _function(2.0)
    assert jit.compiled(f) is f and not jit.jit_enabled()


def test_without_a_compiler_the_function_is_returned(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-xyz")
    f = _function(3.0)
    assert jit.compiled(f) is f
