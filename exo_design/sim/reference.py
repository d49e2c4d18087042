"""Reference trajectories q_d(t) with analytic derivatives, as casadi expressions of time."""

from __future__ import annotations

from typing import Any

import numpy as np

from .scenario_format import Reference

__all__ = ["reference_expressions", "reference_values"]


def _quintic(u: Any, lib: Any) -> tuple[Any, Any, Any]:
    """Minimum-jerk blend s(u) = 10u^3 - 15u^4 + 6u^5 on u in [0, 1], and its first two derivatives."""
    u = lib.fmin(lib.fmax(u, 0.0), 1.0) if lib is not np else np.clip(u, 0.0, 1.0)
    s = u**3 * (10 - 15 * u + 6 * u**2)
    ds = 30 * u**2 * (1 - u) ** 2
    dds = 60 * u * (1 - u) * (1 - 2 * u)
    return s, ds, dds


def _evaluate(ref: Reference, t: Any, lib: Any, offset: Any = None) -> tuple[list[Any], list[Any], list[Any]]:
    """q_d, its rate and acceleration per joint, with ``lib`` casadi (symbolic t) or numpy.

    A minimum-jerk reference started at the measured pose (``start = "measured"``) begins its first segment at the
    pose the device read at t = 0, first waypoint + d, d = ``offset`` (a casadi vector, the loop's run-time input)
    or the reference's resolved ``start_offset``: q_d gains d (1 - s(u)) on the first segment, so the offset
    blends out by the first segment's minimum-jerk profile and the rest of the reference is unchanged.
    """
    if ref.kind == "sinusoid":
        q, qd, qdd = [], [], []
        for a, w, ph, off in zip(ref.amplitude, ref.frequency, ref.phase, ref.offset, strict=True):
            arg = w * t + ph
            q.append(off + a * lib.sin(arg))
            qd.append(a * w * lib.cos(arg))
            qdd.append(-a * w * w * lib.sin(arg))
        return q, qd, qdd
    if ref.kind == "hold":
        zero = 0.0 * t
        return [v + zero for v in ref.q], [zero] * len(ref.q), [zero] * len(ref.q)
    # minimum jerk between waypoints: every segment contributes its blend (zero outside it)
    times, wps = ref.times, ref.waypoints
    n = len(wps[0])
    q = [wps[0][j] + 0.0 * t for j in range(n)]
    qd = [0.0 * t for _ in range(n)]
    qdd = [0.0 * t for _ in range(n)]
    for k in range(len(times) - 1):
        T = times[k + 1] - times[k]
        s, ds, dds = _quintic((t - times[k]) / T, lib)
        inside = (t >= times[k]) * (t <= times[k + 1]) if lib is np else lib.logic_and(t >= times[k], t <= times[k + 1])
        for j in range(n):
            delta = wps[k + 1][j] - wps[k][j]
            q[j] = q[j] + delta * s
            qd[j] = qd[j] + delta * ds / T * inside
            qdd[j] = qdd[j] + delta * dds / T**2 * inside
    if ref.start == "measured":
        d = offset if offset is not None else (ref.start_offset or (0.0,) * n)
        T = times[1] - times[0]
        s, ds, dds = _quintic((t - times[0]) / T, lib)
        inside = (t >= times[0]) * (t <= times[1]) if lib is np else lib.logic_and(t >= times[0], t <= times[1])
        for j in range(n):
            q[j] = q[j] + d[j] * (1 - s)
            qd[j] = qd[j] - d[j] * ds / T * inside
            qdd[j] = qdd[j] - d[j] * dds / T**2 * inside
    return q, qd, qdd


def reference_expressions(ref: Reference, t: Any, offset: Any = None) -> tuple[Any, Any, Any]:
    """casadi column vectors (q_d, qd_d, qdd_d) of a symbolic time ``t`` (rad, rad/s, rad/s^2).

    ``offset``: for a reference started at the measured pose, the start's offset as a casadi vector (rad), so that
    one expression serves every start; default the reference's resolved ``start_offset``.
    """
    import casadi as ca

    q, qd, qdd = _evaluate(ref, t, ca, offset)
    return ca.vertcat(*q), ca.vertcat(*qd), ca.vertcat(*qdd)


def reference_values(ref: Reference, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The same, numerically, at times ``t`` (shape (k,)): arrays of shape (k, n), with the resolved start."""
    t = np.asarray(t, dtype=float)
    q, qd, qdd = _evaluate(ref, t, np)
    return (np.stack([np.broadcast_to(x, t.shape) for x in q], axis=-1),
            np.stack([np.broadcast_to(x, t.shape) for x in qd], axis=-1),
            np.stack([np.broadcast_to(x, t.shape) for x in qdd], axis=-1))  # fmt: skip
