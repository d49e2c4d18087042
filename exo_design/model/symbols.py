"""The symbols every model form is written in: joint angles, joint rates and the constants.

Joint numbering follows the paper and MODEL_NOTES section 1: 1 waist (shoulder abduction),
2 shoulder, 3 elbow, 4 forearm roll (internal/external rotation), 5 wrist pitch. Angles in rad,
rates in rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import sympy as sp

from ..parameters import load_parameters

__all__ = ["N_JOINTS", "Symbols", "symbols"]

N_JOINTS = 5


@dataclass(frozen=True)
class Symbols:
    """The symbols of the 5-DOF model.

    Attributes
    ----------
    q, qd : tuple of sympy.Symbol
        Joint angles q1..q5 (rad) and rates qd1..qd5 (rad/s), real.
    constants : tuple of sympy.Symbol
        The explicit constants in the canonical order of the parameter file, real.
    """

    q: tuple[sp.Symbol, ...]
    qd: tuple[sp.Symbol, ...]
    constants: tuple[sp.Symbol, ...]

    def __getitem__(self, name: str) -> sp.Symbol:
        """The constant symbol called ``name`` (``"I13"``, ``"g1"``, ...)."""
        return self._by_name()[name]

    def _by_name(self) -> dict[str, sp.Symbol]:
        return {s.name: s for s in self.constants}


@lru_cache(maxsize=1)
def symbols() -> Symbols:
    """The shared :class:`Symbols` (one set per process, so that expressions compose)."""
    names = load_parameters().names
    return Symbols(
        q=tuple(sp.symbols(f"q1:{N_JOINTS + 1}", real=True)),
        qd=tuple(sp.symbols(f"qd1:{N_JOINTS + 1}", real=True)),
        constants=tuple(sp.Symbol(n, real=True) for n in names),
    )
