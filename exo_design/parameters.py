"""The model's explicit constants (Kang & Wang 2013, Tables 1 and 2) as immutable parameter sets.

The shipped file ``exo_design/data/constants.toml`` holds, for each constant, the value the
paper prints, the corrected value (Armstrong, Khatib & Burdick 1986), the tolerance, the AKB name
and a note; its header gives the provenance. Inertial constants are in kg m^2, gravity constants
in N m.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from .config import check_keys, get_number, get_string, read_data_toml, read_toml
from .errors import ConfigError

__all__ = ["Constant", "ParameterSet", "load_parameters", "CONSTANTS_FILE", "WHICH", "MAX_CONSTANT"]

CONSTANTS_FILE = "constants.toml"
MAX_CONSTANT = 1e6  # |value| and tolerance of a constant, kg m^2 or N m: beyond it M(q) overflows nothing useful
WHICH = ("corrected", "printed")

_CONSTANT_REQUIRED = frozenset({"value", "tolerance"})
_CONSTANT_OPTIONAL = frozenset({"printed", "printed_tolerance", "printed_also", "unit", "akb", "note"})


@dataclass(frozen=True)
class Constant:
    """One explicit constant with its provenance.

    Attributes
    ----------
    name : str
        The paper's name (``I1`` ... ``I26``, ``Im3``, ``g1`` ... ``g5``).
    value, tolerance : float
        Corrected value and its tolerance (kg m^2 or N m).
    printed, printed_tolerance : float or None
        What the paper prints, or None where it prints nothing.
    unit, akb, note : str
        Unit, Armstrong-Khatib-Burdick name, and what was corrected.
    printed_duplicates : tuple of float
        Other values Table 1 prints under the same name (stray duplicates).
    """

    name: str
    value: float
    tolerance: float
    printed: float | None
    printed_tolerance: float | None
    unit: str
    akb: str
    note: str
    printed_duplicates: tuple[float, ...] = ()


@dataclass(frozen=True)
class ParameterSet:
    """An immutable set of model constants with tolerances.

    Build one with :func:`load_parameters`; derive others with :meth:`sample` and
    :meth:`replace`. The order of :attr:`names` is the canonical order of the shipped file and is
    the order of :meth:`vector`, which is what the compiled model functions take.

    Attributes
    ----------
    names : tuple of str
        Constant names in canonical order.
    values, tolerances : tuple of float
        Nominal values and tolerances (half-widths), in the order of ``names``; SI units.
    which : str
        ``"corrected"`` or ``"printed"``.
    source : str
        The file the set was read from (and how it was derived, after ``sample``/``replace``).
    notes : tuple of str
        Remarks on how the set was formed (for example constants the paper does not print).
    """

    names: tuple[str, ...]
    values: tuple[float, ...]
    tolerances: tuple[float, ...]
    which: str
    source: str
    notes: tuple[str, ...] = ()
    info: Mapping[str, Constant] = field(default_factory=dict, compare=False, repr=False)

    @cached_property
    def nominal(self) -> Mapping[str, float]:
        """Read-only mapping name -> nominal value (kg m^2 or N m)."""
        return MappingProxyType(dict(zip(self.names, self.values, strict=True)))

    @cached_property
    def tolerance(self) -> Mapping[str, float]:
        """Read-only mapping name -> tolerance (half-width of the interval, same unit)."""
        return MappingProxyType(dict(zip(self.names, self.tolerances, strict=True)))

    @classmethod
    def empty(cls, source: str) -> ParameterSet:
        """A set with no constants, for a model whose numbers are built in (the "links" form)."""
        return cls(names=(), values=(), tolerances=(), which="none", source=source)

    def __getitem__(self, name: str) -> float:
        try:
            return self.nominal[name]
        except KeyError:
            raise ConfigError(_unknown(name, self.names), key=name) from None

    def __len__(self) -> int:
        return len(self.names)

    def vector(self) -> np.ndarray:
        """Nominal values as a new float64 array in the order of :attr:`names`."""
        return np.array(self.values, dtype=float)

    def sample(self, rng: np.random.Generator | int) -> ParameterSet:
        """Draw every constant independently and uniformly within +-tolerance of its nominal.

        Parameters
        ----------
        rng : numpy.random.Generator or int
            The generator, or a seed for ``numpy.random.default_rng``.

        Returns
        -------
        ParameterSet
            A new set with the drawn values and the same tolerances.
        """
        gen = np.random.default_rng(rng) if not isinstance(rng, np.random.Generator) else rng
        nom = np.asarray(self.values)
        tol = np.asarray(self.tolerances)
        drawn = gen.uniform(nom - tol, nom + tol)
        return ParameterSet(
            names=self.names,
            values=tuple(float(v) for v in drawn),
            tolerances=self.tolerances,
            which=self.which,
            source=f"{self.source} (sampled within tolerance)",
            notes=self.notes,
            info=self.info,
        )

    def replace(self, **values: float) -> ParameterSet:
        """Return a copy with some nominal values replaced (tolerances unchanged).

        Raises
        ------
        ConfigError
            For an unknown name, or a value that is not a finite number.
        """
        new = dict(zip(self.names, self.values, strict=True))
        for name, value in values.items():
            if name not in new:
                raise ConfigError(_unknown(name, self.names), key=name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise ConfigError(f"expected a number, found {value!r}", key=name)
            if not math.isfinite(float(value)):
                raise ConfigError(f"expected a finite number, found {value!r}", key=name)
            if abs(float(value)) > MAX_CONSTANT:
                raise ConfigError(f"expected |value| <= {MAX_CONSTANT:g}, found {value!r}", key=name)
            new[name] = float(value)
        changed = ", ".join(sorted(values))
        return ParameterSet(
            names=self.names,
            values=tuple(new[n] for n in self.names),
            tolerances=self.tolerances,
            which=self.which,
            source=f"{self.source} (replaced: {changed})" if values else self.source,
            notes=self.notes,
            info=self.info,
        )


def _unknown(name: str, names: tuple[str, ...]) -> str:
    return f"unknown constant {name!r} (expected one of: {', '.join(names)})"


@lru_cache(maxsize=1)
def _canonical_names() -> tuple[str, ...]:
    doc, _ = read_data_toml(CONSTANTS_FILE)
    return tuple(doc["constants"])


def load_parameters(
    path: str | Path | None = None, which: Literal["corrected", "printed"] = "corrected"
) -> ParameterSet:
    """Load a parameter set: the shipped constants, or a user file of the same layout.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        A TOML file with one ``[constants.NAME]`` table per constant (``value`` and ``tolerance``
        required; ``printed``, ``printed_tolerance``, ``unit``, ``akb``, ``note`` optional).
        Default: the shipped ``exo_design/data/constants.toml``.
    which : {"corrected", "printed"}
        ``"corrected"``: the corrected values (MODEL_NOTES section 2). ``"printed"``: Tables 1
        and 2 as printed; a constant the paper does not print (Im3, I25, I26) keeps its
        corrected value, and :attr:`ParameterSet.notes` says so.

    Returns
    -------
    ParameterSet

    Raises
    ------
    ConfigError
        Naming the file and the key, for a missing, unknown, non-numeric or non-finite entry, a
        negative tolerance, malformed TOML, or an unknown ``which``.
    """
    if which not in WHICH:
        raise ConfigError(f"unknown parameter set {which!r} (expected one of: {', '.join(WHICH)})", key="which")
    if path is None:  # the shipped set is read once per process (a ParameterSet is immutable)
        if which not in _SHIPPED:
            _SHIPPED[which] = _load(None, which)
        return _SHIPPED[which]
    return _load(path, which)


_SHIPPED: dict[str, ParameterSet] = {}


def _load(path: str | Path | None, which: str) -> ParameterSet:
    if path is None:
        doc, source = read_data_toml(CONSTANTS_FILE)
    else:
        source = str(path)
        doc = read_toml(path, what="parameter TOML file")
    names = _canonical_names()
    check_keys(doc, file=source, where="", required={"constants"}, optional={"schema", "provenance"})
    table = doc["constants"]
    check_keys(table, file=source, where="constants", required=set(names))
    consts: dict[str, Constant] = {}
    for name in names:
        consts[name] = _read_constant(table[name], name, source)
    notes: list[str] = []
    if which == "corrected":
        values = tuple(consts[n].value for n in names)
        tols = tuple(consts[n].tolerance for n in names)
    else:
        vals, tl = [], []
        for n in names:
            c = consts[n]
            if c.printed is None:
                vals.append(c.value)
                tl.append(c.tolerance)
                notes.append(f"{n} is not printed in the paper; its corrected value {c.value:g} is used")
            else:
                vals.append(c.printed)
                tl.append(c.printed_tolerance if c.printed_tolerance is not None else c.tolerance)
        values, tols = tuple(vals), tuple(tl)
    return ParameterSet(
        names=names,
        values=values,
        tolerances=tols,
        which=which,
        source=source,
        notes=tuple(notes),
        info=MappingProxyType(consts),
    )


def _read_constant(entry: Any, name: str, source: str) -> Constant:
    where = f"constants.{name}"
    check_keys(entry, file=source, where=where, required=_CONSTANT_REQUIRED, optional=_CONSTANT_OPTIONAL)
    value = get_number(entry, "value", file=source, where=where)
    tol = get_number(entry, "tolerance", file=source, where=where)
    for key, v in (("value", value), ("tolerance", tol)):
        if abs(v) > MAX_CONSTANT:
            raise ConfigError(f"expected |{key}| <= {MAX_CONSTANT:g}, found {v!r}", file=source, key=f"{where}.{key}")
    if tol < 0:
        raise ConfigError(f"expected a tolerance >= 0, found {tol!r}", file=source, key=f"{where}.tolerance")
    printed = get_number(entry, "printed", file=source, where=where) if "printed" in entry else None
    ptol = None
    if "printed_tolerance" in entry:
        ptol = get_number(entry, "printed_tolerance", file=source, where=where)
        if ptol < 0:
            raise ConfigError(
                f"expected a tolerance >= 0, found {ptol!r}", file=source, key=f"{where}.printed_tolerance"
            )
    dups: tuple[float, ...] = ()
    if "printed_also" in entry:
        raw = entry["printed_also"]
        if not isinstance(raw, list):
            raise ConfigError(f"expected a list of numbers, found {raw!r}", file=source, key=f"{where}.printed_also")
        dups = tuple(get_number({"v": v}, "v", file=source, where=f"{where}.printed_also") for v in raw)
    return Constant(
        name=name,
        value=value,
        tolerance=tol,
        printed=printed,
        printed_tolerance=ptol,
        unit=get_string(entry, "unit", file=source, where=where),
        akb=get_string(entry, "akb", file=source, where=where),
        note=get_string(entry, "note", file=source, where=where),
        printed_duplicates=dups,
    )
