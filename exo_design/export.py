"""``exo-design export``: the controller as C code for the device, from the simulations' expressions.

:func:`export_controller` generates, with casadi's ``CodeGenerator``, one C99 source and header
from :meth:`~exo_design.control.base.Law.step_function`, the very Function the sampled-data
simulations run: the discretised observer (eq. (3)), the law u = K(eps) x_hat, computed torque
on the nominal model (``paper`` for the exoskeleton; for an arm named in the design's ``[arm]``,
its recursive dynamics on the nominal chain, :mod:`exo_design.model.recursive`), and the switching
supervisor (the paper's, with the dead zone 2 M varsigma eps of the certificate). Its single entry point::

    int exo_step(const double q[EXO_NJ], const double q_d[EXO_NJ], const double qd_d[EXO_NJ],
                 const double qdd_d[EXO_NJ], const double state[EXO_NS], double tau[EXO_NJ],
                 double state_next[EXO_NS]);

takes the measured angles and the reference, and returns the torque to apply and the next
controller state; it uses no dynamic memory (its work arrays are on the stack, their sizes fixed
at generation) and ``casadi_real`` is ``double``. The casadi helpers the generator emits besides
it (sparsity, names) are kept as generated; the only edit to the generated text is a ``(void)``
use of the parameters that casadi's calling convention leaves unused, so that the file compiles
with ``-std=c99 -Wall -Wextra -Werror``. ``DIR/README.md`` shows how to call it;
``DIR/exo_controller.json`` records the design, its certificate's hash, the rate and the state's
layout. Files are written completely or not at all (atomic writes).
"""

from __future__ import annotations

import json
import re
import tempfile
from pathlib import Path
from typing import Any

from .design.spec import Design
from .version import __version__

__all__ = ["export_controller", "PREFIX"]

PREFIX = "exo_controller"


def _design_spec(design: Design, cert: Any, sample_rate: float | None, *, u_max: float | None = None,
                 saturate_estimates: bool = False) -> Any:  # fmt: skip
    """The exported controller: the design's certificate, [implementation] and [controller] (dead zone, floor of
    eps, tracking bound and rate, saturation; the command-line bounds replace the design's saturation), else the
    paper's supervisor."""
    from .control import Controller, Device, PaperLaw, Supervisor
    from .control.paper import Levels
    from .design.sampled import DEFAULT_DELAY, DEFAULT_SAMPLE_RATE
    from .errors import ConfigError
    from .sim.saturation import region_table

    levels = None
    if saturate_estimates or u_max is not None:
        table = region_table(cert, design) if saturate_estimates else []
        if saturate_estimates and not table:
            raise ConfigError("no LMI evidence (or v = 0): the certified region that bounds the estimates is empty",
                              key="--saturate-estimates")  # fmt: skip
        u = None if u_max is None else (float(u_max),) * design.joints
        levels = Levels(u=u, x1=None, x2=None, by_eps=tuple(table))
    elif design.saturation is not None:  # the design's own anti-peaking ([controller] saturation)
        u_given, auto = design.saturation
        table = region_table(cert, design) if auto else []
        levels = Levels(u=None if u_given is None else tuple(float(x) for x in u_given), x1=None, x2=None,
                        by_eps=tuple(table))  # fmt: skip
    # The paper's estimation supervisor, dead zone from the certificate, unless the design's [controller] says
    # otherwise (its dead zone, its floor of eps, the tracking supervisor's bound and rate).
    tracking = design.track_bound is not None
    sup = Supervisor(kind="tracking" if tracking else "estimation", adaptation=True, eps=None,
                     dead_zone=design.dead_zone, bound=design.track_bound, mu_track=design.mu_track or 1.0,
                     eps_min=design.eps_min or 0.0)  # fmt: skip
    device = Device(sample_rate=sample_rate if sample_rate is not None else design.sample_rate or DEFAULT_SAMPLE_RATE,
                    delay=design.delay if design.delay is not None else DEFAULT_DELAY, torque_limits=None,
                    observer=design.observer if design.observer is not None else "exact")  # fmt: skip
    return Controller(law=PaperLaw.from_certificate(cert, supervisor=sup, saturation=levels), device=device)


def _supervisor_text(sup: Any) -> str:
    dz = "2 M varsigma eps" if sup.dead_zone is None else f"{sup.dead_zone:g} rad"
    text = f"{sup.kind} ({'the paper' if sup.kind == 'estimation' else 'beyond the paper'}), dead zone {dz}"
    if sup.kind == "tracking":
        text += f", bound on ||x1|| {sup.bound:g} rad at rate {sup.mu_track:g}"
    if sup.eps_min > 0:
        text += f", eps never switched below {sup.eps_min:g}"
    return text


def _start_text(design: Design) -> str:
    if design.observer_start != "measured":
        return ""
    return ("\n\nThe design starts its observer at the first measurement: set x1_hat(0) = q_d(0) - q(0) and "
            "x2_hat(0) = qd_d(0)\n(the arm at rest) in the state before the first call.")


def generate(f: Any, n: int = 5) -> tuple[str, str]:
    """The C source and header of casadi Function ``f`` (named ``exo_controller_step``), with the
    ``exo_step`` wrapper appended; see the module docstring."""
    import casadi as ca

    opts = {"with_header": True, "casadi_real": "double", "casadi_int": "long long int", "verbose": False}
    cg = ca.CodeGenerator(PREFIX, opts)
    cg.add(f)
    with tempfile.TemporaryDirectory() as tmp:
        cg.generate(tmp + "/")
        src = (Path(tmp) / f"{PREFIX}.c").read_text()
        hdr = (Path(tmp) / f"{PREFIX}.h").read_text()
    # casadi's calling convention passes iw, w and mem to every function; some do not use them.
    src = re.sub(r"(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                 r"casadi_real\* w, int mem\) \{)", r"\1\n  (void)iw; (void)w; (void)mem;", src)  # fmt: skip
    src = re.sub(r"(CASADI_SYMBOL_EXPORT void \w+_release\(int mem\) \{)", r"\1\n  (void)mem;", src)
    ns = int(f.size1_in(4))
    sz_arg, sz_res, sz_iw, sz_w = f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()
    src += f"""
/* ---- exo_design: the single step function ---------------------------------------------------- */
int exo_step(const double q[EXO_NJ], const double q_d[EXO_NJ], const double qd_d[EXO_NJ],
             const double qdd_d[EXO_NJ], const double state[EXO_NS], double tau[EXO_NJ],
             double state_next[EXO_NS]) {{
  const casadi_real* arg[{max(sz_arg, 5)}];
  casadi_real* res[{max(sz_res, 4)}];
  casadi_int iw[{max(sz_iw, 1)}];
  casadi_real w[{max(sz_w, 1)}];
  casadi_real u[EXO_NJ], eps;
  arg[0] = q; arg[1] = q_d; arg[2] = qd_d; arg[3] = qdd_d; arg[4] = state;
  res[0] = tau; res[1] = state_next; res[2] = u; res[3] = &eps;
  return {PREFIX}_step(arg, res, iw, w, 0);
}}
"""
    decl = (f"/* exo_design: one sample of the controller (see README.md); EXO_NJ joints, EXO_NS the state's "
            "length. */\n"
            f"#define EXO_NJ {n}\n#define EXO_NS {ns}\n"
            "int exo_step(const double q[EXO_NJ], const double q_d[EXO_NJ], const double qd_d[EXO_NJ],\n"
            "             const double qdd_d[EXO_NJ], const double state[EXO_NS], double tau[EXO_NJ],\n"
            "             double state_next[EXO_NS]);\n")
    end = '#ifdef __cplusplus\n} /* extern "C" */'
    hdr = hdr.replace(end, decl + "\n" + end, 1) if end in hdr else hdr + "\n" + decl
    if f'#include "{PREFIX}.h"' not in src:
        src = f'#include "{PREFIX}.h"\n' + src
    return src, hdr


def export_controller(design: Design, out_dir: str | Path, *, sample_rate: float | None = None,
                      u_max: float | None = None, saturate_estimates: bool = False) -> list[Path]:  # fmt: skip
    """Write ``exo_controller.c``, ``exo_controller.h``, ``README.md`` and ``exo_controller.json`` to ``out_dir``.

    Parameters
    ----------
    design : Design
    out_dir : path
    sample_rate : float, optional
        Hz; default the design's ``[implementation] sample_rate``, else 1 kHz.
    u_max, saturate_estimates : float, bool
        Anti-peaking (:mod:`exo_design.sim.saturation`): the bound on u (rad/s^2, every joint), and
        the estimates held in the certified region at the current eps ("auto").

    Returns
    -------
    list of Path
        The files written.
    """
    from .io import atomic_write_text, check_output_dir
    from .model.core import build_model

    n = design.joints
    if design.arm is not None and design.arm[0] is not None:
        from .model.chain import load_arm

        path, tip, locked = design.arm
        arm = load_arm(path, tip=tip, locked=locked)
        model, model_name = build_model("links", links=arm, engine="recursive"), f"{arm.name} (recursive dynamics)"
    elif n == 5:
        model, model_name = build_model("paper"), "paper"
    else:
        from .errors import ConfigError

        raise ConfigError(f"the C export needs the controller's model of the arm: this design is for {n} joints "
                          "but names no arm (expected [arm] links = a URDF or link table)", file=design.source,
                          key="arm.links")  # fmt: skip
    if design.law is not None and (u_max is not None or saturate_estimates):
        from .errors import ConfigError

        raise ConfigError(f"anti-peaking bounds the paper's law's high-gain estimates; law {design.law.name!r} has "
                          "none", key="--u-max" if u_max is not None else "--saturate-estimates")  # fmt: skip
    out = check_output_dir(out_dir, field="--out")
    files = (_baseline_files(design, model, model_name, sample_rate) if design.law is not None
             else _paper_files(design, model, model_name, sample_rate, u_max, saturate_estimates))  # fmt: skip
    written = []
    for name, text in files:
        atomic_write_text(out / name, text)
        written.append(out / name)
    return written


def _paper_files(design: Design, model: Any, model_name: str, sample_rate: float | None, u_max: float | None,
                 saturate_estimates: bool) -> list[tuple[str, str]]:  # fmt: skip
    """The paper's law's files: its certificate's gains and switching law."""
    from .design.certificate import certify_cached

    n = design.joints
    cert = certify_cached(design)
    spec = _design_spec(design, cert, sample_rate, u_max=u_max, saturate_estimates=saturate_estimates)
    f = spec.step_function(model)
    law, dev = spec.law, spec.device
    src, hdr = generate(f, n)
    ns = int(f.size1_in(4))
    T0 = 1.0 / (law.sigma * design.eps0)
    meta = {
        "exo_design_version": __version__, "design": design.to_dict(), "design_sha256": design.canonical_sha256(),
        "certificate_verdict": cert.verdict, "sample_rate": dev.sample_rate, "delay": dev.delay,
        "observer": dev.observer, "state_length": ns,
        "joints": n,
        "state_layout": [f"x1_hat ({n})", f"x2_hat ({n})", "theta", "T"] + [f"u[k-{dev.delay - i}] ({n})"
                                                                             for i in range(dev.delay)],
        "initial_state": [0.0] * (2 * n) + [T0, T0] + [0.0] * (n * dev.delay),
        "supervisor": _supervisor_text(law.supervisor), "nominal_model": model_name,
        "observer_start": design.observer_start or "zero",
        "saturation": None if law.saturation is None else {
            "u": law.saturation.u, "estimates_by_eps": [list(x) for x in law.saturation.by_eps]},
    }  # fmt: skip
    readme = f"""# exo_design controller, generated C

Generated by exo_design {__version__} from the design `{design.name}` ({design.source}) with casadi's
CodeGenerator: the sampled controller of `exo_design.sim.sampled` at {dev.sample_rate:g} Hz, delay
{dev.delay} sample(s), observer discretisation "{dev.observer}", computed torque on the nominal
model `{model_name}`, the switching supervisor: {_supervisor_text(law.supervisor)}. Certificate verdict of the
design: {cert.verdict}.{_start_text(design)}

One function, no dynamic memory, `double` throughout (C99):

```c
#include "exo_controller.h"

double state[EXO_NS] = {{0}};          /* x1_hat, x2_hat ({n} each), theta, T, then the commands in flight */
state[{2 * n}] = state[{2 * n + 1}] = {T0!r};   /* theta(0) = T(0) = 1 / (sigma eps0) */

/* every 1 / {dev.sample_rate:g} s: */
double tau[EXO_NJ], next[EXO_NS];
exo_step(q_measured, q_d, qd_d, qdd_d, state, tau, next);   /* rad, rad, rad/s, rad/s^2 -> N m */
/* apply tau; then */
memcpy(state, next, sizeof state);
```

`exo_step` returns 0 on success. The observer assumes the torque it computed {dev.delay} sample(s)
ago is the one applied now (the device's computation delay). Build: `cc -std=c99 -O2 -c exo_controller.c`.
`exo_controller.json` holds the design, the state layout and the initial state.
"""
    return [(f"{PREFIX}.c", src), (f"{PREFIX}.h", hdr), ("README.md", readme),
            (f"{PREFIX}.json", json.dumps(meta, indent=2) + "\n")]  # fmt: skip


def _baseline_files(design: Design, model: Any, model_name: str,
                    sample_rate: float | None) -> list[tuple[str, str]]:  # fmt: skip
    """A baseline law's files (:mod:`exo_design.control`): its step at the design's rate and delay, no certificate."""
    import numpy as np

    from .control import Device
    from .design.sampled import DEFAULT_DELAY, DEFAULT_SAMPLE_RATE

    n, law = design.joints, design.law
    dev = Device(sample_rate=sample_rate if sample_rate is not None else design.sample_rate or DEFAULT_SAMPLE_RATE,
                 delay=design.delay if design.delay is not None else DEFAULT_DELAY, torque_limits=None,
                 observer=design.observer if design.observer is not None else "exact")  # fmt: skip
    f = law.step_function(model, dev)
    src, hdr = generate(f, n)
    ns = int(f.size1_in(4))
    vel = law.velocity
    own = ns - 2 * n - 2 - law.velocity.device_size(n)
    layout = [f"x1_hat ({n})", f"x2_hat ({n})", "theta", "T"]
    layout += ([f"q[k-1] ({n})", f"v[k-1] ({n})"] if vel.source == "filter" else [f"observer x_hat ({2 * n})"])
    layout += [f"{law.name} parameters ({own})"] if own else []
    from .control.schema import law_table

    meta = {
        "exo_design_version": __version__, "design": design.to_dict(), "design_sha256": design.canonical_sha256(),
        "certificate_verdict": f"none: law {law.name!r} has no certificate", "law": law_table(law),
        "sample_rate": dev.sample_rate, "delay": dev.delay, "observer": dev.observer, "state_length": ns, "joints": n,
        "state_layout": layout, "initial_state": law.device_initial(model, np.zeros(n), np.zeros(2 * n), 1.0).tolist(),
        "nominal_model": model_name,
    }  # fmt: skip
    start = ("Set q[k-1] to the first measured angles before the first call (the filtered derivative starts at "
             "rest)." if vel.source == "filter" else "The observer starts at x_hat = 0.")  # fmt: skip
    readme = f"""# exo_design controller, generated C

Generated by exo_design {__version__} from the design `{design.name}` ({design.source}) with casadi's
CodeGenerator: the law `{law.name}` (exo_design.control) at {dev.sample_rate:g} Hz, its joint rates from the
{vel.source} (exo_design.control.velocity), on the nominal model `{model_name}`. No certificate: the
certificates prove the paper's law only.

One function, no dynamic memory, `double` throughout (C99):

```c
#include "exo_controller.h"

double state[EXO_NS];   /* exo_controller.json: "state_layout" and "initial_state" */
/* every 1 / {dev.sample_rate:g} s: */
double tau[EXO_NJ], next[EXO_NS];
exo_step(q_measured, q_d, qd_d, qdd_d, state, tau, next);   /* rad, rad, rad/s, rad/s^2 -> N m */
/* apply tau; then */
memcpy(state, next, sizeof state);
```

{start} `exo_step` returns 0 on success. Build: `cc -std=c99 -O2 -c exo_controller.c`.
"""
    return [(f"{PREFIX}.c", src), (f"{PREFIX}.h", hdr), ("README.md", readme),
            (f"{PREFIX}.json", json.dumps(meta, indent=2) + "\n")]  # fmt: skip
