"""The wearer a scenario straps on, as the device's setup enters him (issue 41): what the controller's model carries,
and the checks that refuse, before any run, an arm that cannot hold him or his ranges of motion."""

from __future__ import annotations

from typing import Any

from ..errors import ConfigError

__all__ = ["entered_wearer", "controller_wearer", "check_wearer_joints"]


def entered_wearer(patient: Any) -> Any:
    """The wearer the device's setup enters for its controller: the patient's body mass, stature and sex with the
    table's means (de Leva 1996), not the plant's own segment values (``[patient] segments``, a drawn spread)."""
    import dataclasses

    return dataclasses.replace(patient, given=()) if patient.given else patient


def controller_wearer(patient: Any, form: str, arm: Any, source: str) -> None:
    """Refuse a wearer entered for a controller whose arm has no mapping for him (``[[wearer]]`` rows)."""
    from ..model.chain import chain_of, load_arm
    from ..patient import segment_parts

    path, tip, locked = arm if (form == "links" and arm is not None) else (None, None, ())
    try:
        segment_parts(chain_of(load_arm(path, tip=tip, locked=locked)), entered_wearer(patient))
    except ConfigError as exc:
        raise ConfigError(f"the wearer is entered for the controller, whose arm cannot hold him ({exc.detail}); set "
                          "controller.fitted = false to run the controller without him", file=source,
                          key="controller.fitted") from None  # fmt: skip


def check_wearer_joints(table: Any, source: str, key: str) -> None:
    """Refuse, before any run, an arm whose ``[[wearer_joint]]`` rows are missing or name motions the ranges'
    table does not have (the wearer's ranges of motion are checked on every run that straps him on)."""
    from ..model.chain import chain_of
    from ..patient.ranges import wearer_ranges

    try:
        wearer_ranges(table)
    except ConfigError as exc:
        chain = chain_of(table)
        where = f"{exc.key}: " if exc.key else ""
        raise ConfigError(f"the arm's link table {chain.source} cannot hold the wearer's ranges of motion ({where}"
                          f"{exc.detail})", file=source, key=key) from None  # fmt: skip
