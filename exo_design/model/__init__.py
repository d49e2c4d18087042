"""The exoskeleton's rigid-body model, eq. (1): symbolic forms, the translator and compiled functions.

``build_model(form, params)`` is the entry point; see :mod:`exo_design.model.core`.
"""

from .core import FORMS, Model, build_model

__all__ = ["FORMS", "Model", "build_model"]
