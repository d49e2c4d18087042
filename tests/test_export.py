"""`exo-design export` (issue 12): the generated C compiles strictly and equals the casadi step."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from exo_design.design.spec import load_design
from exo_design.export import _design_spec
from exo_design.model.core import build_model
from exo_design.sim import load_scenario
from exo_design.sim.hybrid import _certify, plant_model
from exo_design.sim.reference import reference_expressions
from exo_design.sim.sampled import controller_spec, plant_step_function, simulate_sampled

FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]
OPTS = ["implementation.sample_rate=1000", "implementation.delay=1"]


CASES = {  # scenario -> the export options that give the same controller
    "paper": [],
    "paper-saturated": ["--u-max", "100", "--saturate-estimates"],
}


@pytest.fixture(scope="module", params=sorted(CASES))
def library(request, tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.fail("a C compiler is needed (Debian: build-essential)")
    out = tmp_path_factory.mktemp("export")
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "export", "paper", "--out", str(out),
                        "--set", "implementation.delay=1", "--sample-rate", "1000", *CASES[request.param]],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr
    src = out / "exo_controller.c"
    assert "malloc" not in src.read_text() and "free(" not in src.read_text()  # no dynamic memory
    c = subprocess.run([cc, *FLAGS, "-c", str(src), "-o", str(out / "x.o")], capture_output=True, text=True)
    assert c.returncode == 0, c.stderr  # compiles warning-free under -Wall -Wextra -Werror
    so = out / "libexo.so"
    subprocess.run([cc, *FLAGS, "-shared", "-fPIC", str(src), "-o", str(so)], check=True)
    lib = ctypes.CDLL(str(so))
    lib.exo_step.restype = ctypes.c_int
    return lib, request.param


def _c_step(lib, ns, q, q_d, qd_d, qdd_d, state):
    arr = lambda x: (ctypes.c_double * len(x))(*x)  # noqa: E731
    tau, nxt = (ctypes.c_double * 5)(), (ctypes.c_double * ns)()
    assert lib.exo_step(arr(q), arr(q_d), arr(qd_d), arr(qdd_d), arr(state), tau, nxt) == 0
    return np.array(tau[:]), np.array(nxt[:])


def test_the_c_step_in_the_loop_equals_the_casadi_step_over_the_whole_run(library):
    """The sampled paper scenario (1 kHz, one-sample delay, 20 s), without and with anti-peaking saturation, with
    the compiled C step in the loop; at every sample the casadi step, given the same inputs, agrees to 1e-12; and
    the run equals the in-process one."""
    lib, name = library
    sc = load_scenario(name, OPTS)
    cert = _certify(sc.design)
    spec = controller_spec(sc, cert)
    opts = {"u_max": 100.0, "saturate_estimates": True} if name == "paper-saturated" else {}
    assert spec == _design_spec(load_design("paper", ["implementation.delay=1"]), cert, 1000.0, **opts)  # export's
    f = spec.step_function(build_model("paper"))
    ns = int(f.size1_in(4))
    plant = plant_step_function(sc, plant_model(sc))
    t_sym = ca.SX.sym("t")
    ref = ca.Function("ref", [t_sym], list(reference_expressions(sc.reference, t_sym)))
    trace: dict = {}
    simulate_sampled(sc.design, sc, cert, plant_model(sc), build_model("paper"), trace=trace)
    h, K = 1e-3, round(sc.horizon * 1000)
    T0 = 1.0 / (spec.law.sigma * float(cert["switching"]["eps0"]))
    q, qd = np.array(sc.q0), np.array(sc.qd0)
    state = np.concatenate([sc.x_hat0, [T0, T0], np.zeros(5)])
    in_flight = np.zeros(5)
    worst_step, worst_run = 0.0, 0.0
    for k in range(K):
        t = k * h
        rho = 1.2 if t >= 4.0 - 1e-12 else 1.0
        fric = 0.5 if t >= 4.0 - 1e-12 else 0.0
        q_d, qd_d, qdd_d = (np.asarray(x).ravel() for x in ref(t))
        tau_c, nxt_c = _c_step(lib, ns, q, q_d, qd_d, qdd_d, state)
        tau_p, nxt_p, _, _ = (np.asarray(x).ravel() for x in f(q, q_d, qd_d, qdd_d, state))
        scale_t, scale_s = 1.0 + np.abs(tau_p).max(), 1.0 + np.abs(nxt_p).max()
        worst_step = max(worst_step, np.abs(tau_c - tau_p).max() / scale_t, np.abs(nxt_c - nxt_p).max() / scale_s)
        worst_run = max(worst_run, np.abs(state - trace["state"][k]).max() / (1.0 + np.abs(trace["state"][k]).max()))
        qn, qdn = plant(q, qd, in_flight, np.full(5, rho), np.full(5, fric), 0.0)
        q, qd = np.asarray(qn).ravel(), np.asarray(qdn).ravel()
        in_flight, state = tau_c, nxt_c
    assert worst_step <= 1e-12, worst_step
    assert worst_run <= 1e-9, worst_run  # the C-in-the-loop run against simulate's mapaccum of the same step


def test_export_refuses_bad_input(tmp_path):
    for args, field in ((["--sample-rate", "0"], "--sample-rate"), (["--sample-rate", "fast"], "--sample-rate"),
                        (["--set", "implementation.delay=-1"], "implementation.delay")):  # fmt: skip
        r = subprocess.run([sys.executable, "-m", "exo_design.cli", "export", "paper", "--out", str(tmp_path / "x"),
                            *args], capture_output=True, text=True)  # fmt: skip
        assert r.returncode == 2 and field in r.stderr and r.stderr.count("\n") == 1, (args, r.stderr)
    (tmp_path / "file").write_text("x")
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "export", "paper", "--out", str(tmp_path / "file")],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and "--out" in r.stderr


def test_the_export_of_a_tuned_design_is_the_controller_its_runs_simulate():
    """A design's [controller] section (dead zone, floor of eps, tracking bound and rate, saturation) reaches the
    exported step as it reaches the simulated one: the two Controllers are equal (but the torque limits,
    which are the scenario's drives, not the controller's)."""
    import dataclasses

    from exo_design.design.certificate import certify_cached
    from exo_design.sim.scenario import with_design

    d = load_design("clinical-tuned")
    cert = certify_cached(d)
    sc = with_design(load_scenario("clinical", OPTS), d)
    sim = controller_spec(sc, cert)
    law = sim.law
    assert law.supervisor.kind == "tracking" and law.supervisor.eps_min == d.eps_min and law.saturation is not None
    assert _design_spec(d, cert, None) == dataclasses.replace(sim, device=dataclasses.replace(sim.device,
                                                                                           torque_limits=None))


def test_the_seven_joint_arm_exports_and_its_c_step_runs_the_sampled_scenario(tmp_path):
    """`export second-arm`: the controller with the arm's recursive dynamics inside compiles strictly, and in the
    sampled second-arm scenario (1 kHz, one-sample delay) the compiled step equals the casadi step to 1e-12 at
    every sample."""
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc is not None, "a C compiler is needed (Debian: build-essential)"
    out = tmp_path / "arm"
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "export", "second-arm", "--out", str(out),
                        "--set", "implementation.delay=1", "--sample-rate", "1000"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    src = out / "exo_controller.c"
    assert "#define EXO_NJ 7" in (out / "exo_controller.h").read_text()
    c = subprocess.run([cc, *FLAGS, "-c", str(src), "-o", str(out / "x.o")], capture_output=True, text=True)
    assert c.returncode == 0, c.stderr
    so = out / "libexo.so"
    subprocess.run([cc, *FLAGS, "-shared", "-fPIC", str(src), "-o", str(so)], check=True)
    lib = ctypes.CDLL(str(so))
    from exo_design.model.chain import arm_path

    design = load_design("second-arm", ["implementation.delay=1"])
    cert = _certify(design)
    arm = build_model("links", links=arm_path("second_arm"), engine="recursive")
    f = _design_spec(design, cert, 1000.0).step_function(arm)
    ns, n = int(f.size1_in(4)), 7
    sc = load_scenario("second-arm", OPTS)
    plant = plant_step_function(sc, plant_model(sc))
    t_sym = ca.SX.sym("t")
    ref = ca.Function("ref", [t_sym], list(reference_expressions(sc.reference, t_sym)))
    T0 = 1.0 / (float(cert["sigma"]) * float(cert["switching"]["eps0"]))
    q, qd = np.array(sc.q0), np.array(sc.qd0)
    state = np.concatenate([sc.x_hat0, [T0, T0], np.zeros(n)])
    in_flight = np.zeros(n)
    arr = lambda x: (ctypes.c_double * len(x))(*x)  # noqa: E731
    worst = 0.0
    for k in range(round(sc.horizon * 1000)):
        t = k * 1e-3
        fault = t >= 4.0 - 1e-12
        q_d, qd_d, qdd_d = (np.asarray(x).ravel() for x in ref(t))
        tau, nxt = (ctypes.c_double * n)(), (ctypes.c_double * ns)()
        assert lib.exo_step(arr(q), arr(q_d), arr(qd_d), arr(qdd_d), arr(state), tau, nxt) == 0
        tau_c, nxt_c = np.array(tau[:]), np.array(nxt[:])
        tau_p, nxt_p, _, _ = (np.asarray(x).ravel() for x in f(q, q_d, qd_d, qdd_d, state))
        worst = max(worst, np.abs(tau_c - tau_p).max() / (1.0 + np.abs(tau_p).max()),
                    np.abs(nxt_c - nxt_p).max() / (1.0 + np.abs(nxt_p).max()))  # fmt: skip
        qn, qdn = plant(q, qd, in_flight, np.full(n, 1.2 if fault else 1.0), np.full(n, 0.5 if fault else 0.0), 0.0)
        q, qd = np.asarray(qn).ravel(), np.asarray(qdn).ravel()
        assert np.all(np.isfinite(q)), t
        in_flight, state = tau_c, nxt_c
    assert worst <= 1e-12, worst


def test_a_design_for_n_joints_without_an_arm_is_refused_in_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "export", "paper", "--out", str(tmp_path / "x"),
                        "--set", "arm.joints=7"], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and "arm.links" in r.stderr and r.stderr.count("\n") == 1, r.stderr
