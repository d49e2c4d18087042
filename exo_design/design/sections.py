"""The design file's fields, read and checked: poles and gains, numbers within their documented ranges
(:data:`LIMITS`), [uncertainty], [implementation], [arm] and the saturation levels. :mod:`exo_design.design.spec`
assembles a :class:`~exo_design.design.spec.Design` from them, whatever its law."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config import check_keys, check_range, describe, get_number, get_string, number_list
from ..errors import ConfigError

# (low, high): the documented ranges of the design's numbers (docs/guide/command-line.md, "Limits"; the schema).
LIMITS: dict[str, tuple[float, float]] = {
    "pole": (1e-6, 1e6),  # |p|, 1/s at eps = 1
    "gain": (1e-12, 1e12),  # |k1|, |k2|, |l1|, |l2|
    "uncertainty.c": (0.0, 1e6),
    "uncertainty.v": (0.0, 1e6),
    "uncertainty.rho_min": (1e-6, 1e3),
    "uncertainty.rho_max": (1e-6, 1e3),
    "lyapunov.d": (1e-9, 1e9),
    "switching.eps0": (1e-6, 1e3),
    "switching.a": (1.01, 1e6),  # thresholds grow by at least 1 % a switch
    "switching.mu": (1e-9, 1e9),
    "check.eps": (1e-9, 1e3),
    "implementation.sample_rate": (1.0, 1e7),  # Hz
    "implementation.delay": (0, 100),  # whole samples
    "controller.dead_zone": (0.0, 1e9),  # rad
    "controller.eps_min": (1e-9, 1e3),
    "controller.track_bound": (0.0, 1e9),  # rad
    "controller.mu_track": (0.0, 1e9),
}

#: The most joints a design may be for (the model's limit, :data:`exo_design.model.urdf.MAX_BODIES`).
MAX_JOINTS = 64
#: The observer discretisations of ``[implementation] observer`` (:mod:`exo_design.design.sampled`).
OBSERVERS: tuple[str, ...] = ("exact", "euler")


def _poles(value: Any, *, file: str, key: str) -> tuple[complex, complex]:
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(f"expected two poles, found {value!r}", file=file, key=key)
    out = []
    for i, p in enumerate(value):
        if isinstance(p, list):
            if len(p) != 2:
                raise ConfigError(f"pole {i + 1}: expected a number or [re, im], found {p!r}", file=file, key=key)
            re_, im_ = (_finite(x, file=file, key=key, what=f"pole {i + 1}") for x in p)
            out.append(complex(re_, im_))
        else:
            out.append(complex(_finite(p, file=file, key=key, what=f"pole {i + 1}"), 0.0))
    for i, z in enumerate(out):
        _limit(abs(z), "pole", file=file, key=key, what=f"pole {i + 1}", magnitude=True)
    z1, z2 = out
    if (z1.imag != 0 or z2.imag != 0) and not (z1.real == z2.real and z1.imag == -z2.imag):
        raise ConfigError(f"complex poles must be a conjugate pair, found {z1} and {z2}", file=file, key=key)
    return z1, z2


def _finite(x: Any, *, file: str, key: str, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(float(x)):
        raise ConfigError(f"{what}: expected a finite number, found {x!r}", file=file, key=key)
    return float(x)


def _limit(v: float, name: str, *, file: str, key: str, what: str = "", magnitude: bool = False) -> float:
    """Refuse ``v`` outside LIMITS[name] (of |v| with ``magnitude``), naming the field and the range."""
    lo, hi = LIMITS[name]
    return check_range(v, lo, hi, file=file, key=key, what=what, magnitude=magnitude)


def _pair(table: Mapping[str, Any], keys: tuple[str, str], poles_key: str, *, file: str) -> tuple[Any, Any]:
    has_poles = poles_key in table
    has_coef = any(k in table for k in keys)
    if has_poles and has_coef:
        raise ConfigError(f"give {poles_key} or {keys[0]}, {keys[1]}, not both", file=file, key=f"gains.{poles_key}")
    if has_poles:
        return _poles(table[poles_key], file=file, key=f"gains.{poles_key}"), None
    if not has_coef:
        raise ConfigError(f"missing: give {poles_key} or {keys[0]}, {keys[1]}", file=file, key=f"gains.{poles_key}")
    vals = tuple(get_number(table, k, file=file, where="gains") for k in keys)
    for k, v in zip(keys, vals, strict=True):
        _limit(v, "gain", file=file, key=f"gains.{k}", magnitude=True)
    return None, vals


def _positive(table: Mapping[str, Any], key: str, where: str, file: str, *, strict: bool = True) -> float:
    v = get_number(table, key, file=file, where=where)
    if (strict and v <= 0) or (not strict and v < 0):
        raise ConfigError(f"expected a number {'> 0' if strict else '>= 0'}, found {v!r}", file=file,
                          key=f"{where}.{key}")  # fmt: skip
    name = f"{where}.{key}"
    return _limit(v, name, file=file, key=name) if name in LIMITS else v


def _uncertainty(u: Mapping[str, Any], source: str) -> tuple[float, float, float, float]:
    """``[uncertainty]``: c, v, rho_min, rho_max."""
    c = _positive(u, "c", "uncertainty", source, strict=False)
    v = _positive(u, "v", "uncertainty", source, strict=False)
    rho_min = _positive(u, "rho_min", "uncertainty", source)
    rho_max = _positive(u, "rho_max", "uncertainty", source)
    if rho_max < rho_min:
        raise ConfigError(f"expected rho_max >= rho_min = {rho_min!r}, found {rho_max!r}", file=source,
                          key="uncertainty.rho_max")  # fmt: skip
    return c, v, rho_min, rho_max


def _implementation(impl: Mapping[str, Any], source: str) -> tuple[float | None, int | None, str | None]:
    """``[implementation]``: the sample rate (Hz), the delay (samples) and the discretisation, each None if absent."""
    rate = _positive(impl, "sample_rate", "implementation", source) if "sample_rate" in impl else None
    delay = None
    if "delay" in impl:
        delay = impl["delay"]
        if isinstance(delay, bool) or not isinstance(delay, int):
            raise ConfigError(f"expected a whole number of samples, found {describe(delay)}", file=source,
                              key="implementation.delay")  # fmt: skip
        _limit(delay, "implementation.delay", file=source, key="implementation.delay")
    observer = None
    if "observer" in impl:
        observer = get_string(impl, "observer", file=source, where="implementation")
        if observer not in OBSERVERS:
            raise ConfigError(f"expected one of {', '.join(repr(o) for o in OBSERVERS)}, found {observer!r}",
                              file=source, key="implementation.observer")  # fmt: skip
    return rate, delay, observer


def _joints(arm: Mapping[str, Any], source: str) -> tuple[int, tuple[str | None, str | None, tuple[str, ...]] | None]:
    """``[arm]``: the number of joints n the design is for (it enters sigma and T(eps) of Lemma 1), and the arm
    (path, tip, locked) when ``links`` names one (the C export builds the controller's model from it).

    ``links`` names the arm (a URDF or link table, relative to the design file, or a shipped name:
    ``akb``, ``second_arm``) and n is its count of moving joints; ``joints`` gives n directly (and
    must agree with ``links`` when both are given). Default: the paper's 5.
    """
    from ..model.chain import arm_path, load_arm

    n = None
    where = None
    if "links" in arm:
        text = get_string(arm, "links", file=source, where="arm")
        base = Path(source).parent if Path(source).is_file() else None
        locked = arm.get("locked", [])
        if not isinstance(locked, list) or not all(isinstance(x, str) for x in locked):
            raise ConfigError(f"expected a list of joint names, found {locked!r}", file=source, key="arm.locked")
        tip = get_string(arm, "tip", file=source, where="arm", default="") or None
        try:
            where = (arm_path(text, base=base), tip, tuple(locked))
            n = load_arm(where[0], tip=tip, locked=where[2]).n_joints
        except ConfigError as exc:
            raise ConfigError(f"names an arm that cannot be used: {exc}", file=source, key="arm.links") from None
    elif "tip" in arm or "locked" in arm:
        raise ConfigError("tip and locked are for the arm named by links", file=source, key="arm.links")
    if "joints" in arm:
        j = arm["joints"]
        if isinstance(j, bool) or not isinstance(j, int) or not 1 <= j <= MAX_JOINTS:
            raise ConfigError(f"expected a whole number in [1, {MAX_JOINTS}], found {describe(j)}", file=source,
                              key="arm.joints")  # fmt: skip
        if n is not None and j != n:
            raise ConfigError(f"the arm named by links has {n} moving joints, not {j}", file=source, key="arm.joints")
        n = j
    return (5 if n is None else n), where


#: The largest magnitude of a saturation level on u (rad/s^2) a design or scenario may give.
SATURATION_MAX = 1e9


def _levels(v: Any, *, file: str, key: str, n: int = 5) -> tuple[float, ...]:
    """A number or a list of ``n`` finite numbers of magnitude <= SATURATION_MAX."""
    out = number_list(v, n, file=file, key=key)
    big = [x for x in out if abs(x) > SATURATION_MAX]
    if big:
        raise ConfigError(f"expected magnitudes <= {SATURATION_MAX:g}, found {big[0]!r}", file=file, key=key)
    return out


def parse_saturation(raw: Any, source: str, key: str = "controller.saturation",
                     n: int = 5) -> tuple[tuple[float, ...] | None, bool]:  # fmt: skip
    """``[controller] saturation``: levels on u (a number or n, rad/s^2; n the joints), "auto" (the estimates,
    from the certified region), or a table {u = .., estimates = "auto"} for both; as (u levels or None, auto)."""
    if isinstance(raw, str):
        if raw != "auto":
            raise ConfigError(f'expected "auto", levels on u in rad/s^2 (a number or 5) or a table {{u = .., '
                              f'estimates = "auto"}}, found {raw!r}', file=source, key=key)  # fmt: skip
        return None, True
    table = raw if isinstance(raw, Mapping) else {"u": raw}
    check_keys(table, file=source, where=key, optional={"u", "estimates"})
    auto = False
    if "estimates" in table:
        if table["estimates"] not in ("auto", "none"):
            raise ConfigError(f'expected "auto" or "none", found {describe(table["estimates"])}', file=source,
                              key=f"{key}.estimates")  # fmt: skip
        auto = table["estimates"] == "auto"
    u = None
    if "u" in table:
        u = _levels(table["u"], file=source, key=f"{key}.u", n=n)
        if any(not x > 0 for x in u):
            raise ConfigError(f"expected levels > 0 (rad/s^2), found {list(u)}", file=source, key=f"{key}.u")
    if u is None and not auto:
        raise ConfigError('expected u levels or estimates = "auto"', file=source, key=key)
    return u, auto
