"""The one translator from sympy expressions to casadi SX expressions.

The expressions are first reduced by ``sympy.cse`` (common subexpressions become intermediate
symbols), then each node is mapped to the casadi operation of the same meaning by walking the
expression tree; a memo shares every repeated node. There is no string round trip and nothing
is evaluated: an unsupported construct raises :class:`~exo_design.errors.TranslationError`
naming it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import casadi as ca
import sympy as sp

from ..errors import TranslationError

__all__ = ["to_casadi", "TRANSLATOR_VERSION"]

#: Bumped whenever the mapping below changes, so that disk caches keyed on it are rebuilt.
TRANSLATOR_VERSION = "1"

_UNARY: dict[type, Callable[[Any], Any]] = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.asin: ca.asin,
    sp.acos: ca.acos,
    sp.atan: ca.atan,
    sp.sinh: ca.sinh,
    sp.cosh: ca.cosh,
    sp.tanh: ca.tanh,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
}


def _pow(base: Any, expo: sp.Expr, expo_value: Any) -> Any:
    if expo.is_Integer:
        k = int(expo)
        if k == 2:
            return base * base
        if k == -1:
            return 1 / base
        if k < 0:
            return 1 / ca.constpow(base, -k)
        return ca.constpow(base, k)
    if expo == sp.S.Half:
        return ca.sqrt(base)
    if expo == -sp.S.Half:
        return 1 / ca.sqrt(base)
    if expo.is_Number:
        return ca.constpow(base, float(expo))
    return ca.power(base, expo_value)


def _node(e: sp.Basic, args: list[Any], memo: Mapping[sp.Basic, Any]) -> Any:
    if isinstance(e, sp.Add):
        total = args[0]
        for a in args[1:]:
            total = total + a
        return total
    if isinstance(e, sp.Mul):
        prod = args[0]
        for a in args[1:]:
            prod = prod * a
        return prod
    if isinstance(e, sp.Pow):
        return _pow(args[0], e.exp, args[1])
    fn = _UNARY.get(type(e))
    if fn is not None and len(args) == 1:
        return fn(args[0])
    if isinstance(e, sp.atan2):
        return ca.atan2(args[0], args[1])
    if isinstance(e, sp.Max):
        out = args[0]
        for a in args[1:]:
            out = ca.fmax(out, a)
        return out
    if isinstance(e, sp.Min):
        out = args[0]
        for a in args[1:]:
            out = ca.fmin(out, a)
        return out
    raise TranslationError(f"cannot translate {type(e).__name__} to casadi: {e}")


def _leaf(e: sp.Basic, memo: Mapping[sp.Basic, Any]) -> Any:
    if e in memo:
        return memo[e]
    if e.is_Number or isinstance(e, sp.NumberSymbol):
        value = complex(e)
        if value.imag != 0:
            raise TranslationError(f"complex constant {e} cannot be translated")
        return value.real
    if isinstance(e, sp.Symbol):
        raise TranslationError(f"symbol {e.name!r} is not an input of the function being built")
    return None


def _translate(expr: sp.Basic, memo: dict[sp.Basic, Any]) -> Any:
    """Translate one expression bottom-up, without recursion, filling ``memo``."""
    leaf = _leaf(expr, memo)
    if leaf is not None:
        return leaf
    stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
    while stack:
        e, ready = stack.pop()
        if e in memo:
            continue
        if not ready:
            leaf = _leaf(e, memo)
            if leaf is not None:
                memo[e] = leaf
                continue
            stack.append((e, True))
            for a in e.args:
                if a not in memo:
                    stack.append((a, False))
            continue
        memo[e] = _node(e, [memo[a] for a in e.args], memo)
    return memo[expr]


def to_casadi(exprs: Sequence[sp.Expr], inputs: Mapping[sp.Symbol, Any]) -> list[Any]:
    """Translate sympy expressions to casadi expressions, sharing common subexpressions.

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        Scalar expressions.
    inputs : Mapping
        Every free symbol of ``exprs`` mapped to a casadi scalar (an element of an ``SX``).

    Returns
    -------
    list
        One casadi scalar expression per input expression.

    Raises
    ------
    TranslationError
        For a free symbol not in ``inputs`` or an unsupported function.
    """
    replacements, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols("_cse"), order="none")
    memo: dict[sp.Basic, Any] = dict(inputs)
    for sym, sub in replacements:
        memo[sym] = _translate(sub, memo)
    out = []
    for e in reduced:
        value = _translate(e, memo)
        out.append(value)
    return out
