"""Where a reference starts: the pose the device reads at t = 0 (``[reference] start = "measured"``, issue 41).

A device does not jump to a reference that starts away from the arm: it starts the reference where the arm is.
The first segment's minimum-jerk blend then begins at the reading, so a donning offset moves the start, not the
tracking error (:mod:`exo_design.sim.reference` adds the offset's blend; the loops take it as a run-time input).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["measured_pose", "resolve_start", "start_offset"]


def measured_pose(scenario: Any) -> np.ndarray:
    """The joint angles the device reads at t = 0 (rad): q0 in the continuous loop; on the device
    (``[implementation]``) the first sample's reading, quantise(q0 + n_0), with the same seeded noise draw as the
    sampled loop's (:func:`exo_design.sim.sampled.simulate_sampled`)."""
    q0 = np.asarray(scenario.q0, dtype=float)
    impl = scenario.implementation
    if impl is None:
        return q0
    qm = q0 + (np.random.default_rng(impl.seed).normal(0.0, impl.noise, size=q0.size) if impl.noise > 0 else 0.0)
    if impl.resolution > 0:
        qm = impl.resolution * np.floor(qm / impl.resolution + 0.5)
    return qm


def resolve_start(scenario: Any) -> Any:
    """The scenario with a measured start resolved (``[reference] start = "measured"``): the first segment begins
    at the pose the device reads at t = 0 (:func:`measured_pose`), recorded as the reference's ``start_offset``
    from its first waypoint. Idempotent; a fixed start is returned as is."""
    import dataclasses

    ref = scenario.reference
    if ref.start != "measured":
        return scenario
    offset = tuple(float(v) for v in measured_pose(scenario) - np.asarray(ref.waypoints[0], dtype=float))
    return dataclasses.replace(scenario, reference=dataclasses.replace(ref, start_offset=offset))


def start_offset(scenario: Any) -> np.ndarray:
    """The resolved offset of a reference started at the measured pose (rad per joint; zeros for a fixed start):
    the compiled loops' run-time input."""
    return np.asarray(scenario.reference.start_offset or (0.0,) * scenario.n, dtype=float)
