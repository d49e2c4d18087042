"""Generated serial chains of any length, for the scaling benchmark and the tests of the recursive dynamics.

:func:`example_chain` builds an n-joint arm with what published descriptions have: turned joint frames, offsets,
axes that are not the frame's z, full inertia tensors with their centres of mass off the joint, rotor inertias,
and a prismatic joint in every fifth place. The numbers come from a seeded generator, so a chain is the same on
every machine; :func:`~exo_design.model.urdf.urdf_text` writes it as URDF for Pinocchio.
"""

from __future__ import annotations

import math

import numpy as np

from .chain import Body, Chain, exact, rpy_matrix

__all__ = ["example_chain", "scaling_rows", "slope"]


def example_chain(n: int, seed: int = 0) -> Chain:
    """An n-joint serial arm (1 <= n <= 64) of generated but fixed constants (SI units).

    Joint i turns about a unit axis near one of z, y, x in turn (joint 5, 10, ... slides along it, within
    +-0.1 m), after a frame turned by up to 0.5 rad and offset by some 0.1-0.3 m; link masses fall from 4 kg
    towards the tip, inertias are positive definite with products of inertia, rotor inertias reflect a 50:1 gear.
    """
    if not 1 <= n <= 64:
        raise ValueError(f"expected 1 <= n <= 64 joints, found {n}")
    rng = np.random.default_rng(seed)
    bodies = []
    base_axes = (np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    for i in range(n):
        axis = base_axes[i % 3] + rng.uniform(-0.15, 0.15, 3)
        axis /= np.linalg.norm(axis)
        rpy = tuple(float(x) for x in rng.uniform(-0.5, 0.5, 3))
        origin = (rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), rng.uniform(0.1, 0.3))
        mass = 4.0 * 0.8**i * rng.uniform(0.8, 1.2)
        com = rng.uniform(-0.05, 0.05, 3) + np.array([0.0, 0.0, 0.08])
        A = rng.uniform(-1.0, 1.0, (3, 3))
        Ic = mass * 1e-3 * (A @ A.T + 2.0 * np.eye(3))
        prismatic = i % 5 == 4
        bodies.append(Body(
            name=f"link{i + 1}", joint_name=f"joint{i + 1}", joint="prismatic" if prismatic else "revolute",
            rotation=rpy_matrix(rpy), origin=tuple(exact(float(x)) for x in origin),  # type: ignore[arg-type]
            axis=tuple(exact(float(x)) for x in axis),  # type: ignore[arg-type]
            mass=exact(float(mass)), com=tuple(exact(float(x)) for x in com),  # type: ignore[arg-type]
            inertia=tuple(exact(float(x)) for x in (Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[1, 2], Ic[0, 2])),
            motor_inertia=exact(1e-5), gear_ratio=exact(50.0),
            range=(-0.1, 0.1) if prismatic else (-math.pi, math.pi),
        ))  # fmt: skip
    return Chain(bodies=tuple(bodies), gravity=(exact(0.0), exact(0.0), exact(-9.81)), name=f"chain-{n}",
                 source=f"exo_design.model.examples.example_chain({n}, seed={seed})", base="base")  # fmt: skip


def scaling_rows(ns: tuple[int, ...] = (2, 3, 5, 7, 10, 14), *, batch: int = 2000, repeat: int = 5,
                 seed: int = 0) -> list[dict[str, float]]:  # fmt: skip
    """What the recursive dynamics cost on :func:`example_chain` of each n: casadi's operation counts (exact and
    machine-independent) of ABA (``fdyn``), RNEA and M, and the per-call time of ``fdyn`` and ``rnea`` in casadi's
    virtual machine (s, the median of ``repeat`` batches of ``batch`` calls through ``Function.map``)."""
    import time

    from .recursive import recursive_functions

    rng = np.random.default_rng(seed)
    rows = []
    for n in ns:
        _, F = recursive_functions(example_chain(n, seed))
        q, qd, x = (rng.uniform(-1.0, 1.0, (n, batch)) for _ in range(3))
        times = {}
        for name, args in (("fdyn", (q, qd, x)), ("rnea", (q, qd, x))):
            mapped = F[name].map(batch)
            samples = []
            for _ in range(repeat):
                t0 = time.perf_counter()
                mapped(*args, np.zeros((0, batch)))
                samples.append((time.perf_counter() - t0) / batch)
            times[name] = float(np.median(samples))
        rows.append({"n": n, "ops_aba": F["fdyn"].n_instructions(), "ops_rnea": F["rnea"].n_instructions(),
                     "ops_inertia": F["inertia"].n_instructions(), "time_aba": times["fdyn"],
                     "time_rnea": times["rnea"]})  # fmt: skip
    return rows


def slope(rows: list[dict[str, float]], key: str) -> float:
    """The least-squares slope of log(key) against log(n): the exponent of the cost's growth in n."""
    x = np.log([r["n"] for r in rows])
    y = np.log([r[key] for r in rows])
    return float(np.polyfit(x, y, 1)[0])
