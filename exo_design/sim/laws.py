"""The law a scenario runs and the device it runs on, from the scenario and the design's certificate."""

from __future__ import annotations

from typing import Any

from ..control.base import Device
from ..control.paper import PaperLaw
from .saturation import saturation_levels

__all__ = ["scenario_law", "scenario_device", "certificate_fields", "certificate_key", "NO_CERTIFICATE"]

#: A run's ``certified_by`` when its law has no certificate (a baseline law's design).
NO_CERTIFICATE = "none"


def scenario_law(scenario: Any, cert: Any) -> PaperLaw:
    """The paper's law with the certificate's gains, the scenario's supervisor and its anti-peaking levels."""
    return PaperLaw.from_certificate(cert, supervisor=scenario.supervisor, saturation=saturation_levels(scenario, cert))


def scenario_device(scenario: Any) -> Device:
    """The scenario's ``[implementation]`` (1 kHz, no delay, the exact discretisation without one) and drives."""
    impl = scenario.implementation
    return Device(sample_rate=impl.sample_rate if impl else 1000.0, delay=impl.delay if impl else 0,
                  torque_limits=scenario.torque_limits, observer=impl.observer if impl else "exact")  # fmt: skip


def certificate_fields(cert: Any) -> dict[str, Any]:
    """The result's fields that come from the design's certificate; for a baseline law's design (no certificate
    of the paper's kind, ``cert`` None) no certified eps, no LMI evidence, no premises."""
    if cert is None:
        return {"eps_star": 0.0, "eps_star_lmi": 0.0, "lmi_eps": (), "certified_by": NO_CERTIFICATE,
                "eps_min_sampled": 0.0,
                "premises": None}  # fmt: skip
    return {"eps_star": cert.eps_star, "eps_star_lmi": cert.eps_star_lmi,
            "lmi_eps": tuple(e["eps"] for e in cert["lmi"]["evidence"]), "certified_by": str(cert["certified_by"]),
            "eps_min_sampled": float(cert["sampled"]["eps_min"] or 0.0), "premises": dict(cert["premises"])}


def certificate_key(cert: Any) -> tuple[Any, ...]:
    """What of a certificate enters a loop's expression (the paper's gains and switching law)."""
    return () if cert is None else (repr(cert["gains"]), cert["sigma"], repr(cert["switching"]))
