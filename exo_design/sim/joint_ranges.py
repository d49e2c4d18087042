"""What no device can do: a reference that leaves the arm's joint ranges (issue 41, item 6).

An exoskeleton's stops are its joint ranges (the links table's ``range_deg``: for the shipped arm the wearer's AAOS
ranges of motion, the PUMA 560's limits where the table gives none). A scenario whose reference leaves them, or the
wearer's ranges of motion when it straps on a ``[patient]``, asks for a motion the device cannot make: it is refused
when the scenario is read, before any run (exit 2), naming the joint, the first time and the margin. The key
``[limits] joint_ranges = "stress"`` (``--set limits.joint_ranges='"stress"'``) runs it anyway as a stress case, and
the run's verdict says so. An initial state outside the ranges (the paper's experiment starts at (0, 4, 5.5, 5.5, 5)
rad) is a line in the verdict, not a refusal: the reference is what the device is asked to follow.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ConfigError
from ..fmt import fmt

__all__ = ["JOINT_RANGE_POLICIES", "device_ranges", "reference_ranges", "check_reference_ranges",
           "joint_range_metric", "joint_range_lines"]  # fmt: skip

#: ``[limits] joint_ranges``: refuse a reference that leaves the ranges (the default), or run it as a stress case.
JOINT_RANGE_POLICIES = ("refuse", "stress")
#: Samples per second of the reference's check (its peaks are those of smooth segments or sinusoids).
_RATE = 1000.0


def device_ranges(scenario: Any) -> tuple[list[tuple[float, float]], str]:
    """The joint ranges (rad) the scenario's plant is held to, and where they come from: the arm's own (the
    shipped AKB table for the explicit forms, the scenario's arm for ``links``), within the wearer's ranges of
    motion when a patient is strapped on."""
    from ..model.chain import chain_of, load_arm

    path, tip, locked = (scenario.plant_arm if (scenario.plant_form == "links" and scenario.plant_arm)
                         else (None, None, ()))  # fmt: skip
    arm = load_arm(path, tip=tip, locked=locked)
    chain = chain_of(arm)
    ranges = [(float(chain.bodies[i].range[0]), float(chain.bodies[i].range[1])) for i in chain.moving]
    source = f"the arm's joint ranges ({chain.name})"
    if scenario.patient is not None and chain.wearer_joints:
        from ..patient.ranges import wearer_ranges

        wr, wsource = wearer_ranges(arm)
        ranges = [(max(a, c), min(b, d)) for (a, b), (c, d) in zip(ranges, wr, strict=True)]
        source = f"{source} within {wsource}"
    return ranges, source


def reference_ranges(scenario: Any) -> dict[str, Any]:
    """Whether the reference (with a measured start, from the initial pose) stays inside :func:`device_ranges`
    over the horizon, sampled at 1 kHz: :func:`exo_design.patient.ranges.range_check`'s fields (per joint the
    margin, rad, negative when it leaves, and the first time), plus ``source`` and the ``ranges`` themselves."""
    from ..patient.ranges import range_check
    from .reference import reference_values
    from .start import resolve_start

    sc = resolve_start(scenario)
    t = np.linspace(0.0, sc.horizon, max(2, int(sc.horizon * _RATE) + 1))
    q_d, _, _ = reference_values(sc.reference, t)
    ranges, source = device_ranges(sc)
    return {**range_check(q_d, t, ranges), "source": source, "ranges": ranges}


def check_reference_ranges(scenario: Any) -> None:
    """Refuse (ConfigError, key ``reference``) a reference that leaves the ranges, unless the scenario's
    ``[limits] joint_ranges`` is "stress"."""
    if scenario.joint_ranges == "stress":
        return
    res = reference_ranges(scenario)
    if res["inside"]:
        return
    e = res["joints"][res["joint"] - 1]
    ends = ", ".join("-inf" if x is None else fmt(x, digits=4) for x in e["range"])
    raise ConfigError(f"the reference leaves joint {res['joint']}'s range [{ends}] rad ({res['source']}) at "
                      f"t = {fmt(e['left_at'], digits=4)} s, by {fmt(-res['margin'], digits=3)} rad: no device can "
                      "follow it (set limits.joint_ranges = \"stress\" to run it as a stress case)",
                      file=scenario.source, key="reference")  # fmt: skip


def joint_range_metric(scenario: Any) -> dict[str, Any]:
    """The run's verdict on the ranges: the reference's margin (and whether it ran as a stress case), and whether
    the initial state lies inside (per joint its margin, rad)."""
    ref = reference_ranges(scenario)
    q0 = np.asarray(scenario.q0, dtype=float)
    margins = [float(min(q - a, b - q)) for q, (a, b) in zip(q0, ref["ranges"], strict=True)]
    j0 = int(np.argmin(margins))
    return {"reference_inside": bool(ref["inside"]), "reference_margin": float(ref["margin"]),
            "reference_joint": int(ref["joint"]), "left_at": ref["joints"][ref["joint"] - 1]["left_at"],
            "stress": scenario.joint_ranges == "stress" and not ref["inside"], "initial_inside": bool(margins[j0] >= 0),
            "initial_margin": margins[j0], "initial_joint": j0 + 1, "source": ref["source"]}  # fmt: skip


def joint_range_lines(metric: dict[str, Any]) -> list[str]:
    """The verdict's lines on the ranges (the simulate command prints them)."""
    head = f"{'joint ranges (the device)':34s} "
    if metric["reference_inside"]:
        lines = [head + f"the reference stays inside (closest: joint {metric['reference_joint']}, "
                        f"{fmt(metric['reference_margin'], digits=3)} rad)"]  # fmt: skip
    else:
        lines = [head + f"STRESS CASE: the reference leaves joint {metric['reference_joint']}'s range by "
                        f"{fmt(-metric['reference_margin'], digits=3)} rad (first at "
                        f"{fmt(metric['left_at'], digits=4)} s); no device makes this motion"]  # fmt: skip
    if not metric["initial_inside"]:
        lines.append(head + f"the initial state lies outside joint {metric['initial_joint']}'s range by "
                            f"{fmt(-metric['initial_margin'], digits=3)} rad")  # fmt: skip
    return lines
