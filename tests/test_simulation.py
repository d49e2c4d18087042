"""The closed-loop simulation: convergence, switching, the observer, determinism, files, errors."""

from __future__ import annotations

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest
from conftest import cli as _cli
from conftest import cli_here
from scipy.linalg import expm

from exo_design import ConfigError, SimulationError
from exo_design.control.paper import observer_rhs
from exo_design.design.certificate import certify, certify_cached
from exo_design.design.spec import load_design
from exo_design.sim import load_result, load_scenario, simulate
from exo_design.sim.reference import reference_values
from exo_design.sim.results import BOUND


@pytest.fixture(scope="module")
def paper_run():
    return simulate(scenario=load_scenario("paper"))


@pytest.fixture(scope="module")
def fixed_run():
    return simulate(scenario=load_scenario("paper-no-adaptation"))


def test_perfect_model_without_fault_converges_below_the_bound():
    """Plant = controller model ("paper"), no fault: ||x1|| falls below 1e-4 rad and stays there.
    Measured: below the bound from 0.83 s on (the paper says within 3.5 s)."""
    r = simulate(scenario=load_scenario("nominal", ["plant.form=paper"]))
    m = r.metrics
    assert m["settle_time"] is not None and m["settle_time"] < 3.5
    assert m["max_x1_last_5s"] < 1e-6
    nx1 = np.linalg.norm(r.x1, axis=1)
    assert (nx1[r.t >= m["settle_time"]] < BOUND).all()


def test_switching_invariants(paper_run):
    r = paper_run
    # theta is non-decreasing (theta' >= 0) to the integrator's accuracy: reltol 1e-9 times theta.
    assert np.diff(r.theta).min() >= -100 * 1e-9 * r.theta.max()
    assert (np.diff(r.eps) <= 0).all()  # eps only decreases
    a = 2.0
    sigma = certify_cached("paper")["sigma"]  # the certificate the run used (simulate takes it cached)
    assert r.switches, "the paper scenario switches"
    for s in r.switches:
        assert s.T_new == pytest.approx(a * s.T_old, rel=1e-15)
        assert abs(s.theta - s.T_new) <= 1e-9 * (1 + s.T_new)  # each switch lies on theta = T_{i+1}
        # eps_i = 1 / (sigma T_i) (section 3.3), sigma from the certificate the run used.
        assert s.eps_new == pytest.approx(1 / (sigma * s.T_new), rel=1e-9)
        before = r.t < s.time
        assert (r.theta[before] < s.T_new + 1e-12).all()  # not crossed earlier: the first crossing
    # The mode index counts the switches; eps is constant between them.
    assert r.mode[-1] == len(r.switches) and r.mode[0] == 0
    # Continuity: states do not jump across a switch (only T and eps).
    for s in r.switches:
        k = int(np.searchsorted(r.t, s.time))
        assert np.abs(r.q[k] - r.q[k - 1]).max() < 1e-2


def test_without_adaptation_no_switch(fixed_run):
    # eps is eps0 = 0.5 up to rounding: it round-trips as 1 / (sigma (1 / (sigma eps0))), and sigma's
    # spectral norms round differently on other BLAS builds (0.5000000000000001 was seen), so 1e-12.
    assert fixed_run.switches == ()
    np.testing.assert_allclose(fixed_run.eps, 0.5, rtol=1e-12, atol=0)
    # theta does not move without adaptation: exact, since its right-hand side is multiplied by 0.
    assert (fixed_run.theta == fixed_run.theta[0]).all()


def test_observer_alone_converges_at_the_rate_of_A_L():
    """Fed x1 = sin(2t), x2 = 2 cos(2t), u = x2' exactly, the error e = x - x_hat obeys
    e' = A_L(eps) e: it equals expm(A_L(eps) t) e(0), and decays at max Re eig(A_L)/eps."""
    des = load_design("paper")
    l1, l2 = -14.0, -48.0
    eps = 0.25
    t = ca.SX.sym("t")
    xh = ca.SX.sym("xh", 10)
    y = ca.sin(2 * t) * ca.DM.ones(5)
    u = -4 * ca.sin(2 * t) * ca.DM.ones(5)
    ode = observer_rhs(xh, y, u, eps, l1, l2)
    ts = np.linspace(0, 2, 41)
    F = ca.integrator("obs", "cvodes", {"x": xh, "t": t, "ode": ode}, 0.0, ts, {"reltol": 1e-12, "abstol": 1e-14})
    xh0 = np.zeros(10)
    X = np.array(F(x0=xh0)["xf"]).T
    x_true = np.column_stack([np.sin(2 * ts)] * 5 + [2 * np.cos(2 * ts)] * 5)
    e = x_true - X
    A_L = np.array([[l1 / eps, 1.0], [l2 / eps**2, 0.0]])
    e0 = np.array([0.0, 2.0])  # joint 1: x(0) - x_hat(0)
    pred = np.array([expm(A_L * tt) @ e0 for tt in ts])
    np.testing.assert_allclose(e[:, [0, 5]], pred, atol=1e-9)
    rate = np.linalg.eigvals(A_L).real.max()
    assert rate == pytest.approx(-6.0 / eps)  # the slower observer pole -6 scaled by 1/eps
    assert des.eps0 == 0.5  # exact: the number read from the shipped design file


def test_determinism_and_seeded_plants():
    sc = load_scenario("nominal", ["plant.parameters=sampled", "plant.seed=3", "horizon=2.0"])
    a, b = simulate(scenario=sc), simulate(scenario=sc)
    np.testing.assert_array_equal(a.q, b.q)  # exact: determinism is the point (same process, same inputs)
    timings = {"wall_time": 0, "integration_time": 0}
    assert dict(a.metrics) | timings == dict(b.metrics) | timings
    c = simulate(scenario=load_scenario("nominal", ["plant.parameters=sampled", "plant.seed=4", "horizon=2.0"]))
    assert not np.array_equal(a.q, c.q)


def test_result_round_trip_and_atomic_files(paper_run, tmp_path):
    out = tmp_path / "run.nc"
    paths = paper_run.to_netcdf(out)
    assert [p.name for p in paths] == ["run.nc", "run.nc.metrics.json"]
    assert not list(tmp_path.glob(".*tmp"))
    back = load_result(out)
    np.testing.assert_array_equal(back.q, paper_run.q)  # exact: float64 is stored losslessly
    np.testing.assert_array_equal(back.eps, paper_run.eps)
    assert back.switches == paper_run.switches and back.metrics["n_switches"] == len(paper_run.switches)
    # Another engine reads the file back: netCDF4-python (the Unidata C library) through xarray.
    import netCDF4
    import xarray as xr

    ds = xr.load_dataset(out, engine="netcdf4")
    assert ds["tau"].attrs["units"] == "N m" and "long_name" in ds["x1"].attrs and ds["time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["q"].values, paper_run.q)  # exact: lossless compression
    assert ds.attrs["scenario"] == paper_run.scenario and ds.sizes["switch"] == len(paper_run.switches)
    with netCDF4.Dataset(out) as nc:
        assert nc.data_model == "NETCDF4"
        filt = nc["q"].filters()
        assert filt["zlib"] and filt["shuffle"]  # compressed
    raw = sum(np.asarray(getattr(paper_run, k)).nbytes for k in ("q", "qd", "q_d", "qd_d", "x1", "x2", "x_hat", "u",
                                                                  "tau", "eps", "theta", "T", "rho", "friction"))
    assert out.stat().st_size < 0.7 * raw  # compressed: well below the raw bytes of the series
    assert json.loads((tmp_path / "run.nc.metrics.json").read_text())["n_switches"] == len(paper_run.switches)


def test_torque_limits_hold_and_the_tracking_supervisor_sees_the_fault():
    sc = load_scenario("clinical")
    r = simulate(scenario=sc)
    lim = np.array(sc.torque_limits)
    assert (np.abs(r.tau) <= lim + 1e-9).all()
    est = dataclasses.replace(sc, supervisor=dataclasses.replace(sc.supervisor, kind="estimation", bound=None,
                                                                     eps_min=0.0))  # fmt: skip
    r2 = simulate(scenario=est)
    assert r.metrics["faults"][0]["switches_after"] > 0 and r2.metrics["faults"][0]["switches_after"] == 0
    assert r.metrics["faults"][0]["max_x1_after"] < r2.metrics["faults"][0]["max_x1_after"]
    assert (r.eps >= sc.supervisor.eps_min).all()


def test_minimum_jerk_reference_derivatives():
    ref = load_scenario("clinical").reference
    t = np.linspace(0, 8, 1601)
    q, qd, qdd = reference_values(ref, t)
    h = 1e-6
    np.testing.assert_allclose((reference_values(ref, t + h)[0] - reference_values(ref, t - h)[0]) / (2 * h), qd,
                               atol=1e-7)  # fmt: skip
    np.testing.assert_allclose(q[0], ref.waypoints[0]) and np.testing.assert_allclose(q[600], ref.waypoints[1])
    assert np.abs(qd[[0, 600, 800, 1400]]).max() < 1e-12 and np.abs(qdd[[0, 600, 1400]]).max() < 1e-9


def test_a_blow_up_raises_with_time_and_state(monkeypatch):
    from exo_design.sim import hybrid as sim_module

    # Initial states beyond the documented limits are refused on load (exit 2), so the blow-up test
    # lowers the blow-up threshold below the scenario's own initial state instead.
    with pytest.raises(ConfigError, match=r"initial\.qd"):
        load_scenario("nominal", ["initial.qd=[1e7, 0, 0, 0, 0]"])
    monkeypatch.setattr(sim_module, "_BLOWUP", 1.0)
    with pytest.raises(SimulationError) as info:
        simulate(scenario=load_scenario("nominal", ["initial.qd=[3.0, 0, 0, 0, 0]", "horizon=1.0"]))
    # exact: the refusal happens at the initial time, t = 0 itself
    assert info.value.time == 0.0 and len(info.value.state) == 22 and "blow-up" in str(info.value)



def test_an_integrator_failure_becomes_a_simulation_error(monkeypatch):
    from exo_design.sim import hybrid as sim_module

    def failing(self, k, x0, p):  # the integrator's call on numpy memory raises what casadi raises
        raise RuntimeError('Error in Function::call for \'window\'\nCVode returned "CV_CONV_FAILURE".')

    monkeypatch.setattr(sim_module._Integrators, "run", failing)
    with pytest.raises(SimulationError) as info:
        simulate(scenario=load_scenario("nominal", ["horizon=1.0"]))
    # exact: the failing window starts at t = 0 itself
    assert info.value.time == 0.0 and "CV_CONV_FAILURE" in str(info.value) and len(info.value.state) == 22



def test_cli_simulate_plot_and_errors(tmp_path):
    out = tmp_path / "run.nc"
    r = _cli("simulate", "nominal", "--set", "horizon=1.0", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "max ||x1||" in r.stdout and out.exists()
    figs = tmp_path / "figs"
    r = _cli("plot", str(out), "--out", str(figs))
    assert r.returncode == 0 and len(list(figs.glob("*.png"))) == 14 and len(list(figs.glob("*.pdf"))) == 14
    r = _cli("simulate", "nominal", "--set", "initial.qd=[1e7, 0, 0, 0, 0]", "--quiet")
    assert r.returncode == 2 and "initial.qd" in r.stderr and "Traceback" not in r.stderr
    r = _cli("plot", str(tmp_path / "nothing.nc"), "--out", str(figs))
    assert r.returncode == 2 and "no such file" in r.stderr


BAD = {
    "horizon <= 0": ("horizon=0", "horizon"),
    "unknown plant form": ("plant.form=ideal", "plant.form"),
    "unknown parameters": ("plant.parameters=best", "plant.parameters"),
    "negative seed": ("plant.seed=-1", "plant.seed"),
    "unknown constant override": ("plant.overrides={I99 = 1.0}", "plant.overrides.I99"),
    "nan override": ("plant.overrides={I13 = nan}", "plant.overrides.I13"),
    "unknown reference kind": ("reference.kind=spline", "reference.kind"),
    "wrong amplitude length": ("reference.amplitude=[1, 2]", "reference.amplitude"),
    "initial q not a number": ('initial.q=[0, 1, 2, 3, "x"]', "initial.q"),
    "unknown supervisor": ("supervisor.kind=oracle", "supervisor.kind"),
    "adaptation not a boolean": ("supervisor.adaptation=1", "supervisor.adaptation"),
    "negative dead zone": ("supervisor.dead_zone=-1", "supervisor.dead_zone"),
    "tracking option on estimation": ("supervisor.eps_min=0.1", "supervisor.eps_min"),
    "unknown top-level key": ("speed=2", "speed"),
    "unknown section key": ("solver.method=rk4", "solver.method"),
    "non-positive tolerance": ("solver.reltol=0", "solver.reltol"),
    "torque limit <= 0": ("limits.torque=[1, 1, 0, 1, 1]", "limits.torque"),
    "output_dt > horizon": ("output_dt=100", "output_dt"),
    "unknown design": ("design=nope", "nope"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_invalid_scenario_field_exits_2_naming_it(case):
    override, field = BAD[case]
    r = cli_here("simulate", "paper", "--set", override, "--quiet")
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert field in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_invalid_faults_exit_2(tmp_path):
    text = load_scenario("paper").source
    assert text == "paper"
    from importlib import resources

    base = resources.files("exo_design.data").joinpath("scenarios", "paper.toml").read_text()
    for bad, field in ((base.replace("rho = 1.2", "rho = -1.2"), "fault[2].rho"),
                       (base.replace("v_s = 0.01", "v_s = 0.0"), "fault[1].v_s"),
                       (base.replace('kind = "friction"', 'kind = "backlash"'), "fault[1].kind"),
                       (base.replace("time = 4.0\nkind = \"friction\"", "time = 40.0\nkind = \"friction\""), "fault")):  # fmt: skip
        f = tmp_path / "s.toml"
        f.write_text(bad)
        r = cli_here("simulate", str(f), "--quiet")
        assert r.returncode == 2 and field in r.stderr, (field, r.stderr)


def test_claims_verdicts_follow_from_the_measurements(paper_run, fixed_run, tmp_path):
    from exo_design.report.claims import claims_table, evaluate_claims

    claims = evaluate_claims(paper_run, fixed_run)
    by = {c.claim: c for c in claims}
    assert len(claims) == 8 and all(c.verdict in ("reproduced", "not reproduced") for c in claims)
    nx1 = np.linalg.norm(paper_run.x1, axis=1)
    # "accommodated": ||x1|| stays below the bound from some t <= 3.5 s until the fault at 4 s.
    pre = paper_run.t < 4.0
    above = paper_run.t[pre][nx1[pre] >= BOUND]
    settled = None if nx1[pre][-1] >= BOUND else (above[-1] if above.size else 0.0)
    assert (by["uncertainties accommodated"].verdict == "reproduced") == (settled is not None and settled <= 3.5)
    after = paper_run.metrics["faults"][0]["switches_after"]
    assert (by["eps re-adjusted after the fault"].verdict == "reproduced") == (after > 0)
    assert (by["the 0.1 mm bound kept"].verdict == "reproduced") == (paper_run.metrics["max_x1_last_5s"] <= BOUND)
    # "the final eps certified": the run ends at an eps of the switching sequence; the certificate's LMI evidence
    # at that eps, re-checked here by eigenvalues, or Lemma 1's eps* above it, is what certifies it.
    from exo_design.design.lmi import check_evidence

    des = load_scenario("paper").design
    cert = certify(des)
    final = paper_run.eps[-1]
    entry = next((e for e in cert["lmi"]["evidence"] if abs(e["eps"] - final) <= 1e-9 * final), None)
    g = cert["gains"]
    by_lmi = entry is not None and check_evidence(
        entry["P"], [m["t"] for m in entry["multipliers"]], [m["lambda"] for m in entry["multipliers"]],
        k=(g["k1"], g["k2"]), l=(g["l1"], g["l2"]), c=des.c, rho_min=des.rho_min, rho_max=des.rho_max,
        eps=entry["eps"])[0]  # fmt: skip
    assert set(paper_run.metrics["final_eps_certified_by"]) == ({"lmi"} if by_lmi else set()) | (
        {"lemma1"} if final < cert.eps_star else set())
    holds = paper_run.metrics["premises"]["holds"]
    assert (by["Assumption 1 holds on the paper's experiment"].verdict == "reproduced") == holds
    # the design decides by lmi, and a certificate whose premises the run violates certifies nothing about it
    assert (by["the final eps certified (Theorem 1)"].verdict == "reproduced") == (by_lmi and holds)
    assert not holds  # measured: the paper's run breaks c = v = 0.5 (peaking, friction, the fault)
    assert final == pytest.approx(0.125, rel=1e-9) and by_lmi and final > cert.eps_star  # the shipped run: LMI only
    degraded = fixed_run.metrics["max_x1_last_5s"] > paper_run.metrics["max_x1_last_5s"]
    assert (by["degraded tracking without adaptation (Fig. 16)"].verdict == "reproduced") == degraded
    assert "| claim |" in claims_table(claims)
    r = _cli("claims", "--json", str(tmp_path / "claims.json"))
    assert r.returncode == 0 and len(json.loads((tmp_path / "claims.json").read_text())) == 8


def test_plant_and_controller_default_to_full_and_paper(tmp_path):
    from importlib import resources

    text = resources.files("exo_design.data").joinpath("scenarios", "nominal.toml").read_text()
    text = text.replace('[plant]\nform = "full"\nparameters = "nominal"\n', "").replace('[controller]\nform = "paper"\n', "")
    assert "[plant]" not in text and "[controller]" not in text
    f = tmp_path / "minimal.toml"
    f.write_text(text)
    sc = load_scenario(f)
    assert sc.plant_form == "full" and sc.controller_form == "paper" and sc.plant_parameters == "nominal"


def test_parametric_plant_loop_equals_the_baked_one_and_is_shared():
    from exo_design.sim import hybrid

    sc = load_scenario("nominal", ["horizon=2.0"])
    baked = simulate(scenario=sc)
    param = simulate(scenario=sc, parametric_plant=True)
    np.testing.assert_allclose(param.q, baked.q, atol=1e-7)  # the same loop to the integrator's accuracy
    before = len(hybrid._loops)
    for seed in (11, 12, 13):
        simulate(scenario=load_scenario("nominal", ["horizon=0.5", "plant.parameters=sampled", f"plant.seed={seed}"]))
    assert len(hybrid._loops) - before <= 1  # one compiled loop serves every sampled plant


def test_a_run_that_starts_exactly_on_its_held_reference_integrates(tmp_path):
    """x1 = x1_hat = 0 at t = 0: the supervisor's ||.|| must have a finite Jacobian there (casadi's norm_2 gives
    0/0 and CVODES' Newton iteration failed at t = 0). The arm, exactly compensated, then stays on its reference."""
    from exo_design.sim import simulate
    from exo_design.sim.scenario import load_scenario

    p = tmp_path / "hold.toml"
    p.write_text('design = "paper"\nhorizon = 1.0\n[reference]\nkind = "hold"\nq = [0.0, 0.3, 0.6, 0.0, 0.0]\n'
                 '[initial]\nq = [0.0, 0.3, 0.6, 0.0, 0.0]\n[supervisor]\nkind = "tracking"\nadaptation = true\n'
                 'bound = 0.02\neps_min = 0.01\n')  # fmt: skip
    run = simulate(scenario=load_scenario(p), compile_c=False)
    assert np.abs(run.x1).max() < 1e-12 and run.t[-1] == pytest.approx(1.0)
