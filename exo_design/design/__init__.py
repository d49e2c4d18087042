"""The design side of the paper: gains, Lyapunov matrices, sigma, T(eps), eps* and the certificate.

``certify(design)`` is the entry point (:mod:`exo_design.design.certificate`).
"""

from .certificate import Certificate, certify, certify_many, verify
from .spec import Design, load_design, shipped_designs

__all__ = ["Certificate", "Design", "certify", "certify_many", "load_design", "shipped_designs", "verify"]
