"""The control laws, one module each behind one small interface (:mod:`exo_design.control.base`).

The simulation (:mod:`exo_design.sim`), the campaigns and the C export run any law through that interface; adding
a law is adding its module here. The paper's law (:mod:`exo_design.control.paper`) is the default.
"""

from __future__ import annotations

from .base import Controller, Device, Law
from .paper import PaperLaw, Supervisor

__all__ = ["Controller", "Device", "Law", "PaperLaw", "Supervisor"]
