"""The law a scenario runs and the device it runs on, from the scenario and the design's certificate."""

from __future__ import annotations

from typing import Any

from ..control.base import Device
from ..control.paper import PaperLaw
from .saturation import saturation_levels

__all__ = ["scenario_law", "scenario_device"]


def scenario_law(scenario: Any, cert: Any) -> PaperLaw:
    """The paper's law with the certificate's gains, the scenario's supervisor and its anti-peaking levels."""
    return PaperLaw.from_certificate(cert, supervisor=scenario.supervisor, saturation=saturation_levels(scenario, cert))


def scenario_device(scenario: Any) -> Device:
    """The scenario's ``[implementation]`` (1 kHz, no delay, the exact discretisation without one) and drives."""
    impl = scenario.implementation
    return Device(sample_rate=impl.sample_rate if impl else 1000.0, delay=impl.delay if impl else 0,
                  torque_limits=scenario.torque_limits, observer=impl.observer if impl else "exact")  # fmt: skip
