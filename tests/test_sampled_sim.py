"""The sampled-data loop (issue 12): convergence to the continuous loop, eps_min in the time domain,
the exact observer's closed form, and bad [implementation] fields."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import cli_here
from scipy.linalg import expm

from exo_design.control.paper import observer_matrices
from exo_design.design.certificate import certify_cached
from exo_design.sim import load_scenario, simulate


@pytest.mark.parametrize("poles", [(-6.0, -8.0), (-3.0, -3.0), ((-3.0, 2.0), (-3.0, -2.0))])
def test_the_exact_observer_in_closed_form_is_the_matrix_exponential(poles):
    """Putzer's closed form (real, double and complex poles) against scipy's expm of the augmented matrix."""
    from exo_design.design.gains import design_gains
    from exo_design.design.spec import load_design

    p = [list(z) if isinstance(z, tuple) else z for z in poles]
    g = design_gains(load_design("paper", [f"gains.observer_poles={p!r}".replace("(", "[").replace(")", "]")]))
    l = (g.l1, g.l2)
    for eps, h in ((0.5, 1e-3), (0.01, 1e-3), (0.125, 1e-4)):
        Phi, Gu, Gy = observer_matrices(l, eps, h, "exact")
        L = np.array([l[0] / eps, l[1] / eps**2])
        aug = np.zeros((4, 4))
        aug[:2, :2] = np.array([[0.0, 1.0], [0.0, 0.0]]) + np.outer(L, [1.0, 0.0])
        aug[:2, 2], aug[:2, 3] = [0.0, 1.0], -L
        E = expm(aug * h)
        np.testing.assert_allclose(np.array(Phi, dtype=float), E[:2, :2], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(np.array(Gu, dtype=float), E[:2, 2], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(np.array(Gy, dtype=float), E[:2, 3], rtol=1e-9, atol=1e-12)


def test_at_10_khz_the_sampled_loop_matches_the_continuous_one():
    """No noise, no quantisation, no delay: switch times and max ||x1|| over the last 5 s within 1 %."""
    cont = simulate(scenario=load_scenario("paper"))
    samp = simulate(scenario=load_scenario("paper", ["implementation.sample_rate=10000"]))
    assert len(samp.switches) == len(cont.switches) > 0
    for a, b in zip(samp.switches, cont.switches, strict=True):
        assert a.time == pytest.approx(b.time, rel=0.01)
        assert a.eps_new == pytest.approx(b.eps_new, rel=1e-12)
    assert samp.metrics["max_x1_last_5s"] == pytest.approx(cont.metrics["max_x1_last_5s"], rel=0.01)
    assert samp.eps[-1] == pytest.approx(cont.eps[-1], rel=1e-12)


def test_eps_min_decides_the_sampled_paper_loop():
    """The paper design at 1 kHz with a one-sample delay, eps fixed: at 1.25 eps_min the full nonlinear loop
    converges, at 0.8 eps_min it blows up; without the delay (eps_min 0.0035) 0.8 of the delayed eps_min is
    stable again, so the delay, as the linear check says, is what destabilises it."""
    from exo_design.errors import SimulationError

    e = certify_cached("paper")["sampled"]["eps_min"]
    base = ["implementation.sample_rate=1000", "supervisor.adaptation=false"]

    def run(eps, delay):
        return simulate(scenario=load_scenario("paper-no-adaptation", [*base, f"implementation.delay={delay}",
                                                                        f"supervisor.eps={eps!r}"]))  # fmt: skip

    ok = run(1.25 * e, 1)
    assert ok.metrics["max_x1_last_5s"] < 1e-3
    with pytest.raises(SimulationError, match="blew up"):
        run(0.8 * e, 1)
    assert run(0.8 * e, 0).metrics["max_x1_last_5s"] < 1e-3


BAD = {
    "rate zero": ("implementation.sample_rate=0", "implementation.sample_rate"),
    "rate negative": ("implementation.sample_rate=-1000", "implementation.sample_rate"),
    "rate 1e308": ("implementation.sample_rate=1e308", "implementation.sample_rate"),
    "delay not whole": ("implementation.delay=1.5", "implementation.delay"),
    "delay negative": ("implementation.delay=-1", "implementation.delay"),
    "noise negative": ("implementation.noise=-1e-4", "implementation.noise"),
    "noise nan": ("implementation.noise=nan", "implementation.noise"),
    "resolution zero": ("implementation.resolution=0", "implementation.resolution"),
    "resolution negative": ("implementation.resolution=-0.001", "implementation.resolution"),
    "counts zero": ("implementation.encoder_counts=0", "implementation.encoder_counts"),
    "counts not whole": ("implementation.encoder_counts=4096.5", "implementation.encoder_counts"),
    "observer unknown": ("implementation.observer='rk4'", "implementation.observer"),
    "seed negative": ("implementation.seed=-1", "implementation.seed"),
    "unknown key": ("implementation.rate=1000", "implementation.rate"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_implementation_fields_exit_2_naming_the_field(case):
    override, field = BAD[case]
    r = cli_here("simulate", "paper", "--set", "implementation.sample_rate=1000", "--set", override, "--quiet")
    assert r.returncode == 2, (case, r.stderr)
    assert field in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_saturation_cuts_the_peak_tenfold_and_leaves_the_certified_loop_alone():
    """paper-saturated against paper: the peak |tau| at least ten times lower, the same switches, the max ||x1||
    over the last 5 s within 5 %; and once the loop is in the certified region, no bound is active."""
    from exo_design.sim.hybrid import _certify
    from exo_design.sim.saturation import HEADROOM, saturation_levels

    plain = simulate(scenario=load_scenario("paper"))
    sc = load_scenario("paper-saturated")
    sat = simulate(scenario=sc)
    assert max(plain.metrics["peak_abs_tau"]) >= 10 * max(sat.metrics["peak_abs_tau"])
    assert [s.time for s in sat.switches] == pytest.approx([s.time for s in plain.switches], rel=1e-6)
    assert sat.eps[-1] == pytest.approx(plain.eps[-1], rel=1e-12)
    assert sat.metrics["max_x1_last_5s"] == pytest.approx(plain.metrics["max_x1_last_5s"], rel=0.05)
    levels = saturation_levels(sc, _certify(sc.design))
    cert = _certify(sc.design)
    assert levels.u == pytest.approx((100.0,) * 5) and len(levels.by_eps) == len(cert["lmi"]["evidence"])
    final = next(x for x in levels.by_eps if x[0] == pytest.approx(sat.eps[-1], rel=1e-12))
    e125 = next(e for e in cert["lmi"]["evidence"] if e["eps"] == pytest.approx(sat.eps[-1], rel=1e-12))
    assert final[1] == pytest.approx(HEADROOM * e125["tracking_bound"], rel=1e-12)
    late = sat.t > sat.horizon - 5.0  # the stationary situation of the claims
    assert (np.abs(sat.x_hat[late, :5]) < final[1]).all() and (np.abs(sat.x_hat[late, 5:]) < final[2]).all()
    assert (np.abs(sat.u[late]) < 100.0).all()  # no bound is active in the stationary situation


BAD_SAT = {
    "zero": ("controller.saturation=0", "controller.saturation"),
    "negative": ("controller.saturation=[-1.0, 1.0, 1.0, 1.0, 1.0]", "controller.saturation"),
    "word": ("controller.saturation='maybe'", "controller.saturation"),
    "table u negative": ("controller.saturation={u = -5}", "controller.saturation.u"),
    "table estimates": ("controller.saturation={estimates = 'sometimes'}", "controller.saturation.estimates"),
    "table empty": ("controller.saturation={}", "controller.saturation"),
    "table unknown": ("controller.saturation={x = 1}", "controller.saturation.x"),
    "huge": ("controller.saturation=1e308", "controller.saturation"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD_SAT))
def test_bad_saturation_fields_exit_2_naming_the_field(case):
    override, field = BAD_SAT[case]
    r = cli_here("simulate", "paper", "--set", override, "--quiet")
    assert r.returncode == 2, (case, r.stderr)
    assert field in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
