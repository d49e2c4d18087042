"""exo_design: design, certify and review the adaptive output-feedback controller of a 5-DOF
upper-limb rehabilitation exoskeleton (Kang & Wang, ISA Transactions 52 (2013) 844-852).

Data flows one way, and so do the imports (tests/test_layers.py)::

    base (version, errors, fmt, config, io, parameters) -> model (-> audit) -> control (the laws:
    the paper's and the baselines) -> design (gains, Lyapunov, certificate) -> sim (closed loop,
    simulation) -> campaign, requirements, tune -> report (summary, comparison, explorer, figures,
    PDF);   the CLI and the notebooks sit on top and own no logic.

The public API in five lines::

    import exo_design as ex
    params = ex.load_parameters()                # Tables 1-2, corrected (or which="printed")
    model = ex.build_model("full", params)       # "full", "paper", "printed" or "links"
    q, qd, tau = [0.5, 0.4, -0.9, 0.6, -0.7], [0.3, -0.2, 0.5, 0.1, -0.4], [0.0] * 5
    qdd = model.fdyn(q, qd, tau)                 # one state, or a batch of shape (..., 5)

Heavy dependencies (sympy, casadi) are imported on first use of the model, not by
``import exo_design``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .errors import (
    ConfigError,
    ExoDesignError,
    ModelError,
    NotHurwitzError,
    SimulationError,
    TranslationError,
    UnknownFormError,
)
from .version import __version__

__all__ = [
    "__version__",
    "ExoDesignError",
    "ConfigError",
    "UnknownFormError",
    "NotHurwitzError",
    "ModelError",
    "TranslationError",
    "SimulationError",
    "ParameterSet",
    "load_parameters",
    "Model",
    "build_model",
    "FORMS",
    "Design",
    "load_design",
    "Certificate",
    "certify",
    "certify_cached",
    "certify_many",
    "verify",
    "Scenario",
    "load_scenario",
    "simulate",
    "SimulationResult",
    "load_result",
]

_LAZY = {
    "ParameterSet": ("exo_design.parameters", "ParameterSet"),
    "load_parameters": ("exo_design.parameters", "load_parameters"),
    "Model": ("exo_design.model.core", "Model"),
    "build_model": ("exo_design.model.core", "build_model"),
    "FORMS": ("exo_design.model.core", "FORMS"),
    "Design": ("exo_design.design.spec", "Design"),
    "load_design": ("exo_design.design.spec", "load_design"),
    "Certificate": ("exo_design.design.certificate", "Certificate"),
    "certify": ("exo_design.design.certificate", "certify"),
    "certify_cached": ("exo_design.design.certificate", "certify_cached"),
    "certify_many": ("exo_design.design.certificate", "certify_many"),
    "verify": ("exo_design.design.certificate", "verify"),
    "Scenario": ("exo_design.sim.scenario", "Scenario"),
    "load_scenario": ("exo_design.sim.scenario", "load_scenario"),
    "simulate": ("exo_design.sim.hybrid", "simulate"),
    "SimulationResult": ("exo_design.sim.results", "SimulationResult"),
    "load_result": ("exo_design.sim.results", "load_result"),
}

if TYPE_CHECKING:
    from .design.certificate import Certificate, certify, certify_cached, certify_many, verify
    from .design.spec import Design, load_design
    from .model.core import FORMS, Model, build_model
    from .parameters import ParameterSet, load_parameters
    from .sim.hybrid import simulate
    from .sim.results import SimulationResult, load_result
    from .sim.scenario import Scenario, load_scenario


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'exo_design' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
