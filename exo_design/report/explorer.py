"""The interactive design explorer (``notebooks/explore.py``, ``make explore``): sliders in, certificate and run out.

Sliders set the controller's and the observer's poles, the uncertainty rate c, the range of the
actuator effectiveness rho, eps0 and the sample rate of the device; every change certifies the
design (:func:`exo_design.design.certificate.certify`: Lemma 1, the LMI, the linear loop and the
sampled loop) and simulates the paper's experiment for 5 s on the device at that rate (the
sampled-data loop, one sample of delay). The outputs are the certificate's numbers, the eps window
figure and the run's figure (SVG: drawn in a millisecond); each update's wall time is kept in
:attr:`Explorer.timings` (s). The proof runs in a second process while this one simulates
(:meth:`Explorer.compute`), so an update takes about 0.3 s at 1 kHz (``benchmarks/run.py --only
explore``).

A baseline law's design (:mod:`exo_design.control`) gets a slider per parameter of its law's schema (a factor,
0.1 to 10, on the base design's values, every joint scaled together) and the sample rate; each change certifies it
by :func:`~exo_design.design.law_certificate.certify_law` and runs the scenario on the device; the window shows
its claims.

The explorer owns no numbers: :meth:`Explorer.design` is the design the sliders describe, and the
outputs are what the package's certificate and simulation give for it, which the tests check.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from typing import Any

from ..fmt import fmt
from .compare import proof_name, window_text

__all__ = ["Explorer", "ExplorerResult", "SLIDERS", "numbers_html", "svg_eps_window", "svg_run", "window_values",
           "law_sliders", "law_overrides", "claims_html"]

#: name -> (label, low, high, step, kind): the sliders, in their order on screen.
SLIDERS: dict[str, tuple[str, float, float, float, str]] = {
    "controller_pole_1": ("controller pole 1", -12.0, -0.5, 0.1, "linear"),
    "controller_pole_2": ("controller pole 2", -12.0, -0.5, 0.1, "linear"),
    "observer_pole_1": ("observer pole 1", -40.0, -1.0, 0.5, "linear"),
    "observer_pole_2": ("observer pole 2", -40.0, -1.0, 0.5, "linear"),
    "c": ("c (rate of δ)", 0.0, 2.0, 0.05, "linear"),
    "rho": ("ρ range", 0.3, 2.0, 0.05, "range"),
    "eps0": ("ε0", -3.0, 0.0, 0.05, "log"),
    "sample_rate": ("sample rate (Hz)", 2.0, 3.3, 0.05, "log"),  # 100 Hz to 2 kHz: the run costs more above
}


@dataclass(frozen=True)
class ExplorerResult:
    """One update: the design, its certificate (dict), the run (or why it failed) and the wall time (s)."""

    design: Any
    certificate: dict[str, Any] | None
    run: Any
    error: str | None
    seconds: float


class Explorer:
    """Sliders for a design and the live certificate and run.

    Parameters
    ----------
    design : str
        The design the sliders start from (a shipped name or a file).
    scenario : str
        The scenario simulated (its horizon cut to ``horizon`` s, sampled at the slider's rate).
    horizon : float
        Length of the run (s).
    """

    def __init__(self, design: str = "paper", scenario: str = "paper", horizon: float = 5.0) -> None:
        import ipywidgets as w

        from ..design.spec import load_design

        self.base_name = design
        self.base = load_design(design)
        self.scenario_name = scenario
        self.horizon = float(horizon)
        self.timings: list[float] = []
        self.last: ExplorerResult | None = None
        self._worker: Any = None
        b = self.base
        if b.law is not None:  # a baseline law: a factor on each of its parameters, and the sample rate
            sliders = {**law_sliders(b.law), "sample_rate": SLIDERS["sample_rate"]}
            start = {**{k: 1.0 for k in sliders}, "sample_rate": b.sample_rate or 1000.0}
        else:
            sliders = SLIDERS
            cp = b.controller_poles or (-2.0, -3.0)
            op = b.observer_poles or (-6.0, -8.0)
            start = {"controller_pole_1": cp[0].real, "controller_pole_2": cp[1].real,
                     "observer_pole_1": op[0].real, "observer_pole_2": op[1].real, "c": b.c,
                     "rho": (b.rho_min, b.rho_max), "eps0": b.eps0, "sample_rate": b.sample_rate or 1000.0}
        style = {"description_width": "140px"}
        layout = w.Layout(width="460px")
        self.sliders: dict[str, Any] = {}
        for name, (label, lo, hi, step, kind) in sliders.items():
            common = {"description": label, "continuous_update": False, "style": style, "layout": layout}
            if kind == "range":
                s = w.FloatRangeSlider(value=start[name], min=lo, max=hi, step=step, **common)
            elif kind == "log":
                s = w.FloatLogSlider(value=start[name], base=10, min=lo, max=hi, step=step, **common)
            else:
                s = w.FloatSlider(value=start[name], min=lo, max=hi, step=step, **common)
            s.observe(self._changed, names="value")
            self.sliders[name] = s
        self.numbers = w.HTML()
        self.window = w.HTML()
        self.figure = w.HTML()
        self.status = w.HTML()
        self.update()

    # -- the design the sliders describe ---------------------------------------------------------

    def overrides(self) -> list[str]:
        """The sliders as ``--set`` overrides of the base design."""
        v = {k: s.value for k, s in self.sliders.items()}
        if self.base.law is not None:
            return [*law_overrides(self.base.law, v), f"implementation.sample_rate={float(v['sample_rate'])!r}"]
        rho_min, rho_max = v["rho"]
        return [f"gains.controller_poles=[{v['controller_pole_1']!r}, {v['controller_pole_2']!r}]",
                f"gains.observer_poles=[{v['observer_pole_1']!r}, {v['observer_pole_2']!r}]",
                f"uncertainty.c={float(v['c'])!r}", f"uncertainty.rho_min={float(rho_min)!r}",
                f"uncertainty.rho_max={float(rho_max)!r}", f"switching.eps0={float(v['eps0'])!r}",
                f"implementation.sample_rate={float(v['sample_rate'])!r}"]  # fmt: skip

    def design(self) -> Any:
        """The design the sliders describe (the base design with the sliders' values)."""
        from ..design.spec import load_design

        return load_design(self.base_name, self.overrides())

    def scenario(self) -> Any:
        """The scenario simulated: ``horizon`` s, on the device at the slider's sample rate (one sample of delay)."""
        from ..sim import load_scenario

        rate = float(self.sliders["sample_rate"].value)
        return load_scenario(self.scenario_name, [f"horizon={self.horizon!r}", f"implementation.sample_rate={rate!r}",
                                                  "implementation.delay=1"])  # fmt: skip

    # -- one update ------------------------------------------------------------------------------

    def compute(self) -> ExplorerResult:
        """Certify the sliders' design and simulate it (no display).

        The proof (:func:`~exo_design.design.certificate.certify`, its LMI solves the bulk of it) runs
        in a second process (:mod:`._certify_worker`, on the second core) while this one simulates
        with the design's :func:`~exo_design.design.certificate.trajectory_certificate` (a run's
        signals do not depend on the LMI unless its saturation is "auto"); the run then takes the
        proof's certificate fields and metrics
        (:meth:`~exo_design.sim.results.SimulationResult.with_certificate`), so it is the run
        :func:`~exo_design.sim.simulate` gives, in about the time of the longer of the two. Without
        the worker (it failed to start or died) the proof runs in a thread of this process.
        """
        import warnings
        from concurrent.futures import ThreadPoolExecutor

        import numpy as np

        from ..design.certificate import trajectory_certificate
        from ..errors import ExoDesignError, SimulationError
        from ..sim import simulate
        from ..sim.scenario import with_design

        t0 = time.perf_counter()
        try:
            des = self.design()
            scenario = self.scenario()
        except ExoDesignError as exc:
            return ExplorerResult(None, None, None, str(exc), time.perf_counter() - t0)
        if des.law is not None:
            return _law_result(des, scenario, t0)
        from threadpoolctl import threadpool_limits

        auto = with_design(scenario, des).saturation
        overlap = not (auto is not None and auto[1])  # "auto" saturation reads the LMI's evidence
        # One BLAS thread here and one in the worker: the two processes share the two cores.
        with warnings.catch_warnings(), np.errstate(all="ignore"), threadpool_limits(1), \
                ThreadPoolExecutor(1) as pool:  # fmt: skip
            warnings.simplefilter("ignore")
            proof = pool.submit(self._certify, des)
            run, error = None, None
            try:
                quick = trajectory_certificate(des) if overlap else proof.result()
                run = simulate(design=des, scenario=scenario, compile_c=False, certificate=quick)
            except SimulationError as exc:
                error = f"the run blew up at t = {fmt(exc.time, 'time')} s" if exc.time is not None else str(exc)
            except ExoDesignError as exc:
                error = str(exc)
            try:
                cert = proof.result()
            except ExoDesignError as exc:
                return ExplorerResult(des, None, None, f"no certificate: {exc}", time.perf_counter() - t0)
        if run is not None and overlap:
            run = run.with_certificate(cert)
        return ExplorerResult(des, cert.to_dict(), run, error, time.perf_counter() - t0)

    def _certify(self, des: Any) -> Any:
        """The certificate of ``des`` (= ``self.design()``): from the worker process, or computed here."""
        import json
        import subprocess
        import sys

        from ..design.certificate import Certificate, certify
        from ..errors import ConfigError

        if self._worker is None or self._worker.poll() is not None:
            import os

            # One thread for its linear algebra: the worker has one core, this process the other.
            env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
            try:
                self._worker = subprocess.Popen([sys.executable, "-m", "exo_design.report._certify_worker"],
                                                stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                                stderr=subprocess.DEVNULL, text=True, bufsize=1,
                                                env=env)  # fmt: skip
            except OSError:
                return certify(des)
        try:
            self._worker.stdin.write(json.dumps({"design": self.base_name, "overrides": self.overrides()}) + "\n")
            self._worker.stdin.flush()
            answer = json.loads(self._worker.stdout.readline())
        except (OSError, ValueError):  # the worker died: certify here
            self.close()
            return certify(des)
        if "error" in answer:
            raise ConfigError(answer["error"])
        cert = Certificate.from_json(answer["certificate"], source="the explorer's worker")
        if cert["design_sha256"] != des.canonical_sha256():  # not the design asked for: never shown
            return certify(des)
        return cert

    def close(self) -> None:
        """Stop the certifying process (also when the explorer is garbage-collected)."""
        w, self._worker = getattr(self, "_worker", None), None
        if w is not None and w.poll() is None:
            w.stdin.close()
            try:
                w.wait(timeout=5)
            except Exception:
                w.kill()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter exit the worker's pipes may be gone already
            self.close()

    def _changed(self, _change: Any) -> None:
        self.update()

    def update(self) -> ExplorerResult:
        """Recompute and redraw every output; returns the result (its wall time, figures included, in timings)."""
        t0 = time.perf_counter()
        res = self.compute()
        self.numbers.value = numbers_html(res)
        if res.certificate is not None and res.design.law is not None:
            self.window.value = claims_html(res.certificate)
        elif res.certificate is not None:
            self.window.value = svg_eps_window(res.certificate, run=res.run)
        self.figure.value = svg_run(res.run) if res.run is not None else f"<p>{_html(res.error or '')}</p>"
        seconds = time.perf_counter() - t0
        self.timings.append(seconds)
        self.status.value = f"<small>updated in {seconds:.2f} s</small>" + (
            f" <b>{_html(res.error)}</b>" if res.error else "")  # fmt: skip
        self.last = res
        return res

    def widget(self) -> Any:
        """The explorer's layout: the sliders beside the numbers, then the figures."""
        import ipywidgets as w

        left = w.VBox([*self.sliders.values(), self.status])
        return w.VBox([w.HBox([left, self.numbers]), w.HBox([self.window, self.figure])])


def _html(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def law_sliders(law: Any) -> dict[str, tuple[str, float, float, float, str]]:
    """A baseline law's sliders: a factor (0.1 to 10, log) on each parameter of its schema, every joint's value
    scaled together, so that the base design's per-joint tuning is kept."""
    return {f"law.{k}": (f"{k} × ({unit})" if unit else f"{k} ×", -1.0, 1.0, 0.02, "log")
            for k, (unit, _lo, _hi, _pj) in type(law).SCHEMA.items()}  # fmt: skip


def law_overrides(law: Any, values: dict[str, float]) -> list[str]:
    """The factors of :func:`law_sliders` as ``--set`` overrides of the base law's parameters (each kept within
    its schema's upper limit)."""
    out = []
    for k, (_unit, _lo, hi, _pj) in type(law).SCHEMA.items():
        base, f = getattr(law, k), float(values[f"law.{k}"])
        if isinstance(base, tuple):
            out.append(f"law.{k}=[{', '.join(repr(min(float(x) * f, hi)) for x in base)}]")
        else:
            out.append(f"law.{k}={min(float(base) * f, hi)!r}")
    return out


def _law_result(des: Any, scenario: Any, t0: float) -> ExplorerResult:
    """A baseline's update: its law certificate (:func:`~exo_design.design.law_certificate.certify_law`) and its
    run on the device."""
    import warnings

    import numpy as np

    from ..design.law_certificate import certify_law
    from ..errors import ExoDesignError, SimulationError
    from ..sim import simulate

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            cert = certify_law(des).to_dict()
        except ExoDesignError as exc:
            return ExplorerResult(des, None, None, f"no certificate: {exc}", time.perf_counter() - t0)
        run, error = None, None
        try:
            run = simulate(design=des, scenario=scenario, compile_c=False)
        except SimulationError as exc:
            error = f"the run blew up at t = {fmt(exc.time, 'time')} s" if exc.time is not None else str(exc)
        except ExoDesignError as exc:
            error = str(exc)
    return ExplorerResult(des, cert, run, error, time.perf_counter() - t0)


def claims_html(cert: dict[str, Any]) -> str:
    """A law certificate's claims with their reasons (HTML)."""
    rows = "".join(f"<li><b>{_html(k)}</b>: {_html(c['verdict'])}: {_html(c['reason'])}</li>"
                   for k, c in cert["claims"].items())  # fmt: skip
    return f"<div><b>What theory gives law {_html(cert['law'])}</b><ul>{rows}</ul></div>"


def numbers_html(res: ExplorerResult) -> str:
    """The certificate's numbers (and the run's) as an HTML table."""
    if res.certificate is None:
        return f"<p><b>{_html(res.error or 'no design')}</b></p>"
    c = res.certificate
    if "claims" in c:  # a baseline law's certificate: each claim's verdict and bound
        rows = [("law", _html(c["law"]))]
        for k, x in c["claims"].items():
            bound = f", {fmt(x['bound'], 'angle')} {x['unit']}" if x.get("bound") is not None else ""
            rows.append((k.replace("_", " "), _html(x["verdict"]) + bound))
        return _table(rows, res)
    sm = c["sampled"]
    rows = [
        ("verdict", f"{c['verdict']} (decided by {proof_name(c.get('certified_by'))})"),
        ("ε* by Lemma 1", fmt(c["eps_star"], "eps")),
        ("ε* by the LMI", fmt(c["lmi"]["eps_star"], "eps")),
        ("linear loop stable to ε", fmt(c["linear_check"]["eps_max_stable"], "eps")),
        ("sampled ε_min", f"{fmt(sm['eps_min'], 'eps')} at {fmt(sm['sample_rate'], 'rate')} Hz"),
        ("certified window", window_text(c)),
        ("σ", fmt(c["sigma"], "ratio")),
    ]
    return _table(rows, res, eps=True)


def _table(rows: list[tuple[str, str]], res: ExplorerResult, eps: bool = False) -> str:
    """The rows, then the run's (its final eps for the paper's law), as an HTML table."""
    if res.run is not None:
        m = res.run.metrics
        if eps:
            rows += [("run: final ε", fmt(float(res.run.eps[-1]), "eps")),
                     ("run: switches", str(len(res.run.switches)))]  # fmt: skip
        rows += [("run: max ‖x₁‖ (rad)", fmt(m["max_x1"], "angle")),
                 ("run: peak |τ| (N m)", fmt(max(m["peak_abs_tau"]), "torque"))]  # fmt: skip
    elif res.error:
        rows.append(("run", _html(res.error)))
    body = "".join(f"<tr><td>{k}</td><td style='text-align:right'>{v}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


# -- figures as SVG: drawn in a millisecond, where matplotlib's layout takes a tenth of a second ----------------------

_W, _H = 520, 150  # px of one panel
_PAD_L, _PAD_R, _PAD_T, _PAD_B = 58, 12, 10, 26


def _log_ticks(lo: float, hi: float) -> list[float]:
    import math

    return [10.0**k for k in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
            if lo <= 10.0**k <= hi]  # fmt: skip


def _svg_panel(x: Any, ys: list[tuple[Any, str]], *, xlog: bool, ylog: bool, xlabel: str, ylabel: str,
               xlim: tuple[float, float] | None = None, marks: tuple[tuple[float, str, str], ...] = (),
               span: tuple[float, float] | None = None, points: tuple[tuple[float, float, str, str], ...] = (),
               height: int = _H) -> str:  # fmt: skip
    """One SVG panel: polylines ``ys`` (values, colour) over ``x``, vertical ``marks`` (x, colour, label),
    a shaded ``span`` of x and ``points`` (x, y in [0, 1] of the panel, colour, label)."""
    import math

    import numpy as np

    def tx(v: float) -> float:
        a, b = (math.log10(lo_x), math.log10(hi_x)) if xlog else (lo_x, hi_x)
        u = math.log10(v) if xlog else v
        return _PAD_L + (u - a) / (b - a) * (_W - _PAD_L - _PAD_R)

    def ty(v: float) -> float:
        a, b = (math.log10(lo_y), math.log10(hi_y)) if ylog else (lo_y, hi_y)
        u = math.log10(v) if ylog else v
        return height - _PAD_B - (u - a) / (b - a) * (height - _PAD_T - _PAD_B)

    xs = np.asarray(x, dtype=float) if x is not None else np.array([1.0])
    lo_x, hi_x = xlim if xlim is not None else (float(xs.min()), float(xs.max()))
    vals = np.concatenate([np.asarray(v, dtype=float).ravel() for v, _ in ys]) if ys else np.array([0.5, 1.0])
    vals = vals[np.isfinite(vals) & ((vals > 0) if ylog else True)]
    lo_y, hi_y = (float(vals.min()), float(vals.max())) if vals.size else (1e-3, 1.0)
    if ylog:
        lo_y, hi_y = max(lo_y, hi_y * 1e-8) / 1.5, hi_y * 1.5
    elif hi_y - lo_y < 1e-12:
        lo_y, hi_y = lo_y - 0.5, hi_y + 0.5
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{_W}" height="{height}" font-size="10" '
           f'font-family="sans-serif">', f'<rect x="{_PAD_L}" y="{_PAD_T}" width="{_W - _PAD_L - _PAD_R}" '
           f'height="{height - _PAD_T - _PAD_B}" fill="none" stroke="#888"/>']  # fmt: skip
    if span is not None:
        a, b = tx(max(span[0], lo_x)), tx(min(span[1], hi_x))
        out.append(f'<rect x="{a:.1f}" y="{_PAD_T}" width="{max(b - a, 0):.1f}" height="{height - _PAD_T - _PAD_B}" '
                   'fill="#2ca02c" fill-opacity="0.18"/>')  # fmt: skip
    ticks_x = _log_ticks(lo_x, hi_x) if xlog else list(np.linspace(lo_x, hi_x, 6))
    for v in ticks_x:
        out.append(f'<text x="{tx(v):.1f}" y="{height - _PAD_B + 12}" text-anchor="middle">{v:g}</text>')
    ticks_y = _log_ticks(lo_y, hi_y) if ylog else list(np.linspace(lo_y, hi_y, 3))
    for v in ticks_y[:: max(1, len(ticks_y) // 4)]:
        out.append(f'<text x="{_PAD_L - 4}" y="{ty(v) + 3:.1f}" text-anchor="end">{v:.2g}</text>')
    for v, color, label in marks:
        if v and lo_x <= v <= hi_x:
            out.append(f'<line x1="{tx(v):.1f}" x2="{tx(v):.1f}" y1="{_PAD_T}" y2="{height - _PAD_B}" '
                       f'stroke="{color}" stroke-width="1.5"><title>{_html(label)}</title></line>')  # fmt: skip
    step = max(1, xs.size // 600)
    for v, color in ys:
        yv = np.asarray(v, dtype=float)
        pts = [(tx(a), ty(b)) for a, b in zip(xs[::step], yv[::step], strict=True)
               if math.isfinite(b) and (b > 0 or not ylog)]  # fmt: skip
        path = " ".join(f"{a:.1f},{b:.1f}" for a, b in pts)
        out.append(f'<polyline points="{path}" fill="none" stroke="{color}" stroke-width="1"/>')
    for px, py, color, label in points:
        if lo_x <= px <= hi_x:
            yy = height - _PAD_B - py * (height - _PAD_T - _PAD_B)
            out.append(f'<circle cx="{tx(px):.1f}" cy="{yy:.1f}" r="3.5" fill="{color}"><title>{_html(label)}</title>'
                       "</circle>")  # fmt: skip
    out.append(f'<text x="{(_PAD_L + _W) / 2:.0f}" y="{height - 2}" text-anchor="middle">{_html(xlabel)}</text>')
    out.append(f'<text x="12" y="{height / 2:.0f}" transform="rotate(-90 12 {height / 2:.0f})" '
               f'text-anchor="middle">{_html(ylabel)}</text></svg>')  # fmt: skip
    return "".join(out)


_WINDOW_MARKS = (("eps_min", "#d62728", "sampled ε_min"), ("lemma1", "#1f77b4", "ε* Lemma 1"),
                 ("lmi", "#ff7f0e", "ε* LMI"), ("linear", "#000000", "linear limit"))  # fmt: skip


def window_values(cert: dict[str, Any]) -> dict[str, float | None]:
    """The eps the window figure marks: the sampled eps_min, eps* of both proofs and the linear limit."""
    return {"eps_min": cert["sampled"].get("eps_min"), "lemma1": cert.get("eps_star"),
            "lmi": cert["lmi"].get("eps_star"), "linear": cert["linear_check"].get("eps_max_stable")}  # fmt: skip


def svg_eps_window(cert: dict[str, Any], run: Any = None) -> str:
    """The eps window figure (SVG): the limits, the certified window shaded, the switching law's eps_i
    (grey dots) and the run's final eps (purple)."""
    vals = window_values(cert)
    seq = [e for e in cert["switching"]["eps_sequence"] if e > 0]
    final = float(run.eps[-1]) if run is not None else None
    xs = [v for v in vals.values() if v] + seq + ([final] if final else [])
    lo, hi = min(xs) / 3.0, max(xs) * 3.0
    window = cert["sampled"].get("window")
    marks = tuple((vals[k], color, f"{label} = {fmt(vals[k], 'eps')}") for k, color, label in _WINDOW_MARKS)
    points = tuple((e, 0.3, "#555", f"ε_{i} = {fmt(e, 'eps')}") for i, e in enumerate(seq))
    if final:
        points += ((final, 0.65, "#9467bd", f"final ε of the run = {fmt(final, 'eps')}"),)
    legend = " ".join(f'<span style="color:{c}">▎{label}</span>' for _, c, label in _WINDOW_MARKS)
    svg = _svg_panel(None, [], xlog=True, ylog=False, xlabel="ε (log)", ylabel="", xlim=(lo, hi), marks=marks,
                     span=tuple(window) if window else None, points=points, height=110)  # fmt: skip
    return (f"<div><b>The ε window</b> (shaded: certified; dots: ε_i of the switching law; purple: the run's final "
            f"ε)<br>{svg}<br><small>{legend}</small></div>")  # fmt: skip


def svg_run(run: Any) -> str:
    """The run's figure (SVG): ||x1|| (log) and eps (log) over time."""
    import numpy as np

    nx1 = np.maximum(np.linalg.norm(run.x1, axis=1), 1e-12)
    top = _svg_panel(run.t, [(nx1, "#1f77b4")], xlog=False, ylog=True, xlabel="t (s)", ylabel="‖x₁‖ (rad)")
    if not np.any(run.eps > 0):  # a baseline law has no eps: its torque instead
        tau = np.maximum(np.linalg.norm(run.tau, axis=1), 1e-12)
        bottom = _svg_panel(run.t, [(tau, "#ff7f0e")], xlog=False, ylog=True, xlabel="t (s)", ylabel="‖τ‖ (N m)")
        return f"<div><b>The run</b> ({fmt(run.horizon, 'time')} s)<br>{top}<br>{bottom}</div>"
    bottom = _svg_panel(run.t, [(run.eps, "#ff7f0e")], xlog=False, ylog=True, xlabel="t (s)", ylabel="ε")
    return f"<div><b>The run</b> ({fmt(run.horizon, 'time')} s)<br>{top}<br>{bottom}</div>"
