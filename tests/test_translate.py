"""The sympy-to-casadi translator against sympy.lambdify, and the disk cache of compiled functions."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
import sympy as sp

import exo_design as ex
from exo_design import TranslationError
from exo_design.model.compiled import cache_dir, compile_model
from exo_design.model.translate import to_casadi


def _casadi_eval(exprs, symbols, values):
    x = ca.SX.sym("x", len(symbols))
    out = to_casadi(exprs, {s: x[i] for i, s in enumerate(symbols)})
    f = ca.Function("f", [x], [ca.vertcat(*out)])
    return np.array(f(values)).ravel()


@pytest.mark.parametrize("form", ["full", "paper", "printed"])
def test_translator_agrees_with_lambdify(form, request, rng):
    model = request.getfixturevalue(form)
    sym = model.sym
    args = list(sym.q) + list(sym.qd) + list(sym.constants)
    exprs = list(sym.M) + list(sym.C) + list(sym.G)
    ref = sp.lambdify(args, exprs, modules="numpy", cse=True)
    base = model.params
    for k in range(25):
        q = rng.uniform(-np.pi, np.pi, 5)
        qd = rng.uniform(-3, 3, 5)
        params = base.sample(rng) if k % 2 else base
        want = np.array(ref(*q, *qd, *params.values), dtype=float)
        m = model.with_params(params)
        got = np.concatenate([m.inertia(q).ravel(), m.coriolis(q, qd).ravel(), m.gravload(q)])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_translator_covers_the_supported_functions(rng):
    x, y = sp.symbols("x y", real=True)
    exprs = [
        sp.tanh(x) * sp.exp(-y**2), sp.sqrt(1 + x**2), (2 + x) ** -3, 1 / (3 + y), sp.Abs(x) * sp.sign(y),
        sp.atan2(y, x), sp.Max(x, y, 0), sp.Min(x, y), sp.Rational(3, 7) * sp.pi * x, sp.log(2 + sp.cos(x)),
        sp.asin(x / 4) + sp.acos(y / 4) + sp.atan(x * y), sp.sinh(x) - sp.cosh(y) + sp.tan(x / 3),
        (1 + x**2) ** sp.Rational(1, 3), (2 + y) ** (-sp.S.Half), x**7 - y**5, sp.E * x, sp.Float(0.1) * y,
        (1 + x**2) ** y,
    ]  # fmt: skip
    ref = sp.lambdify([x, y], exprs, modules="numpy")
    for _ in range(30):
        v = rng.uniform(-1.5, 1.5, 2)
        np.testing.assert_allclose(_casadi_eval(exprs, [x, y], v), np.array(ref(*v), dtype=float),
                                   rtol=1e-13, atol=1e-14)  # fmt: skip


def test_translator_rejects_what_it_cannot_translate():
    x, z = sp.symbols("x z", real=True)
    with pytest.raises(TranslationError, match="gamma"):
        _casadi_eval([sp.gamma(x)], [x], np.array([0.5]))
    with pytest.raises(TranslationError, match="'z'"):
        _casadi_eval([x + z], [x], np.array([0.5]))
    with pytest.raises(TranslationError, match="ImaginaryUnit"):
        _casadi_eval([sp.I * x], [x], np.array([0.5]))


def test_translator_shares_common_subexpressions():
    """A repeated subexpression is computed once: the casadi graph stays small."""
    x = sp.symbols("x0:5", real=True)
    shared = sp.sin(x[0] + x[1]) * sp.cos(x[2] - x[3]) + x[4] ** 3
    exprs = [shared * k + x[k] for k in range(5)]
    xs = ca.SX.sym("x", 5)
    f = ca.Function("f", [xs], [ca.vertcat(*to_casadi(exprs, {s: xs[i] for i, s in enumerate(x)}))])
    naive = ca.Function("g", [xs], [ca.vertcat(*[
        (ca.sin(xs[0] + xs[1]) * ca.cos(xs[2] - xs[3]) + xs[4] ** 3) * k + xs[k] for k in range(5)])])  # fmt: skip
    assert f.n_instructions() < naive.n_instructions()


def test_cache_round_trip_and_keys(tmp_path, monkeypatch):
    monkeypatch.setenv("EXO_DESIGN_CACHE", str(tmp_path))
    sym = ex.build_model("paper").sym
    cold = compile_model(sym)
    warm = compile_model(sym)
    assert not cold.from_cache and warm.from_cache and cold.key == warm.key
    folder = cache_dir() / "models" / cold.key
    meta = json.loads((folder / "manifest.json").read_text())
    assert meta["key"] == cold.key and set(meta["functions"]) == set(cold.functions)
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    p = ex.load_parameters().vector()
    for name in ("inertia", "gravload"):
        np.testing.assert_array_equal(np.array(cold.functions[name](q, p)), np.array(warm.functions[name](q, p)))
    # Each form has its own key; no temporary directories are left behind.
    assert compile_model(ex.build_model("printed").sym).key != cold.key
    assert not [d for d in (tmp_path / "models").iterdir() if d.name.startswith(".tmp")]


def test_a_corrupt_cache_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("EXO_DESIGN_CACHE", str(tmp_path))
    sym = ex.build_model("paper").sym
    key = compile_model(sym).key
    (tmp_path / "models" / key / "fdyn.casadi").write_text("not a casadi function")
    again = compile_model(sym)
    assert not again.from_cache
    assert compile_model(sym).from_cache


def test_an_unwritable_cache_only_costs_a_translation(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("EXO_DESIGN_CACHE", str(blocker / "sub"))
    compiled = compile_model(ex.build_model("paper").sym)
    assert not compiled.from_cache and "fdyn" in compiled.functions


def test_a_second_start_does_not_translate_again(tmp_path):
    env = dict(os.environ, EXO_DESIGN_CACHE=str(tmp_path))
    code = ("import exo_design as ex, sys; m = ex.build_model('full');"
            "print(int(m.compiled.from_cache), repr(float(m.fdyn([0.1]*5, [0.2]*5, [1.0]*5)[2])))")  # fmt: skip
    first = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    f_cached, f_value = first.stdout.split()
    s_cached, s_value = second.stdout.split()
    assert (f_cached, s_cached) == ("0", "1")
    assert f_value == s_value
