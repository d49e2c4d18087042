"""Assumption 1's premises: measured on every run, stated in the certificate, and derived soundly.

The measured delta = x2' - rho u is checked against a second route, the central differences of the
stored x2; the derived constants against random points of the region and the plant set, where delta
is computed from the plant's and the controller's models directly (the loop's torque law written
again here, by hand).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import cli_here as _cli

from exo_design.design.premises import GRID_NODES, Region, derive_premises, derived_cached, parse_premises
from exo_design.errors import ConfigError
from exo_design.model.core import build_model
from exo_design.sim import load_scenario, simulate
from exo_design.sim.results import load_result


@pytest.fixture(scope="module")
def paper_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("premises") / "paper.nc"
    r = _cli("simulate", "paper", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    return out, r.stdout


def test_measured_delta_agrees_with_the_differences_of_x2(paper_file):
    path, stdout = paper_file
    r = load_result(path)
    assert r.delta is not None and r.delta.shape == r.x2.shape and r.delta_bound.shape == r.t.shape
    t = r.t
    fd = (r.x2[2:] - r.x2[:-2]) / (t[2:] - t[:-2])[:, None] - r.rho[1:-1] * r.u[1:-1]  # central differences
    tc, d = t[1:-1], r.delta[1:-1]
    for lo, hi in ((1.0, 3.9), (4.5, 19.5)):  # the smooth windows (no fault, no switch, no peaking)
        sel = (tc >= lo) & (tc <= hi)
        scale = np.abs(d[sel]).max()
        assert np.abs(fd[sel] - d[sel]).max() <= 0.02 * scale, (lo, hi)
    # assumed premises: the bound is c (||x1|| + ||x2||) + v at every sample, never NaN
    c, v = 0.5, 0.5
    nx = np.linalg.norm(r.x1, axis=1) + np.linalg.norm(r.x2, axis=1)
    np.testing.assert_allclose(r.delta_bound, c * nx + v, rtol=1e-12)
    p = r.metrics["premises"]
    nd = np.linalg.norm(r.delta, axis=1)
    assert p["holds"] is False and p["kind"] == "assumed"
    assert p["violated_fraction"] == pytest.approx(float(np.mean(nd > c * nx + v)), abs=1e-12)
    assert 0.7 <= p["violated_fraction"] <= 0.9  # the reviewer measured 81 %
    assert p["needed"]["v_at_c"] == pytest.approx(float((nd - c * nx).max()), rel=1e-12)
    assert p["max_delta"]["after_fault"] == pytest.approx(float(nd[t >= 4.0].max()), rel=1e-12)
    assert p["max_delta"]["after_fault"] > 0.5 + 0.5 * nx[t >= 4.0].max()  # the fault's gravity loss and friction
    assert "Assumption 1 (measured)" in stdout and "violated on" in stdout


def test_the_sampled_loop_records_delta_from_the_same_dynamics():
    sc = load_scenario("device", ["horizon=0.5"])
    r = simulate(scenario=sc)
    assert r.delta is not None and np.isfinite(r.delta).all()
    plant = build_model("full")
    from exo_design.sim.reference import reference_values

    _, _, qdd_d = reference_values(sc.reference, r.t)
    qdd = plant.fdyn(r.q, r.qd, r.rho * r.tau - r.friction * np.tanh(r.qd / 0.01))
    ref = qdd_d - qdd - r.rho * r.u
    np.testing.assert_allclose(r.delta, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_the_certificate_says_its_premises_are_assumed(tmp_path):
    out = tmp_path / "c.json"
    r = _cli("certify", "paper", "--json", str(out))
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["premises"]["kind"] == "assumed" and d["premises"]["checked_against_plant"] is False
    assert d["premises"]["c"] == 0.5 and d["premises"]["v"] == 0.5
    assert d["verdict"] == "certified" and "assumed premises" in d["verdict_text"]
    assert "assumed premises (not checked against a plant)" in r.stdout
    v = _cli("verify", str(out))
    assert v.returncode == 0, v.stdout + v.stderr


# --- derived premises ---------------------------------------------------------------------------------------------

RHO = (0.6, 1.2)


@pytest.fixture(scope="module")
def clinical():
    _, region, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    return region, pset, derived_cached(region, pset)  # derive_premises, once for the suite (content-keyed cache)


def _box_plant(pset, rng):
    """A plant of the constants' box: every constant at nominal +- tolerance x its half-width, at a random vertex
    of the box (its faces are where the worst cases sit) or, for a third of the draws, inside it."""
    from exo_design.parameters import load_parameters

    plant = build_model(pset.plant)
    table = load_parameters(which="corrected")
    names = [s.name for s in plant.sym.constants]
    if rng.uniform() < 1 / 3:
        s = rng.uniform(-1.0, 1.0, size=len(names))
    else:
        s = rng.choice([-1.0, 1.0], size=len(names))
    vals = {k: table.nominal[k] + pset.tolerance * x * table.tolerance[k] for k, x in zip(names, s, strict=True)}
    return plant.with_params(table.replace(**vals))


def _delta(region, pset, rng, n_pts, qdd_box=None):
    """delta at random points of the region and the plant set, from the models (the loop's law, by hand); with
    ``qdd_box`` the reference's accelerations are also clipped to the per-joint box."""
    plant, ctrl = _box_plant(pset, rng), build_model(pset.controller)
    n = 5

    def in_ball(radius, k):
        x = rng.normal(size=(k, n))
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        return x * radius * rng.uniform(0, 1, size=(k, 1)) ** (1 / n)

    lo, hi = np.array(region.q_min), np.array(region.q_max)
    q = lo + (hi - lo) * rng.uniform(size=(n_pts, n))
    corners = rng.uniform(size=(n_pts, n)) < 0.2  # a fifth of the coordinates on the box's faces
    q = np.where(corners, np.where(rng.uniform(size=(n_pts, n)) < 0.5, lo, hi), q)
    qd_d, qdd_d = in_ball(region.qd_max, n_pts), in_ball(region.qdd_max, n_pts)
    if qdd_box is not None:
        qdd_d = np.clip(qdd_d, -np.asarray(qdd_box), np.asarray(qdd_box))
    x2, e2 = in_ball(region.x2_max, n_pts), in_ball(region.e2_max, n_pts)
    x1 = in_ball(region.x1_max, n_pts)
    u = rng.normal(size=(n_pts, n)) * rng.choice([0.1, 1.0, 10.0, 1e3], size=(n_pts, 1))
    rho = rng.uniform(pset.rho_min, pset.rho_max, size=(n_pts, 1))
    qd, qd_hat = qd_d - x2, qd_d - x2 + e2
    Mh, Ch, Gh = ctrl.inertia(q), ctrl.coriolis(q, qd_hat), ctrl.gravload(q)
    tau = np.einsum("pab,pb->pa", Mh, qdd_d - u) + np.einsum("pab,pb->pa", Ch, qd_hat) + Gh
    tau_f = pset.friction * np.tanh(qd / 0.01)
    delta = qdd_d - plant.fdyn(q, qd, rho * tau - tau_f) - rho * u
    return x1, x2, u, delta


def test_derived_premises_bound_delta_at_random_points(clinical):
    region, pset, d = clinical
    rng = np.random.default_rng(22)
    worst = 0.0
    for _ in range(10):  # 1e5 points in all
        x1, x2, u, delta = _delta(region, pset, rng, 10_000)
        bound = d.c * (np.linalg.norm(x1, axis=1) + np.linalg.norm(x2, axis=1)) + d.v + d.gamma * np.linalg.norm(u, axis=1)
        ratio = np.linalg.norm(delta, axis=1) / bound
        worst = max(worst, float(ratio.max()))
    assert worst <= 1.0, worst
    assert worst > 0.05  # the bound is not vacuous by orders of magnitude on these points


def test_the_per_joint_premises_bound_each_joint_of_delta(clinical):
    """|delta_j| <= v_j + c_j (||x1|| + ||x2||) + gamma_j ||u|| joint by joint at random points (the reference's
    accelerations in the per-joint box as well), each per-joint constant at most the norm premise's."""
    region, pset, d = clinical
    rng = np.random.default_rng(23)
    v, c, g = (np.array([d.terms[f"{k}_joint_{j}"] for j in range(1, 6)]) for k in ("v", "c", "gamma"))
    assert (v <= d.v).all() and (c <= d.c).all() and (g <= d.gamma).all()
    worst = np.zeros(5)
    for _ in range(6):
        x1, x2, u, delta = _delta(region, pset, rng, 10_000, qdd_box=region.qdd_joint_max)
        s = np.linalg.norm(x1, axis=1, keepdims=True) + np.linalg.norm(x2, axis=1, keepdims=True)
        bound = v + c * s + g * np.linalg.norm(u, axis=1, keepdims=True)
        worst = np.maximum(worst, (np.abs(delta) / bound).max(axis=0))
    assert (worst <= 1.0).all(), worst
    assert (worst > 0.02).all(), worst  # not vacuous on any joint


def test_the_pieces_are_upper_bounds_of_their_own_grid_values(clinical):
    region, pset, d = clinical
    rng = np.random.default_rng(5)
    lo, hi = np.array(region.q_min), np.array(region.q_max)
    q = lo + (hi - lo) * rng.uniform(size=(5_000, 5))
    M0, Mh = build_model(pset.plant).inertia(q), build_model(pset.controller).inertia(q)
    assert d.terms["lambda_min_M"] <= np.linalg.eigvalsh(M0)[:, 0].min()  # the nominal plant's inertia
    worst_D = worst_box = 0.0
    worst_D_rows = np.zeros(5)
    gain_lo, gain_hi = np.inf, 0.0
    for _ in range(20):  # plants of the constants' box
        M = _box_plant(pset, rng).inertia(q)
        G = np.linalg.solve(M, Mh)  # the command's gain over rho: its eigenvalues are real (similar to symmetric)
        worst_D = max(worst_D, float(np.linalg.norm(G - np.eye(5), 2, axis=(1, 2)).max()))
        worst_D_rows = np.maximum(worst_D_rows, np.linalg.norm(G - np.eye(5), axis=2).max(axis=0))
        ev = np.linalg.eigvals(G)
        assert np.abs(ev.imag).max() <= 1e-9 * np.abs(ev).max()
        gain_lo, gain_hi = min(gain_lo, float(ev.real.min())), max(gain_hi, float(ev.real.max()))
        worst_box = max(worst_box, float(np.linalg.norm(np.linalg.solve(M0, M - M0), 2, axis=(1, 2)).max()))
        assert np.linalg.norm(np.linalg.inv(M), 2, axis=(1, 2)).max() <= d.terms["inverse_inertia"]
    assert worst_box <= d.terms["inertia_box"] and worst_D <= d.terms["D"]
    # each row of M^-1 Mh - I (the peak route's per-joint gain error), and each entry of Mh (its torque, joint by
    # joint): above every sampled value, each at most the whole's, and the entries within 2 % of the sampled largest
    D_rows = np.array([d.terms[f"D_joint_{j}"] for j in range(1, 6)])
    assert (worst_D_rows <= D_rows).all() and (D_rows <= d.terms["D"]).all(), (worst_D_rows, D_rows)
    Mh_abs = np.array([[d.terms[f"Mh_abs_{i}_{j}"] for j in range(1, 6)] for i in range(1, 6)])
    sampled = np.abs(Mh).max(axis=0)
    assert (sampled <= Mh_abs).all() and np.allclose(Mh_abs, Mh_abs.T, rtol=1e-12, atol=0)
    big = sampled > 0.05 * sampled.max()
    assert (Mh_abs[big] <= 1.02 * sampled[big]).all(), (Mh_abs, sampled)
    rows = np.array([d.terms[f"Mh_row_{i}"] for i in range(1, 6)])
    assert (Mh_abs.max(axis=1) <= rows * (1 + 1e-9)).all()
    assert d.gamma >= pset.rho_max * worst_D
    assert worst_box > 0.1 * d.terms["inertia_box"]  # the box is the Table's, not a sliver of it
    # the derivation's own slack (issue 32): the bounds within small factors of what the sampled plants reach
    # (measured 1.38 and 1.76; before the one remainder and the wrist nodes, 1.69 and 2.45)
    assert d.terms["inertia_box"] <= 1.6 * worst_box and d.terms["D"] <= 2.0 * worst_D
    # the gain's eigenvalue interval (.gain, on the derivation's grid) holds every sampled eigenvalue, and is not far
    # outside them (measured [0.846, 1.221] against about [0.90, 1.10] sampled)
    from exo_design.design.premises.derive import _setup
    from exo_design.design.premises.gain import gain_interval

    st = _setup(region, pset, GRID_NODES)
    a, b = gain_interval(st["grid"], st["T"]["M"], st["Th"]["M"], st["w0"], st["wh"], st["dK"])
    assert a <= gain_lo and gain_hi <= b, (a, b, gain_lo, gain_hi)
    assert a >= gain_lo - 0.1 and b <= gain_hi + 0.15, (a, b, gain_lo, gain_hi)


def test_a_larger_region_or_plant_set_gives_larger_constants(clinical):
    """On one grid (a quarter of the default's nodes: the comparison needs the same cells, not the finest ones)."""
    import dataclasses

    region, pset, _ = clinical
    pset = dataclasses.replace(pset, feasibility_wearers=None)  # c, v and gamma only: not the population's need
    nodes = GRID_NODES // 4
    d = derived_cached(region, pset, nodes=nodes)
    wider = dataclasses.replace(region, x2_max=2 * region.x2_max, qdd_max=2 * region.qdd_max)
    d2 = derived_cached(wider, pset, nodes=nodes)
    assert d2.c > d.c and d2.v > d.v and d2.gamma == pytest.approx(d.gamma, rel=1e-12)
    rough = derived_cached(region, dataclasses.replace(pset, rho_min=0.4, friction=0.5), nodes=nodes)
    assert rough.v > d.v and rough.terms["friction"] > 0
    nominal = derived_cached(region, dataclasses.replace(pset, tolerance=0.0), nodes=nodes)  # the nominal plant
    assert nominal.c < d.c and nominal.v < d.v and nominal.gamma < d.gamma and nominal.terms["inertia_box"] == 0.0


@pytest.mark.parametrize("doc, field", [
    ({"kind": "derived", "conditions": "clinical", "q_max": [0.0, 0.0, 0.0, 0.0, -1.0]}, "premises.q_max"),  # inverted
    ({"kind": "derived", "conditions": "clinical", "x2_max": float("nan")}, "premises.x2_max"),
    ({"kind": "derived", "conditions": "clinical", "qd_max": 1e308}, "premises.qd_max"),
    ({"kind": "derived", "conditions": "clinical", "e2_max": -1.0}, "premises.e2_max"),
    ({"kind": "derived", "conditions": "clinical", "q_min": [0.0, 0.0]}, "premises.q_min"),
    ({"kind": "derived"}, "premises.q_min"),
    ({"kind": "derived", "conditions": "nowhere"}, "premises.conditions"),
    ({"kind": "guessed"}, "premises.kind"),
    ({"kind": "assumed", "x2_max": 1.0}, "premises.x2_max"),
])  # fmt: skip
def test_bad_regions_name_the_field(doc, field):
    with pytest.raises(ConfigError) as exc:
        parse_premises(doc, source="d.toml", n=5, rho=RHO)
    assert exc.value.key == field, exc.value


def test_a_box_where_the_inertia_is_not_bounded_is_a_computation_error():
    from exo_design.errors import ComputationError

    _, region, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    import dataclasses

    huge = dataclasses.replace(region, q_min=(-3.0,) * 5, q_max=(3.0,) * 5)
    with pytest.raises(ComputationError, match="cannot bound"):
        derive_premises(huge, pset, nodes=2000)
    assert isinstance(region, Region)


def test_the_gain_interval_of_a_controller_that_knows_the_plant_is_one():
    """With the controller's model the plant's (same form, nominal constants, no box) M^-1 Mh = I: the certified
    interval closes on 1 up to the bisection's resolution (a quarter of the nodes' value over 2^8, at each end)."""
    import dataclasses

    from exo_design.design.premises.derive import _setup
    from exo_design.design.premises.gain import gain_interval

    _, region, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    exact = dataclasses.replace(pset, plant="paper", controller="paper", tolerance=0.0)
    st = _setup(region, exact, 500)
    a, b = gain_interval(st["grid"], st["T"]["M"], st["Th"]["M"], st["w0"], st["wh"], st["dK"])
    assert a <= 1.0 <= b and b - a <= 0.25 * 2 / 2**8 + 1e-12, (a, b)


def test_the_grids_monomial_basis_is_the_monomials_at_its_nodes():
    """The grid builds each monomial's values as an outer product over the joints' axes; here they are evaluated
    node by node as prod_k sin(q_k)^a_k cos(q_k)^b_k, and the derivatives checked against central differences, on
    a box where every joint varies and on one with fixed joints. The weighted sums (taylor) then give the form's
    own M(q) at the nodes."""
    from exo_design.design.premises.grid import _Grid
    from exo_design.design.premises.tables import _tables

    T = _tables("full", 5)
    rng = np.random.default_rng(3)
    for q_min, q_max in (([-0.3, 0.1, 0.4, -0.2, -0.5], [0.5, 0.9, 1.5, 0.4, 0.2]),
                         ([0.0, 0.1, 0.4, 0.3, -0.5], [0.0, 0.9, 1.5, 0.3, 0.2])):  # fmt: skip
        grid = _Grid(q_min, q_max, np.ones(5), 400)
        for tab in (T["M"], T["H"], T["G"]):
            phi, dphi = grid.basis(tab)
            def mono(q, ex=tab.exps):
                return np.prod(np.sin(q) ** ex[:, 0::2] * np.cos(q) ** ex[:, 1::2], axis=1)

            for p in rng.choice(grid.P, 12, replace=False):
                q = grid.Q[p]
                assert phi[:, p] == pytest.approx(mono(q), rel=1e-12, abs=1e-15)
                for i, k in enumerate(grid.active):
                    e = np.zeros(5)
                    e[k] = 1e-6
                    fd = (mono(q + e) - mono(q - e)) / 2e-6
                    assert dphi[i, :, p] == pytest.approx(fd, rel=1e-6, abs=1e-8)
        model = build_model("full")
        w = np.concatenate([[1.0], model.params.values])
        F, _, _, _ = grid.taylor(T["M"], w)
        for p in rng.choice(grid.P, 5, replace=False):
            assert F[p].reshape(5, 5) == pytest.approx(model.inertia(grid.Q[p]), rel=1e-10, abs=1e-12)


def test_derivations_on_one_box_share_its_geometry_and_give_the_same_numbers(tmp_path, monkeypatch):
    """A derivation that shares the box's geometry (``share=True``, as the cache's derivations do) gives exactly the
    numbers of one that computes everything, for another rho range and friction too; the second reads the first's
    entry (its computation is refused here) and a changed box computes its own."""
    import dataclasses

    from exo_design.design.premises import derive

    monkeypatch.setenv("EXO_DESIGN_CACHE", str(tmp_path))
    _, clinical, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    mid = 0.5 * (np.array(clinical.q_min) + np.array(clinical.q_max))  # a small box of it: a small grid suffices
    region = dataclasses.replace(clinical, q_min=tuple(mid - 0.05), q_max=tuple(mid + 0.05))
    first = derive_premises(region, pset, nodes=64, share=True)
    assert first == derive_premises(region, pset, nodes=64)
    assert len(list((tmp_path / "premises").glob("geometry-*.json"))) == 1
    other = dataclasses.replace(pset, rho_min=0.75, friction=2.0 * pset.friction + 0.1)

    def refused(*args):
        raise AssertionError("the geometry was computed again")

    with monkeypatch.context() as m:
        m.setattr(derive, "_geometry", refused)
        shared = derive_premises(region, other, nodes=64, share=True)
    alone = derive_premises(region, other, nodes=64)
    assert shared == alone and shared.v != first.v and shared.terms["gravity"] != first.terms["gravity"]
    assert shared.terms["eta_plant"] == first.terms["eta_plant"]  # the geometry's own terms: the box's
    wider = dataclasses.replace(region, q_max=tuple(x + 0.02 for x in region.q_max))
    assert derive_premises(wider, pset, nodes=64, share=True) == derive_premises(wider, pset, nodes=64)
    assert len(list((tmp_path / "premises").glob("geometry-*.json"))) == 2
