"""Refusing parameter sets for which the model is not a mechanism: M(q) must be positive definite.

A constant typed with the wrong sign (I2 = -100) makes M(q) indefinite, and the simulation then
"blows up" after 20 s of integration instead of naming the mistake. :func:`check_inertia`
evaluates M on a grid of the torus of the joints M depends on (and at any extra states given),
and refuses the set with a :class:`~exo_design.errors.ConfigError` that names the constant at fault
(the changed constant whose nominal value restores positive definiteness at the failing state)
and that state. It is a refusal check on a grid, not a proof; the audit proves what can be proved.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from ..errors import ConfigError

__all__ = ["check_inertia", "check_finite", "GRID_POINTS"]

GRID_POINTS = 7  # per joint angle, over [-pi, pi): 7^4 = 2401 states for the 5-joint arm (q1 does not enter M)
_RTOL = 1e-12  # the smallest eigenvalue must exceed this times the largest


def _grid(n: int) -> np.ndarray:
    axes = [np.array([0.0])] + [np.linspace(-np.pi, np.pi, GRID_POINTS, endpoint=False) + 0.1] * (n - 1)
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=-1)


def _smallest(model: Any, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(all="ignore"):
        M = np.asarray(model.inertia(q), dtype=float)
        finite = np.isfinite(M).all(axis=(-1, -2))
        ev = np.full((q.shape[0], M.shape[-1]), np.nan)
        if finite.any():
            ev[finite] = np.linalg.eigvalsh(M[finite])
    return ev[:, 0], ev[:, -1]


def check_inertia(model: Any, *, file: str | None, key: str | None, extra: Iterable[Any] = ()) -> None:
    """Refuse a model whose M(q) is not positive definite (or not finite) on the check grid.

    Parameters
    ----------
    model : Model
        A built model (any form) with its constants bound.
    file, key : str, optional
        Where the constants came from (a parameter file, a scenario's ``plant`` table), for the
        message.
    extra : iterable of array_like
        More joint-angle vectors (rad) to check, such as a scenario's initial state.

    Raises
    ------
    ConfigError
        Naming the file, the key, the constant at fault when one can be singled out, the state
        and the smallest eigenvalue (kg m^2).
    """
    n = model.n_joints
    q = _grid(n)
    more = [np.asarray(x, dtype=float).reshape(n) for x in extra]
    if more:
        q = np.concatenate([q, np.stack(more)])
    lo, hi = _smallest(model, q)
    bad = ~(np.isfinite(lo) & np.isfinite(hi)) | (lo <= _RTOL * np.abs(hi))
    if not bad.any():
        return
    k = int(np.argmax(bad))
    qk = q[k]
    where = "[" + ", ".join(f"{x:.3g}" for x in qk) + "]"
    culprit = _culprit(model, qk)
    if not np.isfinite(lo[k]):
        what = f"M(q) is not finite at q = {where} rad"
    else:
        what = f"M(q) is not positive definite at q = {where} rad (smallest eigenvalue {lo[k]:.4g} kg m^2)"
    raise ConfigError(f"{what}{culprit}: not a mechanism, refused", file=file, key=key)


def _culprit(model: Any, q: np.ndarray) -> str:
    """', caused by I2 = -100 (nominal 1.43)' when reverting one changed constant mends M at q."""
    params = model.params
    if not params.names:
        return ""
    try:
        from ..parameters import load_parameters

        ref = load_parameters(which="printed" if params.which == "printed" else "corrected")
    except ConfigError:
        return ""
    if ref.names != params.names:
        return ""
    changed = [nm for nm in params.names if params[nm] != ref[nm]]
    fixes = []
    for nm in changed:
        trial = model.with_params(params.replace(**{nm: ref[nm]}))
        lo, hi = _smallest(trial, q[None, :])
        if np.isfinite(lo[0]) and lo[0] > _RTOL * abs(hi[0]):
            fixes.append(nm)
    named = fixes or changed
    if not named:
        return ""
    text = ", ".join(f"{nm} = {params[nm]:g} (shipped {ref[nm]:g})" for nm in named[:4])
    lead = "caused by" if fixes else "with the changed constants"
    return f", {lead} {text}"


def check_finite(values: dict[str, Any], *, what: str, file: str | None = None, key: str | None = None) -> None:
    """Refuse (exit 2, like the input that caused it) values of which one holds a non-finite number.

    Raises
    ------
    ConfigError
        Naming ``file``, ``key`` and the first quantity that is not finite.
    """
    for name, v in values.items():
        if not np.isfinite(np.asarray(v, dtype=float)).all():
            raise ConfigError(f"{what}: {name} is not finite (the inputs overflow float64): refused", file=file,
                              key=key)  # fmt: skip
