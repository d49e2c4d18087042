"""The sampled-data linear check (issue 12): eps_min, the certified eps window, the discretisations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from exo_design.design.certificate import certify, verify
from exo_design.design.lmi import closed_loop
from exo_design.design.sampled import (
    RESOLUTION,
    discretise_observer,
    eps_min_sampled,
    sampled_matrix,
    spectral_radius,
)
from exo_design.design.spec import load_design

K, L = (-6.0, -5.0), (-14.0, -48.0)  # the shipped design's gains (poles -2, -3 and -6, -8)


def test_a_fast_sampled_loop_has_the_continuous_poles():
    """Without delay, exp(lambda h) of the continuous loop (the LMI module's A_cl with c = 0) are the
    sampled loop's eigenvalues up to O(h): log(mu) / h -> lambda."""
    h, eps = 1e-5, 0.5
    for rho in (0.8, 1.2):
        cont = np.linalg.eigvals(closed_loop(K, L, rho, eps))
        mu = np.linalg.eigvals(sampled_matrix(K, L, rho=rho, eps=eps, h=h, delay=0, observer="exact"))
        disc = np.log(mu.astype(complex)) / h
        for lam in cont:
            assert np.min(np.abs(disc - lam)) <= 1e-3 * abs(lam)


def test_eps_min_scales_with_the_sample_period():
    """The sampled loop depends on h / eps only (K(eps) h^2, L(eps) h, ...): eps_min is proportional to h."""
    e = {rate: eps_min_sampled(K, L, rho_min=0.8, rho_max=1.2, sample_rate=rate, delay=1, observer="exact",
                               eps_top=1.9).eps_min for rate in (100.0, 1000.0, 10000.0)}  # fmt: skip
    assert e[100.0] / e[10000.0] == pytest.approx(100.0, rel=2 * RESOLUTION)
    assert e[100.0] / e[1000.0] == pytest.approx(10.0, rel=2 * RESOLUTION)
    # A longer delay needs a larger eps; without delay a smaller one.
    d = [eps_min_sampled(K, L, rho_min=0.8, rho_max=1.2, sample_rate=1000.0, delay=n, observer="exact",
                         eps_top=1.9).eps_min for n in (0, 1, 2)]  # fmt: skip
    assert d[0] < d[1] < d[2]


def test_the_exact_observer_is_stable_at_every_eps_and_euler_is_not():
    h = 1e-3
    for eps in (1.0, 1e-2, 1e-4, 1e-6):
        Phi, _, _ = discretise_observer(L, eps, h, "exact")
        assert np.abs(np.linalg.eigvals(Phi)).max() < 1.0
    Phi, _, _ = discretise_observer(L, 1e-3, h, "euler")
    assert np.abs(np.linalg.eigvals(Phi)).max() > 1.0
    with pytest.raises(ValueError, match="rk4"):
        discretise_observer(L, 0.1, h, "rk4")


def _simulate(eps: float, rho: float, *, rate: float = 1000.0, delay: int = 1, samples: int = 600) -> np.ndarray:
    """The sampled loop in the time domain, by a second route: the plant x'' = rho u_a integrated by
    solve_ivp over each sample with the held input, the observer by its discrete recursion, the
    delay by a queue. Returns |(x, x_hat)| per sample."""
    h = 1.0 / rate
    Phi, Gu, Gy = discretise_observer(L, eps, h, "exact")
    Kv = np.array([K[0] / eps**2, K[1] / eps])
    x, xh = np.array([1e-3, 0.0]), np.zeros(2)
    queue = [0.0] * delay
    out = []
    for _ in range(samples):
        u = float(Kv @ xh)
        queue.append(u)
        ua = queue.pop(0)
        y = x[0]
        sol = solve_ivp(lambda _t, s, ua=ua: [s[1], rho * ua], (0.0, h), x, rtol=1e-11, atol=1e-14)
        x = sol.y[:, -1]
        xh = Phi @ xh + Gu * ua + Gy * y
        out.append(np.hypot(np.linalg.norm(x), np.linalg.norm(xh)))
    return np.array(out)


def test_eps_min_separates_decay_from_growth_in_the_time_domain():
    """For the shipped design at 1 kHz with a one-sample delay: at 1.25 eps_min the loop decays at
    both rho vertices; at 0.8 eps_min it grows at one of them at least (the spectral radius says
    so, and a simulation by another route agrees)."""
    chk = eps_min_sampled(K, L, rho_min=0.8, rho_max=1.2, sample_rate=1000.0, delay=1, observer="exact", eps_top=1.9)
    e = chk.eps_min
    assert 1e-3 < e < 0.05
    for rho in (0.8, 1.2):
        run = _simulate(1.25 * e, rho)
        assert run[-1] < 1e-3 * run[:10].max()
    grows = [(_simulate(0.8 * e, rho)[-1] > 1e3 * 1e-3) for rho in (0.8, 1.2)]
    assert any(grows)
    r_lo = spectral_radius(K, L, rho_min=0.8, rho_max=1.2, eps=0.8 * e, h=1e-3, delay=1, observer="exact")
    r_hi = spectral_radius(K, L, rho_min=0.8, rho_max=1.2, eps=1.25 * e, h=1e-3, delay=1, observer="exact")
    assert r_lo > 1.0 > r_hi


def test_the_certificate_reports_the_window_and_refuses_an_unstable_operating_eps():
    cert = certify("paper")
    sm = cert["sampled"]
    assert sm["rate_from"] == "default" and sm["sample_rate"] == pytest.approx(1000.0) and sm["delay"] == 1
    assert sm["window"][0] == pytest.approx(sm["eps_min"], rel=1e-15)
    assert sm["window"][1] == pytest.approx(cert.eps_star_lmi, rel=1e-15)
    e = sm["eps_min"]
    ok = certify(load_design("paper", [f"check.eps={1.25 * e!r}"]))
    bad = certify(load_design("paper", [f"check.eps={0.8 * e!r}"]))
    assert ok.certified and ok["sampled"]["stable_at_operating"]
    assert not bad.certified and bad["sampled"]["stable_at_operating"] is False
    assert bad.verdicts["lmi"] == "certified"  # the LMI holds for the continuous loop; the sampled one fails
    # A declared rate is used, and the certificate says so; verify recomputes it.
    slow = certify(load_design("paper", ["implementation.sample_rate=250", "implementation.observer='euler'"]))
    assert slow["sampled"]["rate_from"] == "design" and slow["sampled"]["observer"] == "euler"
    assert slow["sampled"]["eps_min"] > 3.5 * e
    assert verify(slow) == []
