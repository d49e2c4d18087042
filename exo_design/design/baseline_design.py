"""A design of a baseline law (:mod:`exo_design.control`): ``[law]`` in place of the paper's gains.

    [about]          name, rationale
    [law]            name = "sliding-mode", its parameters, [law.velocity] (:mod:`exo_design.control.schema`)
    [uncertainty]    c, v, rho_min, rho_max: the plant set's premises, as for the paper's law
    [implementation] sample_rate, delay, observer (the velocity observer's discretisation)
    [arm], [premises], [patient]: as for the paper's law

The paper's sections ([gains], [lyapunov], [switching], [check], [controller]) belong to the paper's law and are
refused, naming the section.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..config import check_keys
from ..errors import ConfigError

__all__ = ["parse_baseline_design", "baseline_dict", "PAPER_ONLY"]

#: The sections of the paper's law, refused in a baseline law's design.
PAPER_ONLY = ("gains", "lyapunov", "switching", "check", "controller")


def parse_baseline_design(doc: Mapping[str, Any], *, source: str, sha256: str = "", input_text: str = "",
                          overrides: tuple[str, ...] = ()) -> Any:  # fmt: skip
    """The :class:`~exo_design.design.spec.Design` of a baseline law's document; exit 2 naming the field."""
    from ..control.schema import parse_law
    from .sections import _implementation, _joints, _uncertainty
    from .spec import SECTIONS, Design, _shared_fields

    for section in PAPER_ONLY:
        if section in doc:
            raise ConfigError(f"belongs to the paper's law: a design of law {doc['law'].get('name')!r} states its "
                              "gains in [law]", file=source, key=section)  # fmt: skip
    check_keys(doc, file=source, where="", required={"law", "uncertainty"},
               optional={"about", "implementation", "arm", "premises", "patient"})  # fmt: skip
    for section in ("about", "uncertainty", "implementation", "arm", "patient"):
        if section in doc:
            req, opt = SECTIONS[section]
            check_keys(doc[section], file=source, where=section, required=req, optional=opt)
    c, v, rho_min, rho_max = _uncertainty(doc["uncertainty"], source)
    rate, delay, observer = _implementation(doc.get("implementation", {}), source)
    joints, arm = _joints(doc.get("arm", {}), source)
    law = parse_law(doc["law"], file=source, n=joints)
    return Design(
        **_shared_fields(doc, source, joints, (rho_min, rho_max)),
        controller_poles=None, k=None, observer_poles=None, l=None, c=c, v=v, rho_min=rho_min, rho_max=rho_max,
        d=None, d_bounds=None, eps0=None, a=None, mu=None, eps=None, sample_rate=rate, delay=delay,
        observer=observer, joints=joints, arm=arm, law=law, source=source, sha256=sha256, input_text=input_text,
        overrides=tuple(overrides),
    )  # fmt: skip


def baseline_dict(design: Any) -> dict[str, Any]:
    """A baseline law's design in the layout of its file (:meth:`~exo_design.design.spec.Design.to_dict`)."""
    from ..control.schema import law_table

    out: dict[str, Any] = {
        "about": {"name": design.name, "rationale": design.rationale},
        "law": law_table(design.law),
        "uncertainty": {"c": design.c, "v": design.v, "rho_min": design.rho_min, "rho_max": design.rho_max},
    }
    design._implementation_dict(out)
    return design._shared_dict(out)
