"""The control laws, one module each behind one small interface (:mod:`exo_design.control.base`).

The simulation (:mod:`exo_design.sim`), the campaigns and the C export run any law through that interface; adding
a law is adding its module here and its entry in :data:`LAWS`. The paper's law (:mod:`exo_design.control.paper`)
is the default; the baselines that exoskeletons run today share :mod:`exo_design.control.baseline` and take their
joint rates from :mod:`exo_design.control.velocity`:

* ``pd-gravity``: PD with gravity compensation (:mod:`exo_design.control.pd_gravity`);
* ``computed-torque``: computed torque with PD (:mod:`exo_design.control.computed_torque`);
* ``sliding-mode``: sliding mode with a boundary layer (:mod:`exo_design.control.sliding_mode`);
* ``slotine-li``: Slotine and Li's adaptive law (:mod:`exo_design.control.slotine_li`).
"""

from __future__ import annotations

from .base import Continuous, Controller, Device, Law
from .computed_torque import ComputedTorque
from .paper import PaperLaw, Supervisor
from .pd_gravity import PDGravity
from .sliding_mode import SlidingMode
from .slotine_li import SlotineLi
from .velocity import Velocity

__all__ = ["Continuous", "Controller", "Device", "Law", "PaperLaw", "Supervisor", "Velocity", "PDGravity",
           "ComputedTorque", "SlidingMode", "SlotineLi", "LAWS"]

#: The laws by name (the paper's is built from a design's certificate; the others from their parameters).
LAWS: dict[str, type] = {"paper": PaperLaw, "pd-gravity": PDGravity, "computed-torque": ComputedTorque,
                         "sliding-mode": SlidingMode, "slotine-li": SlotineLi}  # fmt: skip
