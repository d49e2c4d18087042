"""One number formatter for everything a person reads: reports, tables and the terminal.

:func:`fmt` gives each kind of quantity the significant digits that suit it (an eps to 4, a
margin to 2, a constant to 6), fixed notation between 1e-3 and 1e5 and a short exponent outside
(``4.323e-4``, not ``0.000432288`` nor ``4.323e-04``), trailing zeros dropped, and no
floating-point noise (``0.5`` for 0.5000000000000001). Machine-readable outputs (JSON, NetCDF)
keep every digit; this module is only for reading.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["DIGITS", "fmt", "fmt_list", "fmt_percent"]

#: Significant digits per kind of quantity.
DIGITS: dict[str, int] = {
    "default": 4,
    "eps": 4,        # eps, eps*, eps_min, eps windows (dimensionless)
    "constant": 6,   # the model's constants (kg m^2, N m): the audit compares digits
    "time": 3,       # s
    "angle": 3,      # rad (tracking errors, bounds)
    "torque": 3,     # N m
    "margin": 2,     # relative margins of requirements
    "ratio": 3,      # ratios, norms, sigma
    "residual": 2,   # residuals, deviations, tolerances of checks
    "rate": 4,       # Hz, per second
}

_EM = "–"  # what a missing value shows


def fmt(x: Any, kind: str = "default", *, digits: int | None = None, unit: str = "") -> str:
    """``x`` as text for a reader.

    Parameters
    ----------
    x : float, int, bool or None
        The value. None shows as an en dash, booleans as yes/no, integers in full.
    kind : str
        A key of :data:`DIGITS` (the significant digits of that kind of quantity).
    digits : int, optional
        Significant digits, overriding ``kind``.
    unit : str
        Appended after a space when given.

    Returns
    -------
    str
    """
    if kind not in DIGITS and digits is None:
        raise ValueError(f"unknown kind of quantity {kind!r} (expected one of {sorted(DIGITS)})")
    if x is None:
        return _EM
    if isinstance(x, bool):
        text = "yes" if x else "no"
    elif isinstance(x, int):
        text = str(x)
    else:
        text = _float(float(x), digits if digits is not None else DIGITS[kind])
    return f"{text} {unit}" if unit else text


def _float(x: float, d: int) -> str:
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    if x == 0.0:
        return "0"
    mantissa, exponent = f"{x:.{max(d, 1) - 1}e}".split("e")
    e = int(exponent)
    if -3 <= e < 5:  # fixed notation with d significant digits
        text = f"{float(mantissa) * 10.0**e:.{max(0, d - 1 - e)}f}"
        return _strip(text)
    return f"{_strip(mantissa)}e{e}"


def _strip(text: str) -> str:
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def fmt_list(values: Any, kind: str = "default", *, digits: int | None = None, sep: str = ", ") -> str:
    """Several values, each by :func:`fmt`, joined by ``sep``."""
    return sep.join(fmt(v, kind, digits=digits) for v in values)


def fmt_percent(fraction: float | None, *, digits: int = 0) -> str:
    """A fraction in [0, 1] as a percentage (``0.95`` -> ``95 %``), with ``digits`` decimals."""
    if fraction is None:
        return _EM
    return f"{100.0 * float(fraction):.{digits}f} %"
