"""The closed-loop simulation of sections 3.3 and 4: scenarios, the loop, the hybrid integration.

``simulate(*, design, scenario)`` is the entry point (:mod:`exo_design.sim.hybrid`).
"""

from .hybrid import simulate
from .results import SimulationResult, load_result
from .scenario import Scenario, load_scenario, shipped_scenarios

__all__ = ["Scenario", "SimulationResult", "load_result", "load_scenario", "shipped_scenarios", "simulate"]
