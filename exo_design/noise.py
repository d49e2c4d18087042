"""The noise study (issue 12): Remark 5's trade-off, measured on the sampled-data loop.

Remark 5 of the paper warns that too small an eps makes the loop sensitive to disturbances; for a
high-gain observer the estimation error under measurement noise grows like a negative power of
eps (Khalil), while a large eps tracks badly. :func:`noise_study` runs the sampled-data loop of a
scenario with ``[implementation]`` (its rate, delay, encoder and noise; shipped: ``device``) with
eps fixed at each point of a log grid over the design's certified eps window (from 0.8 eps_min to
eps*, both from the certificate's ``sampled`` section), and measures over the last
:data:`STEADY` seconds the RMS of ||x1|| (rad) and of ||tau|| (N m). A point whose run blows up
is recorded as unstable with the time; below eps_min that is what the sampled check predicts.

A baseline law (:mod:`exo_design.control`) has no eps: its study sweeps the encoder's noise instead (the axis
every law has), the scenario's standard deviation replaced by each point of a log grid over
[:data:`LEVEL_MIN`, :data:`LEVEL_MAX`] rad, with the same measures. Each point records the noise it ran at, and
``axis`` says which of the two was swept.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError, SimulationError

__all__ = ["NoisePoint", "NoiseStudy", "noise_study", "write_study", "STEADY", "MAX_POINTS", "LEVEL_MIN", "LEVEL_MAX"]

STEADY = 5.0  # s: the steady state is the last STEADY seconds of each run
MAX_POINTS = 200
#: rad: the encoder noise's grid for a baseline law (standard deviations; the clinical device's is 5e-5)
LEVEL_MIN, LEVEL_MAX = 1e-5, 1e-3


@dataclass(frozen=True)
class NoisePoint:
    """One point of the study: its eps (0 for a law without one) and encoder noise, stable or not (and when it blew
    up), and the steady-state RMS values."""

    eps: float
    stable: bool
    x1_rms: float | None  # rad, RMS of ||x1|| over the steady state
    tau_rms: float | None  # N m, RMS of ||tau|| over the steady state
    blowup_time: float | None  # s
    noise: float = 0.0  # rad, the encoder noise's standard deviation the run had


@dataclass(frozen=True)
class NoiseStudy:
    """The study: its points, the certified window and the implementation it ran with."""

    scenario: str
    design: str
    sample_rate: float
    delay: int
    resolution: float
    noise: float
    eps_min: float | None
    eps_star: float | None
    proof: str
    points: tuple[NoisePoint, ...]
    axis: str = "eps"  # what the points sweep: "eps" (the paper's law) or "noise" (a baseline law)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        d = asdict(self)
        d["points"] = [asdict(p) for p in self.points]
        return d


def noise_study(design: Any = None, scenario: Any = "device", *, points: int = 12,
                eps: Sequence[float] | None = None, levels: Sequence[float] | None = None) -> NoiseStudy:  # fmt: skip
    """Run the study (see the module docstring).

    Parameters
    ----------
    design : Design, optional
        Overrides the scenario's design.
    scenario : Scenario or str
        A scenario with ``[implementation]`` (default: the shipped ``device``).
    points : int
        Points of the log grid (2 to :data:`MAX_POINTS`): over [0.8 eps_min, eps*] for the paper's law, over
        [:data:`LEVEL_MIN`, :data:`LEVEL_MAX`] rad of noise for a baseline law.
    eps : sequence of float, optional
        The eps to run instead of the grid (the paper's law).
    levels : sequence of float, optional
        The noise levels (rad) to run instead of the grid (a baseline law).

    Raises
    ------
    ConfigError
        For a scenario without ``[implementation]``, a bad number of points, or the other law's grid.
    """
    import dataclasses

    from .sim import load_scenario, simulate
    from .sim.hybrid import _certify

    sc = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    if sc.implementation is None:
        raise ConfigError("the noise study needs a scenario with [implementation] (e.g. the shipped 'device')",
                          file=sc.source, key="implementation")  # fmt: skip
    if isinstance(points, bool) or not isinstance(points, int) or not 2 <= points <= MAX_POINTS:
        raise ConfigError(f"expected a whole number in [2, {MAX_POINTS}], found {points!r}", key="--points")
    if sc.horizon <= STEADY:
        raise ConfigError(f"expected a horizon above the {STEADY:g} s steady state, found {sc.horizon:g} s",
                          file=sc.source, key="horizon")  # fmt: skip
    des = design if design is not None else sc.design
    from .sim.scenario import check_design_arm

    check_design_arm(des, n=sc.n, arm=sc.plant_arm, scenario=sc.source)
    sc = dataclasses.replace(sc, design=des)
    impl = sc.implementation
    if des.law is not None:
        if eps is not None:
            raise ConfigError(f"law {des.law.name!r} has no eps to sweep: its study sweeps the encoder's noise",
                              file=des.source, key="law.name")  # fmt: skip
        grid = [float(x) for x in (levels if levels is not None else np.geomspace(LEVEL_MIN, LEVEL_MAX, points))]
        if not all(math.isfinite(x) and 0.0 <= x <= 10.0 for x in grid):
            raise ConfigError(f"expected noise levels in [0, 10] rad, found {grid!r}", key="levels")
        runs = [(0.0, x, dataclasses.replace(sc, implementation=dataclasses.replace(impl, noise=x))) for x in grid]
        eps_min = eps_star = None
        proof, axis = "none", "noise"
    else:
        cert = _certify(des)
        eps_min = cert["sampled"]["eps_min"]
        eps_star = cert.eps_star_lmi if des.by == "lmi" else cert.eps_star
        if eps is None:
            lo = 0.8 * eps_min if eps_min else (eps_star or 1.0) * 1e-3
            hi = eps_star if eps_star and math.isfinite(eps_star) and eps_star > lo else 10 * lo
            grid = [float(x) for x in np.geomspace(lo, hi, points)]
        else:
            grid = [float(x) for x in eps]
        runs = [(e, impl.noise, dataclasses.replace(sc, supervisor=dataclasses.replace(sc.supervisor, adaptation=False,
                                                                                       eps=e)))
                for e in grid]  # fmt: skip
        proof, axis = des.by, "eps"
    out = []
    for e, level, run_sc in runs:
        try:
            r = simulate(design=des, scenario=run_sc)
        except SimulationError as exc:
            out.append(NoisePoint(eps=e, stable=False, x1_rms=None, tau_rms=None, blowup_time=exc.time, noise=level))
            continue
        last = r.t >= r.t[-1] - STEADY
        x1 = np.linalg.norm(r.x1[last], axis=1)
        tau = np.linalg.norm(r.tau[last], axis=1)
        out.append(NoisePoint(eps=e, stable=True, x1_rms=float(np.sqrt(np.mean(x1**2))),
                              tau_rms=float(np.sqrt(np.mean(tau**2))), blowup_time=None, noise=level))  # fmt: skip
    return NoiseStudy(scenario=sc.name, design=des.name, sample_rate=impl.sample_rate, delay=impl.delay,
                      resolution=impl.resolution, noise=impl.noise, eps_min=eps_min,
                      eps_star=eps_star if eps_star and math.isfinite(eps_star) else None, proof=proof,
                      points=tuple(out), axis=axis)  # fmt: skip


def write_study(study: NoiseStudy, out_dir: str | Path,
                figure: Callable[[NoiseStudy], Any] | None = None) -> list[Path]:  # fmt: skip
    """Write ``noise.json`` and, with ``figure`` (study -> matplotlib Figure; the CLI passes
    :func:`exo_design.report.review_plots.fig_noise`), ``noise.png`` / ``noise.pdf`` to ``out_dir``
    (atomically)."""
    from .io import atomic_write_text, atomic_write_with

    out = Path(out_dir)
    paths = [atomic_write_text(out / "noise.json", json.dumps(study.to_dict(), indent=2, allow_nan=False) + "\n")]
    if figure is None:
        return paths
    fig = figure(study)
    for ext in ("png", "pdf"):
        paths.append(atomic_write_with(out / f"noise.{ext}", lambda p, ext=ext: fig.savefig(p, format=ext, dpi=150)))
    return paths
