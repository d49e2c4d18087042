"""The control laws of exo_design.control beside the paper's: checked against Pinocchio, against their theory and
against their own C.

* computed torque and PD with gravity compensation at random states against Pinocchio's ``rnea`` and
  ``computeGeneralizedGravity`` on the shipped arm written to URDF (1e-9);
* the Slotine-Li regressor of the arm against Pinocchio's ``computeJointTorqueRegressor``, column by column
  (Pinocchio has no (q, qd, qd_r, qdd_r) regressor; Y(q, 0, qdd_r) + (Y(q, qd + qd_r, 0) - Y(q, qd - qd_r, 0)) / 4
  is one), and the identity Y pi + k = M qdd_r + C qd_r + G against Pinocchio's CRBA, Coriolis matrix and gravity;
  on the explicit form, against its own M, C, G, with M' - 2C skew-symmetric;
* sliding mode's layer: a loop whose uncertainty sits at the reaching condition's bound, pushing s outward, stays in
  |s_i| <= Phi_i after the reaching time, and |e_i| then within Phi_i / lambda_i plus its decaying excess;
* Slotine-Li's Lyapunov function s^T M s / 2 + pi~^T Gamma^-1 pi~ / 2 never increases on an exact structure whose
  parameters the controller does not know, and falls by the integral of s^T K_D s;
* every law's device step as C (casadi's CodeGenerator, strict C99) equals the in-process step to 1e-12.
"""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import casadi as ca
import numpy as np
import pinocchio as pin  # a test extra, installed by make test
import pytest
from conftest import pin_configuration, random_states

import exo_design as ex
from exo_design.control import ComputedTorque, Device, PDGravity, SlidingMode, SlotineLi, Velocity
from exo_design.model.chain import chain_of
from exo_design.model.links import load_links
from exo_design.model.regressor import regressor
from exo_design.model.urdf import write_urdf

MEASURED = Velocity("measured")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    """The shipped arm by the recursive algorithms, and Pinocchio's model of it from its URDF (the rotors'
    reflected inertia as Pinocchio's armature)."""
    model = ex.build_model("links", engine="recursive")
    chain = chain_of(model.links)
    path = write_urdf(load_links(), tmp_path_factory.mktemp("urdf") / "akb.urdf")
    pm = pin.buildModelFromUrdf(str(path))
    pm.armature = np.array([float(chain.bodies[i].motor_inertia * chain.bodies[i].gear_ratio**2)
                            for i in chain.moving])  # fmt: skip
    pm.gravity.linear = np.array([float(g) for g in chain.gravity])
    return model, chain, pm, pm.createData()


def _law_torque(law, model):
    """(q, qd, q_d, qd_d, qdd_d) -> tau of a law without states (velocity measured), as a Function."""
    n = model.n_joints
    q, qd, q_d, qd_d, qdd_d = (ca.SX.sym(s, n) for s in ("q", "qd", "q_d", "qd_d", "qdd_d"))
    out = law.continuous(q, qd, q_d, qd_d, qdd_d, ca.SX(0, 1), ca.SX(1.0), model, ca.DM(model.p))
    return ca.Function("tau", [q, qd, q_d, qd_d, qdd_d], [out.tau, out.u])


def test_computed_torque_and_pd_gravity_agree_with_pinocchio(arm):
    model, chain, pm, pd = arm
    kp, kv = (90.0, 80.0, 70.0, 60.0, 50.0), 15.0
    ct, pdg = _law_torque(ComputedTorque(MEASURED, kp=kp, kv=kv), model), _law_torque(
        PDGravity(MEASURED, kp=kp, kd=kv), model)
    rng = np.random.default_rng(7)
    worst = 0.0
    for q, qd, qdd, _ in random_states(chain, count=40, seed=3):
        q_d, qd_d = q + rng.uniform(-0.2, 0.2, 5), qd + rng.uniform(-0.5, 0.5, 5)
        e, e_dot = q_d - q, qd_d - qd
        qp = pin_configuration(pm, q)
        a = qdd + kv * e_dot + np.array(kp) * e  # the acceleration computed torque asks
        tau_ct, u_ct = (np.asarray(x).ravel() for x in ct(q, qd, q_d, qd_d, qdd))
        worst = max(worst, float(np.abs(tau_ct - pin.rnea(pm, pd, qp, qd, a)).max()))
        np.testing.assert_allclose(u_ct, qdd - a, rtol=0, atol=1e-12)  # x2' = qdd_d - qdd = u on the exact model
        tau_pd = np.asarray(pdg(q, qd, q_d, qd_d, qdd)[0]).ravel()
        g = pin.computeGeneralizedGravity(pm, pd, qp)
        worst = max(worst, float(np.abs(tau_pd - (np.array(kp) * e + kv * e_dot + g)).max()))
    assert worst < 1e-9, worst


PIN_ORDER = [0, 1, 2, 3, 4, 7, 5, 9, 8, 6]  # Pinocchio's (m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) from ours


def test_the_arms_regressor_is_pinocchios(arm):
    model, chain, pm, pd = arm
    f, pi = regressor(model)
    assert pi.size == 10 * model.n_joints
    rng = np.random.default_rng(11)
    for q, qd, qdd, _ in random_states(chain, count=25, seed=5):
        qd_r = rng.uniform(-2.0, 2.0, 5)
        qp, zero = pin_configuration(pm, q), np.zeros(5)
        Yp = (pin.computeJointTorqueRegressor(pm, pd, qp, zero, qdd)
              + (pin.computeJointTorqueRegressor(pm, pd, qp, qd + qd_r, zero)
                 - pin.computeJointTorqueRegressor(pm, pd, qp, qd - qd_r, zero)) / 4.0)  # fmt: skip
        Y, k = (np.asarray(x) for x in f(q, qd, qd_r, qdd))
        order = np.concatenate([10 * j + np.array(PIN_ORDER) for j in range(5)])
        assert np.abs(Y[:, order] - Yp).max() < 1e-12 * max(1.0, np.abs(Yp).max())
        M = pin.crba(pm, pd, qp)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(pm, pd, qp, qd)
        ref = M @ qdd + C @ qd_r + pin.computeGeneralizedGravity(pm, pd, qp)
        assert np.abs(Y @ pi + k.ravel() - ref).max() < 1e-12 * max(1.0, np.abs(ref).max())


def test_the_explicit_forms_regressor_and_skew_symmetry():
    model = ex.build_model("full")
    f, pi = regressor(model)
    assert pi.size == model.p.size
    n = model.n_joints
    q, qd = ca.SX.sym("q", n), ca.SX.sym("qd", n)
    M = model.function("inertia")(q, ca.DM(model.p))
    Mdot = ca.Function("Mdot", [q, qd], [ca.jtimes(M, q, qd)])  # dM/dt = sum_k dM/dq_k qd_k
    rng = np.random.default_rng(2)
    for _ in range(30):
        q0, qd0, qd_r, qdd_r = (rng.uniform(-2.0, 2.0, n) for _ in range(4))
        Y, k = (np.asarray(x) for x in f(q0, qd0, qd_r, qdd_r))
        ref = model.inertia(q0) @ qdd_r + model.coriolis(q0, qd0) @ qd_r + model.gravload(q0)
        assert np.abs(Y @ pi + k.ravel() - ref).max() < 1e-12 * max(1.0, np.abs(ref).max())
        N = np.asarray(Mdot(q0, qd0)) - 2.0 * model.coriolis(q0, qd0)
        assert np.abs(N + N.T).max() < 1e-12 * max(1.0, np.abs(N).max())


def test_the_table_by_either_engine_has_the_bodies_regressor_and_a_model_without_parameters_has_none(arm):
    """The links form's derivation and its recursive model share the chain, hence the regressor; a model with its
    parameters folded in and no chain is refused, naming what was expected."""
    import dataclasses

    model = arm[0]
    sym = ex.build_model("links", engine="symbolic")
    (f1, pi1), (f2, pi2) = regressor(model), regressor(sym)
    np.testing.assert_array_equal(pi1, pi2)
    x = np.random.default_rng(4).uniform(-1.0, 1.0, (4, 5))
    np.testing.assert_allclose(np.asarray(f1(*x)[0]), np.asarray(f2(*x)[0]), rtol=0, atol=1e-12)
    with pytest.raises(ex.ModelError, match=r"not linear in its constants.*expected an explicit form"):
        regressor(dataclasses.replace(model, links=None))


def _integrate(law, model, *, horizon, disturbance=None, q0, pi_true=None, plant=None, steps=4000):
    """The continuous loop of ``law`` on ``plant`` (default: the controller's model, exact), reference
    q_d = q_ref + 0.3 sin(t + phase) per joint, with an extra acceleration ``disturbance(s, t)`` on the plant.
    Returns the time grid, the states (q, qd, w) and the errors e, e_dot at every step."""
    plant = model if plant is None else plant
    n = model.n_joints
    t = ca.SX.sym("t")
    phase = np.linspace(0.2, 1.0, n) * np.pi
    base = np.array([0.0, 0.8, -1.2, 0.5, 0.3])[:n]
    q_d = base + 0.3 * ca.sin(t + phase)
    qd_d, qdd_d = 0.3 * ca.cos(t + phase), -0.3 * ca.sin(t + phase)
    nw = law.n_state(model)
    z = ca.SX.sym("z", 2 * n + nw)
    q, qd, w = z[:n], z[n : 2 * n], z[2 * n :]
    out = law.continuous(q, qd, q_d, qd_d, qdd_d, w, ca.SX(1.0), model, ca.DM(model.p))
    qdd = plant.function("fdyn")(q, qd, out.tau, ca.DM(plant.p))
    if disturbance is not None:
        qdd = qdd + disturbance(qd_d - qd + ca.DM(law.lam) * (q_d - q), t)  # delta enters x2' = qdd_d - qdd with a minus
    grid = np.linspace(0.0, horizon, steps + 1)
    F = ca.integrator("loop", "cvodes", {"x": z, "t": t, "ode": ca.vertcat(qd, qdd, out.rates)}, 0.0, grid[1:],
                      {"reltol": 1e-10, "abstol": 1e-12, "max_num_steps": 200000})  # fmt: skip
    z0 = np.concatenate([q0, np.zeros(n), law.initial(model, q0, np.zeros(2 * n))])
    Z = np.column_stack([z0, np.asarray(F(x0=z0)["xf"])]).T
    ref = ca.Function("ref", [t], [q_d, qd_d])
    Q_D = np.array([np.asarray(ref(tt)[0]).ravel() for tt in grid])
    QD_D = np.array([np.asarray(ref(tt)[1]).ravel() for tt in grid])
    return grid, Z, Q_D - Z[:, :n], QD_D - Z[:, n : 2 * n]


def test_sliding_modes_layer_holds_with_the_uncertainty_at_its_bound():
    model = ex.build_model("full")
    lam, phi, F, eta = np.array([6.0, 8.0, 10.0, 12.0, 14.0]), np.array([0.05, 0.04, 0.06, 0.05, 0.08]), 8.0, 2.0
    law = SlidingMode(MEASURED, lam=tuple(lam), k=F + eta, phi=tuple(phi))

    def push(s, t):  # |delta_i| = F, always pushing s_i away from 0 (x2' = u + delta; qdd = qdd_d - x2')
        return -F * ca.tanh(s / (1e-3 * ca.DM(phi)))

    q0 = np.array([0.05, 0.9, -1.3, 0.45, 0.25])
    t, _, e, e_dot = _integrate(law, model, horizon=4.0, disturbance=push, q0=q0)
    s = e_dot + lam * e
    t_reach = float(np.abs(s[0]).max() / eta)  # s_i s_i' <= -eta |s_i| outside the layer
    after = t >= t_reach
    assert after.sum() > 1000
    assert (np.abs(s[after]) <= phi * (1.0 + 1e-6)).all(), float((np.abs(s[after]) / phi).max())
    assert (np.abs(s[after]) >= 0.5 * phi).any()  # the bound is reached, not vacuous (s_i -> Phi F / K)
    j0 = int(np.argmax(after))
    excess = np.maximum(np.abs(e[j0]) - phi / lam, 0.0)
    bound = phi / lam + excess * np.exp(-lam * (t[after, None] - t[j0]))
    assert (np.abs(e[after]) <= bound * (1.0 + 1e-6) + 1e-9).all()
    assert (np.abs(e[-1]) >= 0.3 * phi / lam).all()  # the layer's offset shows at the end


def test_slotine_lis_lyapunov_function_never_increases():
    plant = ex.build_model("full")
    params = plant.params
    wrong = params.replace(**{name: 0.7 * v for name, v in zip(params.names, params.values, strict=True)})
    ctrl = plant.with_params(wrong)  # the controller's model: every constant 30 % low
    law = SlotineLi(MEASURED, lam=5.0, kd=20.0, gamma=0.5, bound=1.0)
    q0 = np.array([0.1, 0.9, -1.1, 0.6, 0.2])
    t, Z, e, e_dot = _integrate(law, ctrl, horizon=3.0, q0=q0, plant=plant, steps=600)
    s = e_dot + 5.0 * e
    n = 5
    pi_true, pi_nom = np.asarray(plant.p, dtype=float), np.asarray(ctrl.p, dtype=float)
    gamma = 0.5 * (pi_nom**2 + 1e-12)
    V = np.array([0.5 * s[i] @ plant.inertia(Z[i, :n]) @ s[i]
                  + 0.5 * np.sum((Z[i, 2 * n :] - pi_true) ** 2 / gamma) for i in range(len(t))])  # fmt: skip
    assert np.diff(V).max() <= 1e-7 * V[0], float(np.diff(V).max() / V[0])
    # and it falls by exactly what V' = -s^T K_D s says (trapezoid rule over the run)
    dissipated = np.trapezoid(20.0 * np.sum(s**2, axis=1), t)
    assert abs((V[0] - V[-1]) - dissipated) <= 2e-3 * dissipated, (V[0] - V[-1], dissipated)
    assert dissipated > 0.2 * V[0]
    lo, hi = pi_nom - np.abs(pi_nom), pi_nom + np.abs(pi_nom)
    assert ((Z[:, 2 * n :] >= lo - 1e-9) & (Z[:, 2 * n :] <= hi + 1e-9)).all()  # the projection's box


@pytest.mark.parametrize("law", [
    PDGravity(Velocity("filter", cutoff=120.0), kp=300.0, kd=30.0),
    ComputedTorque(Velocity("observer", poles=(-100.0, -140.0)), kp=(100.0, 90.0, 80.0, 70.0, 60.0), kv=20.0),
    SlidingMode(Velocity("filter"), lam=8.0, k=25.0, phi=0.05),
    SlotineLi(Velocity("filter"), lam=8.0, kd=15.0, gamma=0.2),
], ids=lambda law: law.name)  # fmt: skip
def test_every_laws_step_compiles_as_strict_c99_and_equals_the_casadi_step(law, tmp_path):
    from exo_design.export import generate

    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc is not None, "a C compiler is needed (Debian: build-essential)"
    model = ex.build_model("paper")
    f = law.step_function(model, Device(sample_rate=1000.0, delay=0, torque_limits=(15.0, 140.0, 35.0, 5.0, 5.0)))
    src, hdr = generate(f, 5)
    (tmp_path / "exo_controller.c").write_text(src)
    (tmp_path / "exo_controller.h").write_text(hdr)
    so = tmp_path / "libexo.so"
    c = subprocess.run([cc, *FLAGS, "-shared", "-fPIC", str(tmp_path / "exo_controller.c"), "-o", str(so)],
                       capture_output=True, text=True)  # fmt: skip
    assert c.returncode == 0, c.stderr
    lib = ctypes.CDLL(str(so))
    ns = int(f.size1_in(4))
    arr = lambda x: (ctypes.c_double * len(x))(*x)  # noqa: E731
    rng = np.random.default_rng(1)
    state = law.device_initial(model, np.array([0.0, 0.3, 0.6, 0.0, 0.0]), np.zeros(10), 1.0)
    assert state.size == ns
    for k in range(200):  # a run of its own states: the C and casadi steps side by side
        tt = 1e-3 * k
        q_d = np.array([0.0, 0.3, 0.6, 0.0, 0.0]) + 0.2 * np.sin(tt + np.arange(5))
        qd_d, qdd_d = 0.2 * np.cos(tt + np.arange(5)), -0.2 * np.sin(tt + np.arange(5))
        qm = q_d + rng.normal(0.0, 1e-3, 5)
        tau_c, nxt = (ctypes.c_double * 5)(), (ctypes.c_double * ns)()
        assert lib.exo_step(arr(qm), arr(q_d), arr(qd_d), arr(qdd_d), arr(state), tau_c, nxt) == 0
        tau, st_n, _, _ = (np.asarray(x).ravel() for x in f(qm, q_d, qd_d, qdd_d, state))
        assert np.abs(np.array(tau_c[:]) - tau).max() <= 1e-12 * max(1.0, np.abs(tau).max())
        assert np.abs(np.array(nxt[:]) - st_n).max() <= 1e-12 * max(1.0, np.abs(st_n).max())
        state = st_n
    assert np.isfinite(state).all()


def test_simulate_runs_computed_torque_as_its_closed_form_on_the_exact_model():
    """The nominal scenario with the controller's model the plant's: computed torque with kp = 25, kv = 10 and the
    true rate gives e'' + 10 e' + 25 e = 0 per joint, e(t) = (e0 + (e0' + 5 e0) t) e^{-5 t}."""
    from exo_design.sim.scenario import load_scenario

    sc = load_scenario("nominal", ["horizon=3.0", 'controller.form="full"', "solver.reltol=1e-10",
                                   "solver.abstol=1e-12"])  # fmt: skip
    r = ex.simulate(scenario=sc, law=ComputedTorque(MEASURED, kp=25.0, kv=10.0))
    e0, ed0 = r.x1[0], r.x2[0]
    closed = (e0 + (ed0 + 5.0 * e0) * r.t[:, None]) * np.exp(-5.0 * r.t[:, None])
    assert np.abs(r.x1 - closed).max() <= 1e-6 * np.abs(e0).max()
    assert np.isnan(r.delta_bound).all() and (r.eps == 0.0).all() and not r.switches
    np.testing.assert_allclose(r.x_hat, np.column_stack([r.x1, r.x2]), rtol=0, atol=1e-12)  # the record: (e, e')


@pytest.mark.parametrize("law", [
    PDGravity(Velocity("filter"), kp=300.0, kd=30.0),
    ComputedTorque(Velocity("observer"), kp=100.0, kv=20.0),
    SlidingMode(Velocity("filter"), lam=8.0, k=25.0, phi=0.05),
    SlotineLi(Velocity("filter"), lam=8.0, kd=15.0, gamma=0.2),
], ids=lambda law: law.name)  # fmt: skip
def test_the_sampled_device_runs_every_law_and_applies_its_step(law):
    """The device scenario (1 kHz, a one-sample delay, the encoder's quantum) with each baseline: the torque and
    the command the controller computes at a sample are the law's step, recomputed here from the recorded inputs
    and state."""
    from exo_design.sim.hybrid import controller_model, plant_model
    from exo_design.sim.sampled import simulate_sampled
    from exo_design.sim.scenario import load_scenario, with_design

    sc = load_scenario("device", ["horizon=0.5", "implementation.noise=0.0"])
    sc = with_design(sc, sc.design)
    cert = ex.certify(sc.design)
    trace: dict = {}
    ctrl = controller_model(sc)
    r = simulate_sampled(sc.design, sc, cert, plant_model(sc), ctrl, trace=trace, law=law)
    assert np.isfinite(r.tau).all() and np.isnan(r.delta_bound).all()
    f = law.step_function(ctrl, Device(sample_rate=1000.0, delay=1, torque_limits=sc.torque_limits))
    for k in (1, 50, 499):
        tau, _, u, _ = (np.asarray(x).ravel() for x in f(trace["q"][k], trace["q_d"][k], trace["qd_d"][k],
                                                          trace["qdd_d"][k], trace["state"][k]))  # fmt: skip
        np.testing.assert_allclose(tau, trace["tau"][k], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(u, trace["u"][k], rtol=1e-12, atol=1e-12)
