"""exo_design benchmarks: medians, each beside its baseline in the same run.

    python benchmarks/run.py [--out reports/bench.json] [--quick]

Model (issue 2):
* warm start: a new process imports exo_design and builds "full" from the disk cache; beside it
  the cold start of the same process with an empty cache (translation included).
* fdyn of "full": one call from Python, and per state in a batch of 1000; beside it
  ``sympy.lambdify(cse=True)`` of the same M, C, G with ``numpy.linalg.solve``.

Derivation (issue 3):
* "links": a new process derives the shipped 5-DOF arm from its link table with an empty cache
  (derivation, Christoffel symbols, translation) beside the warm start from the cache.
* the audit, end to end in a new process (``exo-design audit``), warm caches.

Certification (issues 4 and 11):
* eps*_LMI of "paper" (the scan and bisection of ``exo_design.design.lmi``), in-process after
  warm-up, beside the same scan with the cvxpy problem rebuilt at every eps;
* one certificate of the shipped design "paper" (both proofs, d optimised, rho interval),
  in-process after warm-up, beside the same without optimising d (d fixed at its optimum);
* ``exo-design certify paper`` end to end in a new process, beside
  ``python -c "import control, cvxpy"``;
* ``certify_many`` of 40 random designs (random poles and bounds), beside a plain loop over ``certify``.

Premises (issue 22):
* the derived premises of the clinical conditions (grid, Taylor cells, remainders), in-process, beside
  ``exo-design certify clinical-tuned`` with derived premises once they are cached (new process);
* that cached certificate, beside ``exo-design certify paper`` (assumed premises, no derivation).

Guarantee (issue 23):
* the guarantee's own SDP (the invariant ellipsoid of smallest x1 extent) over the supervisor's path of
  ``paper``, in-process, beside ``exo-design certify paper`` in a new process: what it adds to a certificate.

Simulation (issue 5):
* the ``paper`` scenario (20 s, full plant, switching and the fault), in-process after warm-up;
* beside it the same loop with eps fixed (``paper-no-adaptation``), once by exo_design and once
  written as a python-control nonlinear I/O system (its update function evaluates the package's
  plant and controller models) and simulated by ``control.input_output_response``; the ratio.

Control laws (issue 43, ``--only laws``): each baseline beside the paper's law, ``benchmarks/laws_bench.py``.

Patient (issue 33):
* ``clinical`` with a 120 kg wearer on the links (the wearer's M, C, G added to the full form, its parameters the
  compiled loop's constants), in-process after warm-up, beside the bare arm; and another wearer on the same loop.

Sampled-data loop and exported C (issue 12):
* the ``paper`` scenario sampled at 1 kHz (20 000 samples, one mapaccum of the compiled step),
  in-process, beside the continuous loop (the hybrid CVODES integration);
* the choice of integrator: 2 s of the sampled ``nominal`` scenario (no fault) by the mapaccum,
  beside the same loop with the plant integrated by one CVODES integrator reused at every sample;
* one call of the exported ``exo_step`` in C (a harness compiled with -O2 timing 200 000 calls
  by ``clock_gettime``: the median, with the 99th percentile), beside the same step as a casadi
  Function called from Python.

Command line (issue 10):
* ``exo-design simulate paper --out X.nc`` end to end in a new process with warm caches (the
  compiled models and loop, and the certificate), beside the same command with the certificate
  cache emptied before each run (the certificate recomputed, python-control imported).

Campaign (issue 7):
* runs per second of ``paper-tolerances`` (the paper scenario, 20 s each) on a LocalCluster of 1
  and of 2 worker processes, after a warm-up campaign on the same cluster; the 2-worker figure
  beside the 1-worker one (target: at least 1.7 times, and at least 4 runs per second).

Scaling with the joints (issue 24, ``--only scaling``): generated chains (``exo_design.model.examples``) of
n = 2, 3, 5, 7, 10, 14 joints, with skew axes, turned frames, full inertias and prismatic joints:
* the forward dynamics (ABA) and the inverse dynamics (RNEA) of ``exo_design.model.recursive``, generated as C
  by casadi and timed per call in a C harness (-O2, batches of 100 calls, the median of 2000 batches), beside
  Pinocchio's ``aba`` and ``rnea`` on the same URDF called from Python (the anchor; it includes the binding's
  overhead of a microsecond or so);
* one closed-loop step (the sampled controller, whose computed torque is one RNEA pass, then one classical
  Runge-Kutta step of the plant over 1 ms, four ABA passes) in C, beside the same Function in casadi's VM;
* the exported controller step (``exo_step``) of ``second-arm`` in C, beside the casadi Function from Python;
* ``exo-design simulate second-arm`` against ``simulate paper``: the integration's wall time per simulated second
  (each command's own "wall time" line, warm caches), and the whole command;
* the slopes of log(cost) against log(n) (1 is linear).

Arm from URDF (issue 15, ``--only urdf``): the seven-joint second arm built from its URDF in a new
process with an empty cache (parse, exact derivation, Christoffel C in the ring, translation to
casadi), median of three, beside a warm start; target 60 s.

Design explorer (issue 14, ``--only explore``):
* one update of the explorer (``exo_design.report.explorer``: certify the sliders' design and run
  5 s of the paper's experiment sampled at the slider's rate), over a scripted tour of 16 slider
  moves at 1 kHz with an empty certificate cache (every design new): the median and the slowest,
  beside the same updates done plainly (certify, then simulate, then matplotlib figures, in one
  process); and the median of a tour at 2 kHz (the run's cost grows with the rate).

Gain synthesis (issue 13, ``--only tune``; not in the default set: one run takes minutes):
* the shipped tune, ``exo-design tune clinical`` end to end in a new process on this machine's
  LocalCluster (the search and the held-out validation of both designs), beside the sum of its
  candidates' evaluation times (what one process would spend on the search alone), and its
  candidates per second beside the same one at a time. (A single generation on the cluster is slower
  than in process: the workers' start-up, some 10 s, is most of it.) ``--tune-repeats N`` runs it N
  times and reports the median.

Targets are printed next to the figures; nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from laws_bench import bench_laws  # noqa: E402  (benchmarks/, the script's folder, is on the path)
from premises_bench import bench_guarantee, bench_premises  # noqa: E402


def _median_time(fn, *, number: int, repeat: int) -> float:
    """Median over ``repeat`` samples of the mean time of ``number`` calls (s)."""
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return statistics.median(samples)


def _start_time(cache: str, runs: int, form: str = "full") -> float:
    code = f"import exo_design as ex; ex.build_model({form!r})"
    env = dict(os.environ, EXO_DESIGN_CACHE=cache)
    samples = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], env=env, check=True)
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def bench_start(quick: bool) -> list[dict]:
    with tempfile.TemporaryDirectory() as warm_dir:
        _start_time(warm_dir, 1)  # fill the cache
        warm = _start_time(warm_dir, 3 if quick else 7)
    cold_samples = []
    for _ in range(1 if quick else 3):
        with tempfile.TemporaryDirectory() as cold_dir:
            cold_samples.append(_start_time(cold_dir, 1))
    cold = statistics.median(cold_samples)
    return [{"name": "model start, 'full', new process", "unit": "s", "value": warm, "baseline": cold,
             "baseline_name": "cold start (empty cache)", "target": 1.0}]  # fmt: skip


def _lambdify_fdyn(model):
    import sympy as sp

    sym = model.sym
    args = list(sym.q) + list(sym.qd) + list(sym.constants)
    # Flat entry lists: lambdify then returns a tuple, whose constant entries stay scalars.
    mcg = sp.lambdify(args, list(sym.M) + list(sym.C) + list(sym.G), modules="numpy", cse=True)
    p = list(model.params.values)

    def single(q, qd, tau):
        v = np.array(mcg(*q, *qd, *p), dtype=float)
        M, C, G = v[:25].reshape(5, 5), v[25:50].reshape(5, 5), v[50:]
        return np.linalg.solve(M, tau - C @ qd - G)

    def batch(Q, QD, TAU):
        n = Q.shape[0]
        v = mcg(*Q.T, *QD.T, *p)
        flat = np.empty((n, 55))
        for k, e in enumerate(v):
            flat[:, k] = e  # broadcasts the constant entries
        M, C, G = flat[:, :25].reshape(n, 5, 5), flat[:, 25:50].reshape(n, 5, 5), flat[:, 50:]
        rhs = TAU - np.einsum("nij,nj->ni", C, QD) - G
        return np.linalg.solve(M, rhs[..., None])[..., 0]

    return single, batch


def bench_links(quick: bool) -> list[dict]:
    cold = []
    for _ in range(1 if quick else 3):
        with tempfile.TemporaryDirectory() as cold_dir:
            cold.append(_start_time(cold_dir, 1, "links"))
    with tempfile.TemporaryDirectory() as warm_dir:
        _start_time(warm_dir, 1, "links")
        warm = _start_time(warm_dir, 3 if quick else 7, "links")
        env = dict(os.environ, EXO_DESIGN_CACHE=warm_dir)
        audit = []
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "exo_design.cli", "audit"], env=env, check=True,
                           stdout=subprocess.DEVNULL)  # fmt: skip
            audit.append(time.perf_counter() - t0)
    return [
        {"name": "derive 'links' from link data, new process, cold", "unit": "s", "value": statistics.median(cold),
         "baseline": warm, "baseline_name": "warm start from the cache", "target": 60.0},
        {"name": "'links' warm start, new process", "unit": "s", "value": warm, "baseline": statistics.median(cold),
         "baseline_name": "cold derivation", "target": 1.0},
        {"name": "exo-design audit, end to end", "unit": "s", "value": statistics.median(audit),
         "baseline": statistics.median(cold), "baseline_name": "cold derivation", "target": float("inf")},
    ]  # fmt: skip


def _urdf_start(cache: str) -> float:
    """One new process building the seven-joint second arm from its URDF (s)."""
    code = ("import exo_design as ex; ex.build_model('links', links='exo_design/data/arms/second_arm.urdf', "
            "engine='symbolic')")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], env=dict(os.environ, EXO_DESIGN_CACHE=cache), check=True, cwd=REPO)
    return time.perf_counter() - t0


def bench_urdf(quick: bool) -> list[dict]:
    """Issue 15: the seven-joint arm given only as URDF, derived from a cold cache (target 60 s)."""
    cold = []
    for _ in range(1 if quick else 3):
        with tempfile.TemporaryDirectory() as cold_dir:
            cold.append(_urdf_start(cold_dir))
    with tempfile.TemporaryDirectory() as warm_dir:
        _urdf_start(warm_dir)
        warm = statistics.median(_urdf_start(warm_dir) for _ in range(3 if quick else 5))
    return [
        {"name": "derive the 7-joint URDF arm, new process, cold", "unit": "s", "value": statistics.median(cold),
         "baseline": warm, "baseline_name": "warm start from the cache", "target": 60.0},
    ]  # fmt: skip


def _random_designs(n: int, seed: int) -> list:
    from exo_design.design.spec import load_design, parse_design

    base = load_design("paper").to_dict()
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        doc = json.loads(json.dumps(base))
        doc["gains"]["controller_poles"] = sorted(rng.uniform(-6, -0.5, 2).tolist())
        doc["gains"]["observer_poles"] = sorted(rng.uniform(-20, -3, 2).tolist())
        doc["uncertainty"]["c"] = float(rng.uniform(0, 2))
        lo = float(rng.uniform(0.3, 1.0))
        doc["uncertainty"]["rho_min"], doc["uncertainty"]["rho_max"] = lo, lo + float(rng.uniform(0, 0.8))
        out.append(parse_design(doc, source="bench"))
    return out


def bench_certify(quick: bool) -> list[dict]:
    import exo_design as ex
    from exo_design.design.gains import design_gains
    from exo_design.design.lmi import problem as lmi
    from exo_design.design.spec import load_design, parse_design

    des = load_design("paper")
    ex.certify(des)
    fixed = des.to_dict()
    fixed["lyapunov"] = {"d": ex.certify(des)["d"]}
    fixed_design = parse_design(fixed, source="bench")
    reps = 5 if quick else 11
    t_opt = _median_time(lambda: ex.certify(des), number=1, repeat=reps)
    t_fix = _median_time(lambda: ex.certify(fixed_design), number=1, repeat=reps)
    g = design_gains(des)
    top = ex.certify(des)["linear_check"]["eps_max_stable"]

    def scan():
        return lmi.eps_star_lmi((g.k1, g.k2), (g.l1, g.l2), des.c, des.rho_min, des.rho_max, top)

    def scan_rebuilding():  # the same scan, the cvxpy problem built and canonicalised again at every eps
        real = lmi.solve_lmi

        def solve(*a, **kw):
            lmi._problem.cache_clear()
            return real(*a, **kw)

        lmi.solve_lmi = solve
        try:
            return scan()
        finally:
            lmi.solve_lmi = real

    t_scan = _median_time(scan, number=1, repeat=reps)
    t_rebuild = _median_time(scan_rebuilding, number=1, repeat=3 if quick else 5)
    cli, imp = [], []
    for _ in range(3 if quick else 7):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "exo_design.cli", "certify", "paper"], check=True,
                       stdout=subprocess.DEVNULL)  # fmt: skip
        cli.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import control, cvxpy"], check=True)
        imp.append(time.perf_counter() - t0)
    n = 10 if quick else 40
    designs = _random_designs(n, 3)
    t0 = time.perf_counter()
    ex.certify_many(designs)
    t_many = time.perf_counter() - t0
    t0 = time.perf_counter()
    for d in designs:
        ex.certify(d)
    t_loop = time.perf_counter() - t0
    return [
        {"name": "eps*_LMI of 'paper' (scan and bisection), in-process", "unit": "s", "value": t_scan,
         "baseline": t_rebuild, "baseline_name": "the same, the cvxpy problem rebuilt at every eps", "target": 1.0},
        {"name": "certify 'paper' (Lemma 1 and the LMI), d optimised, in-process", "unit": "ms", "value": t_opt * 1e3,
         "baseline": t_fix * 1e3, "baseline_name": "the same with d fixed at its optimum", "target": float("inf")},
        {"name": "exo-design certify paper, end to end", "unit": "s", "value": statistics.median(cli),
         "baseline": statistics.median(imp), "baseline_name": "python -c 'import control, cvxpy' alone",
         "target": 3.0},
        {"name": f"certify_many, {n} random designs, designs per second", "unit": "/s", "value": n / t_many,
         "baseline": n / t_loop, "baseline_name": "a plain loop over certify", "target": float("inf"),
         "higher_is_better": True},
    ]  # fmt: skip


def _python_control_run(horizon: float, method: str | None = None, rtol: float | None = None,
                        atol: float | None = None) -> tuple[float, float]:  # fmt: skip
    """The fixed-eps loop of paper-no-adaptation as a python-control NonlinearIOSystem.

    Returns (wall time, final ||x1||). The update function uses the package's numeric models
    (one fdyn and one M, C, G evaluation per call, a few microseconds each)."""
    import control

    import exo_design as ex
    from exo_design.sim import load_scenario
    from exo_design.sim.hybrid import controller_model, plant_model

    sc = load_scenario("paper-no-adaptation")
    cert = ex.certify(sc.design)
    g = cert["gains"]
    k1, k2, l1, l2 = g["k1"], g["k2"], g["l1"], g["l2"]
    eps = 0.5
    plant, ctrl = plant_model(sc), controller_model(sc)
    i = np.arange(1, 6)
    ph = i * np.pi / 5
    rho1, f1, vs = 1.2, 0.5, 0.01

    def update(t, x, u_in, params):
        q, qd, xh1, xh2 = x[0:5], x[5:10], x[10:15], x[15:20]
        qdes, qddes, qdddes = np.sin(t + ph), np.cos(t + ph), -np.sin(t + ph)
        y = qdes - q
        u = (k1 / eps**2) * xh1 + (k2 / eps) * xh2
        qdh = qddes - xh2
        tau = ctrl.inertia(q) @ (qdddes - u) + ctrl.coriolis(q, qdh) @ qdh + ctrl.gravload(q)
        faulty = t >= 4.0
        rho = rho1 if faulty else 1.0
        tau_f = (f1 if faulty else 0.0) * np.tanh(qd / vs)
        qdd = plant.fdyn(q, qd, rho * tau - tau_f)
        e = y - xh1
        return np.concatenate([qd, qdd, xh2 - (l1 / eps) * e, u - (l2 / eps**2) * e])

    sys_ = control.nlsys(update, None, inputs=0, outputs=20, states=20, name="exoskeleton")
    T = np.linspace(0.0, horizon, int(horizon * 1000) + 1)
    x0 = np.concatenate([sc.q0, np.zeros(15)])
    t0 = time.perf_counter()
    kw: dict = {} if method is None else {"solve_ivp_method": method}
    if rtol is not None:
        kw["solve_ivp_kwargs"] = {"rtol": rtol, "atol": atol}
    resp = control.input_output_response(sys_, T, 0, x0, **kw)
    wall = time.perf_counter() - t0
    xf = resp.states[:, -1]
    return wall, float(np.linalg.norm(np.sin(horizon + ph) - xf[:5]))


def bench_simulate(quick: bool) -> list[dict]:
    from exo_design.sim import load_scenario, simulate

    sc = load_scenario("paper")
    simulate(scenario=sc)
    reps = 3 if quick else 7
    t_paper = _median_time(lambda: simulate(scenario=sc), number=1, repeat=reps)
    fixed = load_scenario("paper-no-adaptation")
    simulate(scenario=fixed)
    t_fixed = _median_time(lambda: simulate(scenario=fixed), number=1, repeat=reps)
    ours = simulate(scenario=fixed)
    our_err = float(np.linalg.norm(ours.x1[-1]))
    n = 1 if quick else 3
    rt, at = fixed.reltol, fixed.abstol
    same, same_err = zip(*[_python_control_run(fixed.horizon, "RK45", rt, at) for _ in range(n)], strict=True)
    lsoda, lsoda_err = zip(*[_python_control_run(fixed.horizon, "LSODA", rt, at) for _ in range(n)], strict=True)
    loose, loose_err = zip(*[_python_control_run(fixed.horizon) for _ in range(n)], strict=True)
    return [
        {"name": "simulate 'paper' (20 s, switching, fault)", "unit": "s", "value": t_paper, "baseline": t_fixed,
         "baseline_name": "the fixed-eps loop (paper-no-adaptation) by exo_design", "target": 0.2},
        {"name": "fixed-eps loop, 20 s: python-control at equal tolerance", "unit": "s", "value": t_fixed,
         "baseline": statistics.median(same), "target": float("inf"), "ratio_target": 20.0,
         "baseline_name": f"control.input_output_response (its default RK45) at rtol {rt:g}; final ||x1|| "
                          f"{same_err[0]:.6g} vs {our_err:.6g} rad"},
        {"name": "fixed-eps loop, 20 s: python-control, LSODA", "unit": "s", "value": t_fixed,
         "baseline": statistics.median(lsoda), "target": float("inf"),
         "baseline_name": f"the same with LSODA at rtol {rt:g} (the fastest peer); final ||x1|| {lsoda_err[0]:.6g}"},
        {"name": "fixed-eps loop, 20 s: python-control, its defaults", "unit": "s", "value": t_fixed,
         "baseline": statistics.median(loose), "target": float("inf"),
         "baseline_name": f"RK45 at scipy's rtol 1e-3 (a million times looser); final ||x1|| {loose_err[0]:.6g}"},
    ]  # fmt: skip


def bench_patient(quick: bool) -> list[dict]:
    """The clinical scenario with a wearer on the links against the bare arm, in-process after warm-up (issue 33:
    a patient adds no more than 10 %). The overhead is measured with a wearer of negligible mass (segments of
    1 mg, the same trajectory and integrator steps as the bare arm, every step of the patient's route taken);
    a 120 kg and a 45 kg wearer change the motion itself (more switches, the torque limits reached)."""
    import dataclasses

    from exo_design.sim import load_scenario, simulate

    tiny = ", ".join(f"{s} = {{ mass = 1e-6 }}" for s in ("upper_arm", "forearm", "hand"))
    light = ["patient.body_mass=70", f"patient.segments={{ {tiny} }}", "controller.fitted=false"]
    cases = {"light": light, "120": ["patient.body_mass=120"],
             "45": ["patient.body_mass=45", 'patient.sex="female"'], "shipped": []}
    scenarios = {k: load_scenario("clinical", v) for k, v in cases.items()}
    # the bare arm, and the clinical scenario as it was before issue 41 (no wearer, the reference's fixed start)
    scenarios["bare"] = dataclasses.replace(scenarios["shipped"], patient=None)
    ref = dataclasses.replace(scenarios["shipped"].reference, start="fixed")
    scenarios["before"] = dataclasses.replace(scenarios["bare"], reference=ref)
    reps = 5 if quick else 11
    for sc in scenarios.values():
        simulate(scenario=sc)
    runs: dict[str, list[float]] = {k: [] for k in scenarios}
    for _ in range(reps):  # interleaved, so that the machine's drift falls on every case alike
        for k, sc in scenarios.items():
            t0 = time.perf_counter()
            simulate(scenario=sc)
            runs[k].append(time.perf_counter() - t0)
    t = {k: statistics.median(v) for k, v in runs.items()}
    return [
        {"name": "simulate 'clinical' (8 s) with a wearer of negligible mass (the patient's route, bare motion)",
         "unit": "s", "value": t["light"], "baseline": t["bare"], "baseline_name": "the same scenario, the bare arm",
         "target": float("inf"), "ratio_target": 1 / 1.10},
        {"name": "simulate 'clinical' with a 120 kg man on the links (his motion: limits reached)", "unit": "s",
         "value": t["120"], "baseline": t["bare"], "baseline_name": "the bare arm", "target": float("inf")},
        {"name": "simulate 'clinical' with a 45 kg woman on the links", "unit": "s", "value": t["45"],
         "baseline": t["bare"], "baseline_name": "the bare arm", "target": float("inf")},
        {"name": "simulate 'clinical' as shipped (issue 41: its 75 kg man, the controller fitted to him, the measured "
                 "start)", "unit": "s", "value": t["shipped"], "baseline": t["before"],
         "baseline_name": "the scenario as before issue 41 (no wearer, the fixed start)", "target": float("inf"),
         "ratio_target": 1 / 1.10},
    ]  # fmt: skip


def _cvodes_per_sample(sc, n: int) -> float:
    """Wall time of n samples of the sampled loop with the plant integrated by one CVODES integrator reused
    at every sample (the alternative to the mapaccum that exo_design.sim.sampled uses)."""
    import casadi as ca

    from exo_design.jit import compiled
    from exo_design.model.core import build_model
    from exo_design.sim.hybrid import _certify, plant_model
    from exo_design.sim.reference import reference_expressions
    from exo_design.sim.sampled import controller_spec

    cert = _certify(sc.design)
    plant = plant_model(sc)
    ctrl = compiled(controller_spec(sc, cert).step_function(build_model("paper")))  # the law's sample on the device
    x, p = ca.SX.sym("x", 10), ca.SX.sym("p", 15)  # (q, qd); (tau, rho, friction)
    qdd = plant.function("fdyn")(x[:5], x[5:], p[5:10] * p[:5] - p[10:15] * ca.tanh(x[5:] / 0.01), ca.DM(plant.p))
    h = 1.0 / sc.implementation.sample_rate
    F = ca.integrator("F", "cvodes", {"x": x, "p": p, "ode": ca.vertcat(x[5:], qdd)}, 0.0, h,
                      {"reltol": sc.reltol, "abstol": sc.abstol})  # fmt: skip
    ts = ca.SX.sym("t")
    ref = ca.Function("ref", [ts], list(reference_expressions(sc.reference, ts)))
    T0 = 1.0 / (float(cert["sigma"]) * float(cert["switching"]["eps0"]))
    z, st = np.concatenate([sc.q0, sc.qd0]), np.concatenate([sc.x_hat0, [T0, T0]])
    t0 = time.perf_counter()
    for k in range(n):
        q_d, qd_d, qdd_d = ref(k * h)
        tau, st, _, _ = ctrl(z[:5], q_d, qd_d, qdd_d, st)
        z = np.asarray(F(x0=z, p=ca.vertcat(tau, np.ones(5), np.zeros(5)))["xf"]).ravel()
        st = np.asarray(st).ravel()
    return time.perf_counter() - t0


def bench_sampled(quick: bool) -> list[dict]:
    """The sampled-data loop (issue 12) and one step of the exported C controller."""
    import shutil
    import tempfile

    from exo_design.design.spec import load_design
    from exo_design.export import export_controller
    from exo_design.sim import load_scenario, simulate

    reps = 3 if quick else 7
    sc = load_scenario("paper", ["implementation.sample_rate=1000"])
    simulate(scenario=sc)
    t_sampled = _median_time(lambda: simulate(scenario=sc), number=1, repeat=reps)
    cont = load_scenario("paper")
    simulate(scenario=cont)
    t_cont = _median_time(lambda: simulate(scenario=cont), number=1, repeat=reps)
    out = [{"name": "simulate 'paper' sampled at 1 kHz (20 s, 20 000 samples), in-process", "unit": "s",
            "value": t_sampled, "baseline": t_cont, "baseline_name": "the continuous loop (CVODES, hybrid)",
            "target": 0.3}]  # fmt: skip
    # The choice of integrator: the mapaccum of the compiled step against CVODES reused at every sample (the
    # torque held as its parameter), both over the first 2 s (2000 samples).
    short = load_scenario("nominal", ["implementation.sample_rate=1000", "horizon=2.0"])  # no fault
    simulate(scenario=short)
    t_map = _median_time(lambda: simulate(scenario=short), number=1, repeat=reps)
    t_cvodes = _cvodes_per_sample(short, 2000)
    out.append({"name": "the sampled nominal loop, 2 s at 1 kHz: mapaccum of the compiled step", "unit": "s",
                "value": t_map, "baseline": t_cvodes, "target": float("inf"),
                "baseline_name": "CVODES reused at every sample (torque held as its parameter), a Python loop"})
    cc = shutil.which("cc")
    if cc is None:
        return out
    with tempfile.TemporaryDirectory() as tmp:
        export_controller(load_design("paper"), tmp)
        harness = Path(tmp) / "bench.c"
        n = 20000 if quick else 200000
        harness.write_text(f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "exo_controller.h"
static int cmp(const void* a, const void* b) {{
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}}
int main(void) {{
  static double dt[{n}];
  double q[5] = {{0.1, 4.0, 5.5, 5.5, 5.0}}, qd[5] = {{0.5, 0.9, 0.9, 0.5, 0.0}};
  double qv[5] = {{0.8, 0.3, -0.3, -0.8, -1.0}};
  double qa[5] = {{-0.5, -0.9, -0.9, -0.5, 0.0}}, s[EXO_NS] = {{0}}, tau[5], nx[EXO_NS];
  s[10] = s[11] = 0.013;
  for (int i = 0; i < {n}; ++i) {{
    struct timespec a, b;
    clock_gettime(CLOCK_MONOTONIC, &a);
    exo_step(q, qd, qv, qa, s, tau, nx);
    clock_gettime(CLOCK_MONOTONIC, &b);
    dt[i] = (b.tv_sec - a.tv_sec) * 1e6 + (b.tv_nsec - a.tv_nsec) * 1e-3;
    memcpy(s, nx, sizeof s);
  }}
  qsort(dt, {n}, sizeof(double), cmp);
  printf("%.6f %.6f\\n", dt[{n} / 2], dt[(int)({n} * 0.99)]);
  return 0;
}}
""")
        exe = Path(tmp) / "bench"
        subprocess.run([cc, "-std=c99", "-O2", str(harness), str(Path(tmp) / "exo_controller.c"), "-o", str(exe),
                        "-lm"], check=True)  # fmt: skip
        med, p99 = map(float, subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split())
        # Beside it: the same step through casadi from Python (the Function the C was generated from).
        from exo_design.export import _design_spec
        from exo_design.model.core import build_model
        from exo_design.sim.hybrid import _certify

        des = load_design("paper")
        f = _design_spec(des, _certify(des), None).step_function(build_model("paper"))  # the law's sample
        import casadi as ca

        args = [ca.DM(x) for x in ([0.1, 4.0, 5.5, 5.5, 5.0], [0.5, 0.9, 0.9, 0.5, 0.0], [0.8, 0.3, -0.3, -0.8, -1.0],
                                   [-0.5, -0.9, -0.9, -0.5, 0.0], [0.0] * 10 + [0.013, 0.013] + [0.0] * 5)]  # fmt: skip
        t_py = _median_time(lambda: f(*args), number=200, repeat=reps)
    out.append({"name": "one step of the exported C controller (exo_step), median", "unit": "us", "value": med,
                "baseline": t_py * 1e6, "target": 10.0,
                "baseline_name": f"the casadi Function called from Python (DM inputs); C 99th percentile {p99:.3g} us"})
    return out


def bench_simulate_cli(quick: bool) -> list[dict]:
    import shutil

    from exo_design.cache import cache_dir

    cmd = [sys.executable, "-m", "exo_design.cli", "simulate", "paper", "--quiet"]
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "x.nc")
        subprocess.run([*cmd, "--out", out], check=True, stdout=subprocess.DEVNULL)  # warm every cache
        warm, cold = [], []
        for _ in range(3 if quick else 7):
            t0 = time.perf_counter()
            subprocess.run([*cmd, "--out", out], check=True, stdout=subprocess.DEVNULL)
            warm.append(time.perf_counter() - t0)
            shutil.rmtree(cache_dir() / "certificates", ignore_errors=True)
            t0 = time.perf_counter()
            subprocess.run([*cmd, "--out", out], check=True, stdout=subprocess.DEVNULL)
            cold.append(time.perf_counter() - t0)
    return [
        {"name": "exo-design simulate paper --out X.nc, end to end", "unit": "s", "value": statistics.median(warm),
         "baseline": statistics.median(cold), "target": 1.2,
         "baseline_name": "the same with the certificate cache emptied (certificate recomputed, control imported)"},
    ]  # fmt: skip


def _campaign_rate(workers: int, runs: int) -> float:
    from dask.distributed import LocalCluster

    from exo_design.campaign import load_campaign, run_campaign

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"}) as cluster:
        with tempfile.TemporaryDirectory() as tmp:
            warm = load_campaign("paper-tolerances", [f"runs={2 * workers}", "seed=1"])
            run_campaign(warm, Path(tmp) / "warm", scheduler=cluster.scheduler_address)
            timed = load_campaign("paper-tolerances", [f"runs={runs}", "seed=2"])
            t0 = time.perf_counter()
            run_campaign(timed, Path(tmp) / "timed", scheduler=cluster.scheduler_address)
            return runs / (time.perf_counter() - t0)


def bench_campaign(quick: bool) -> list[dict]:
    runs = 16 if quick else 60
    one = _campaign_rate(1, runs)
    two = _campaign_rate(2, runs)
    return [
        {"name": "campaign paper-tolerances, runs per second, 2 workers", "unit": "/s", "value": two,
         "baseline": one, "baseline_name": "the same with 1 worker", "target": 4.0, "higher_is_better": True,
         "ratio_target": 1.7},
    ]  # fmt: skip


def bench_fdyn(quick: bool) -> list[dict]:
    import exo_design as ex

    model = ex.build_model("full")
    rng = np.random.default_rng(1)
    q, qd, tau = rng.uniform(-1, 1, (3, 5))
    Q, QD, TAU = rng.uniform(-1, 1, (3, 1000, 5))
    single, batch = _lambdify_fdyn(model)
    # Same numbers by both routes (the comparison is of equals).
    np.testing.assert_allclose(single(q, qd, tau), model.fdyn(q, qd, tau), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(batch(Q, QD, TAU), model.fdyn(Q, QD, TAU), rtol=1e-10, atol=1e-12)
    reps = 5 if quick else 15
    t_single = _median_time(lambda: model.fdyn(q, qd, tau), number=2000, repeat=reps)
    t_single_ref = _median_time(lambda: single(q, qd, tau), number=200, repeat=reps)
    t_batch = _median_time(lambda: model.fdyn(Q, QD, TAU), number=20, repeat=reps) / 1000
    t_batch_ref = _median_time(lambda: batch(Q, QD, TAU), number=5, repeat=reps) / 1000
    return [
        {"name": "fdyn 'full', one call from Python", "unit": "us", "value": t_single * 1e6,
         "baseline": t_single_ref * 1e6, "baseline_name": "sympy.lambdify(cse=True) + numpy.linalg.solve",
         "target": 30.0},
        {"name": "fdyn 'full', per state in a batch of 1000", "unit": "us", "value": t_batch * 1e6,
         "baseline": t_batch_ref * 1e6, "baseline_name": "sympy.lambdify(cse=True), vectorised + batched solve",
         "target": 5.0},
    ]  # fmt: skip


def _tune(args: list[str], out: Path) -> tuple[float, dict]:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "exo_design.cli", "tune", "clinical", "--out", str(out), "--quiet", *args],
                   check=False, capture_output=True, text=True)  # fmt: skip
    wall = time.perf_counter() - t0
    return wall, json.loads((out / "summary.json").read_text())


_TOUR = [("controller_pole_1", -2.4), ("controller_pole_2", -3.6), ("observer_pole_1", -7.0),
         ("observer_pole_2", -9.5), ("c", 0.6), ("rho", (0.7, 1.3)), ("eps0", 0.3), ("controller_pole_1", -2.8),
         ("observer_pole_1", -6.5), ("c", 0.4), ("rho", (0.85, 1.25)), ("eps0", 0.6), ("controller_pole_2", -3.2),
         ("observer_pole_2", -8.5), ("c", 0.55), ("controller_pole_1", -2.2)]  # fmt: skip


def _plain_update(ex_design: str, overrides: list[str], scenario) -> None:
    """The baseline: certify, then simulate (which certifies again through its cache), then matplotlib figures."""
    import io

    import exo_design as ex
    from exo_design.errors import SimulationError
    from exo_design.report import review_plots

    des = ex.load_design(ex_design, overrides)
    cert = ex.certify(des)
    try:
        run = ex.simulate(design=des, scenario=scenario, compile_c=False)
        fig = review_plots.fig_side_by_side({"run": run})
        fig.savefig(io.BytesIO(), format="png", dpi=80)
    except SimulationError:
        pass
    assert cert["verdict"]


def bench_explore(quick: bool) -> list[dict]:
    os.environ["EXO_DESIGN_CACHE"] = tempfile.mkdtemp(prefix="exo-explore-")  # every design new
    from exo_design.report.explorer import Explorer

    tour = _TOUR[:6] if quick else _TOUR
    e = Explorer()
    for name, value in tour:
        e.sliders[name].value = value
    times = e.timings[1:]
    plain = []  # the same slider moves (nudged: new designs), done plainly
    sc = e.scenario()
    for k, (name, value) in enumerate(tour):
        e.sliders[name].unobserve_all()
        nudge = 0.05 * (k % 2 * 2 - 1)
        e.sliders[name].value = (value[0] + nudge, value[1]) if isinstance(value, tuple) else value + nudge
        t0 = time.perf_counter()
        _plain_update(e.base_name, e.overrides(), sc)
        plain.append(time.perf_counter() - t0)
    e.close()
    e2 = Explorer()
    e2.sliders["sample_rate"].value = 2000.0
    for name, value in tour[:8]:
        e2.sliders[name].value = value
    fast2k = e2.timings[2:]
    e2.close()
    return [
        {"name": "explorer update at 1 kHz (median of the tour)", "unit": "s", "value": statistics.median(times),
         "baseline": statistics.median(plain), "baseline_name": "certify, simulate and matplotlib figures in turn",
         "target": 0.5},
        {"name": "explorer update at 1 kHz (the slowest of the tour)", "unit": "s", "value": max(times),
         "baseline": max(plain), "baseline_name": "the slowest done plainly", "target": 0.5},
        {"name": "explorer update at 2 kHz (median)", "unit": "s", "value": statistics.median(fast2k),
         "baseline": statistics.median(times), "baseline_name": "the same at 1 kHz", "target": float("inf")},
    ]  # fmt: skip


def bench_tune(quick: bool, repeats: int = 1) -> list[dict]:
    extra = ["--set", "search.maxiter=2"] if quick else []
    walls, rates, evals, work = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            wall, s = _tune(extra, Path(tmp) / f"tune{i}")
            walls.append(wall)
            rates.append(s["evaluations_per_second"])
            evals.append(s["evaluations"])
            work.append(s["candidate_seconds"])
    return [
        {"name": f"exo-design tune clinical, end to end ({int(statistics.median(evals))} candidates)", "unit": "s",
         "value": statistics.median(walls), "baseline": statistics.median(work),
         "baseline_name": "its evaluations one after another (the sum of their times)", "target": 900.0},
        {"name": "tune clinical, candidates per second, the whole search", "unit": "/s",
         "value": statistics.median(rates), "baseline": statistics.median(evals) / statistics.median(work),
         "baseline_name": "one at a time (candidates over the sum of their times)", "target": 1.0,
         "higher_is_better": True},
    ]  # fmt: skip


_C_HARNESS = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fun.h"
static int cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}
int main(void) {
  static double dt[2000];
  static const double* arg[64];
  static double* res[64];
  static long long int iw[4096];
  static double w[1 << 20];
  static double out[16][256];
INPUTS
  for (int i = 0; i < NOUT; ++i) res[i] = out[i];
  double sink = 0.0;
  for (int b = 0; b < 2000; ++b) {
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (int k = 0; k < 100; ++k) { fun(arg, res, iw, w, 0); sink += out[0][0]; }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    dt[b] = ((t1.tv_sec - t0.tv_sec) * 1e6 + (t1.tv_nsec - t0.tv_nsec) * 1e-3) / 100.0;
  }
  qsort(dt, 2000, sizeof(double), cmp);
  printf("%.6f %g\n", dt[1000], sink);
  return 0;
}
"""


def _c_per_call(f, tmp: Path, name: str, inputs: list | None = None) -> float:
    """Median wall time of one call of casadi Function ``f`` generated as C (-O2), in microseconds, at ``inputs``
    (default: seeded uniform numbers in [-1, 1])."""
    import casadi as ca
    import numpy as np

    if inputs is None:
        rng = np.random.default_rng(0)
        inputs = [rng.uniform(-1.0, 1.0, f.nnz_in(i)) for i in range(f.n_in())]
    lines = []
    for i, x in enumerate(inputs):
        vals = ", ".join(repr(float(v)) for v in np.ravel(x)) or "0.0"
        lines.append(f"  static const double in{i}[] = {{{vals}}};\n  arg[{i}] = in{i};")

    assert f.n_in() <= 16 and f.n_out() <= 16 and max(f.nnz_in(i) for i in range(f.n_in())) <= 256
    assert f.sz_iw() <= 4096 and f.sz_w() <= (1 << 20)
    g = f.wrap()  # a Function named as we ask, calling f
    g = ca.Function("fun", g.mx_in(), g.call(g.mx_in()))
    d = tmp / name
    d.mkdir()
    cg = ca.CodeGenerator("fun", {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"})
    cg.add(g.expand())
    cg.generate(str(d) + "/")
    (d / "main.c").write_text(_C_HARNESS.replace("INPUTS", "\n".join(lines)).replace("NOUT", str(f.n_out())))
    exe = d / "bench"
    subprocess.run(["cc", "-O2", "-std=c99", str(d / "main.c"), str(d / "fun.c"), "-o", str(exe), "-lm"],
                   check=True, capture_output=True)  # fmt: skip
    return float(subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()[0])


def _loop_step(model, n: int):
    """One sample of the closed loop on an n-joint arm: the sampled controller (paper's design for n joints), then
    the plant over 1 ms by the sampled loop's own Runge-Kutta steps."""
    import casadi as ca

    from exo_design.design.spec import load_design
    from exo_design.export import _design_spec
    from exo_design.sim.hybrid import _certify
    from exo_design.sim.sampled import rk4_interval

    des = load_design("paper", [f"arm.joints={n}", "implementation.delay=1"])
    ctrl = _design_spec(des, _certify(des), 1000.0).step_function(model)
    q, qd, q_d, qd_d, qdd_d = (ca.SX.sym(x, n) for x in ("q", "qd", "q_d", "qd_d", "qdd_d"))
    st = ca.SX.sym("st", ctrl.size1_in(4))
    tau, st_n, _, _ = ctrl(q, q_d, qd_d, qdd_d, st)
    fd = model.function("fdyn")
    p = ca.DM(model.p)
    qn, qdn = rk4_interval(lambda a, b: (b, fd(a, b, tau, p)), q, qd, 1e-3)  # the sampled loop's plant step
    return ca.Function("loop_step", [q, qd, q_d, qd_d, qdd_d, st], [qn, qdn, st_n])


def _wall_line(cmd: list[str]) -> tuple[float, float]:
    """(integration seconds, whole command seconds) from a simulate command's "wall time" line."""
    import re

    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    line = next(x for x in out.splitlines() if x.startswith("wall time"))
    integ = float(re.search(r"integration ([0-9.e+-]+) s", line).group(1))
    whole = float(re.search(r"the whole command ([0-9.e+-]+) s", line).group(1))
    return integ, whole


def bench_scaling(quick: bool) -> list[dict]:
    """Issue 24: the recursive dynamics over generated chains of n joints, the C step, and the 7-joint simulation."""
    import shutil

    import numpy as np
    import pinocchio as pin

    from exo_design.model.core import build_model
    from exo_design.model.examples import example_chain, slope
    from exo_design.model.urdf import write_urdf

    out: list[dict] = []
    rows = []
    reps = 3 if quick else 7
    ns = (2, 3, 5, 7, 10, 14)
    have_cc = shutil.which("cc") is not None
    with tempfile.TemporaryDirectory() as tmpd:
        tmp = Path(tmpd)
        for n in ns:
            chain = example_chain(n)
            model = build_model("links", links=chain, engine="recursive")
            urdf = write_urdf(chain, tmp / f"chain{n}.urdf")
            pm = pin.buildModelFromUrdf(str(urdf))
            pd = pm.createData()
            rng = np.random.default_rng(n)
            q, v, x = (rng.uniform(-1, 1, n) for _ in range(3))
            t_pin_aba = _median_time(lambda pm=pm, pd=pd, q=q, v=v, x=x: pin.aba(pm, pd, q, v, x), number=2000,
                                     repeat=reps)  # fmt: skip
            t_pin_rnea = _median_time(lambda pm=pm, pd=pd, q=q, v=v, x=x: pin.rnea(pm, pd, q, v, x), number=2000,
                                      repeat=reps)  # fmt: skip
            step = _loop_step(model, n)
            args = [np.full(step.size1_in(i), 0.1) for i in range(step.n_in())]
            t_vm = _median_time(lambda step=step, args=args: step(*args), number=200, repeat=reps)
            row = {"n": n, "pin_aba": t_pin_aba * 1e6, "pin_rnea": t_pin_rnea * 1e6, "step_vm": t_vm * 1e6}
            if have_cc:
                row["aba"] = _c_per_call(model.function("fdyn"), tmp, f"aba{n}")
                row["rnea"] = _c_per_call(model.function("rnea"), tmp, f"rnea{n}")
                row["step"] = _c_per_call(step, tmp, f"step{n}")
            rows.append(row)
            if have_cc:
                out.append({"name": f"ABA (fdyn) in C, n = {n}", "unit": "us", "value": row["aba"],
                            "baseline": row["pin_aba"], "target": float("inf"),
                            "baseline_name": "Pinocchio's aba from Python, same URDF"})  # fmt: skip
                out.append({"name": f"RNEA in C, n = {n}", "unit": "us", "value": row["rnea"],
                            "baseline": row["pin_rnea"], "target": float("inf"),
                            "baseline_name": "Pinocchio's rnea from Python, same URDF"})  # fmt: skip
                out.append({"name": f"closed-loop step (controller + RK4 of the plant) in C, n = {n}", "unit": "us",
                            "value": row["step"], "baseline": row["step_vm"], "target": float("inf"),
                            "baseline_name": "the same Function in casadi's VM, from Python"})  # fmt: skip
        if have_cc:
            for key, what in (("aba", "ABA in C"), ("rnea", "RNEA in C"), ("step", "the closed-loop step in C"),
                              ("pin_aba", "Pinocchio's aba")):  # fmt: skip
                out.append({"name": f"slope of log(cost) in log(n): {what}", "unit": "", "value": slope(rows, key),
                            "baseline": 1.0, "target": float("inf"),
                            "baseline_name": "linear (O(n)); a fixed cost per call lowers it"})  # fmt: skip
            # the exported 7-joint controller step, by the same harness as the paper's (bench_sampled)
            from exo_design.design.spec import load_design
            from exo_design.export import _design_spec
            from exo_design.model.chain import arm_path
            from exo_design.sim.hybrid import _certify

            des = load_design("second-arm", ["implementation.delay=1"])
            arm = build_model("links", links=arm_path("second_arm"), engine="recursive")
            f = _design_spec(des, _certify(des), 1000.0).step_function(arm)
            from exo_design.sim import load_scenario

            sc = load_scenario("second-arm")
            T0 = 1.0 / (float(_certify(des)["sigma"]) * des.eps0)
            fargs = [np.array(sc.q0), np.array(sc.q0) + 0.05, np.full(7, 0.3), np.full(7, -0.2),
                     np.concatenate([np.full(14, 0.01), [T0, T0], np.zeros(7)])]  # fmt: skip
            t_c = _c_per_call(f, tmp, "second_arm_step", fargs)
            t_py = _median_time(lambda: f(*fargs), number=200, repeat=reps)
            out.append({"name": "exported controller step of second-arm (7 joints) in C, median", "unit": "us",
                        "value": t_c, "baseline": t_py * 1e6, "target": 5.0,
                        "baseline_name": "the casadi Function called from Python"})  # fmt: skip
        # the 7-joint simulation against the paper's, each command's own timing line (warm caches)
        cmd = [sys.executable, "-m", "exo_design.cli", "simulate"]
        for name in ("paper", "second-arm"):
            _wall_line([*cmd, name, "--out", str(tmp / f"{name}.nc")])  # warm every cache
        paper, arm7 = [], []
        for _ in range(reps):
            paper.append(_wall_line([*cmd, "paper", "--out", str(tmp / "paper.nc")]))
            arm7.append(_wall_line([*cmd, "second-arm", "--out", str(tmp / "second-arm.nc")]))
    per_paper = statistics.median(p[0] for p in paper) / 20.0  # the paper scenario simulates 20 s
    per_arm = statistics.median(a[0] for a in arm7) / 10.0  # second-arm simulates 10 s
    out.append({"name": "simulate second-arm: integration per simulated second", "unit": "s", "value": per_arm,
                "baseline": per_paper, "target": 3.0 * per_paper,
                "baseline_name": "simulate paper, same run (target: 3 times it)"})  # fmt: skip
    out.append({"name": "exo-design simulate second-arm, the whole command (warm)", "unit": "s",
                "value": statistics.median(a[1] for a in arm7), "baseline": statistics.median(p[1] for p in paper),
                "target": 2.0, "baseline_name": "exo-design simulate paper"})  # fmt: skip
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=str(REPO / "reports" / "bench.json"))
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    groups = {"start": bench_start, "fdyn": bench_fdyn, "links": bench_links, "urdf": bench_urdf,
              "certify": bench_certify, "premises": bench_premises, "guarantee": bench_guarantee,
              "sampled": bench_sampled,
              "simulate": bench_simulate, "simulate_cli": bench_simulate_cli, "campaign": bench_campaign,
              "patient": bench_patient, "laws": bench_laws,
              "explore": bench_explore, "scaling": bench_scaling}  # fmt: skip
    ap.add_argument("--only", nargs="+", choices=sorted([*groups, "tune"]), help="run these groups only")
    ap.add_argument("--tune-repeats", type=int, default=1, help="runs of the shipped tune (--only tune)")
    args = ap.parse_args()
    rows = [row for name, fn in groups.items() if not args.only or name in args.only for row in fn(args.quick)]
    if args.only and "tune" in args.only:
        rows += bench_tune(args.quick, args.tune_repeats)
    print(f"{'benchmark':50s} {'median':>10s} {'baseline':>10s} {'ratio':>7s} {'target':>8s}  baseline")
    for r in rows:
        higher = r.pop("higher_is_better", False)
        r["ratio"] = r["value"] / r["baseline"] if higher else r["baseline"] / r["value"]  # > 1: better than baseline
        r["meets_target"] = r["value"] >= r["target"] if higher else r["value"] <= r["target"]
        if "ratio_target" in r:
            r["meets_ratio_target"] = r["ratio"] >= r["ratio_target"]
        sign = ">=" if higher else "<="
        target = "-" if r["target"] == float("inf") else sign + format(r["target"], "g") + r["unit"]
        print(f"{r['name']:50s} {r['value']:9.3g}{r['unit']:>1s} {r['baseline']:9.3g}{r['unit']:>1s} "
              f"{r['ratio']:6.2f}x {target:>8s}  {r['baseline_name']}")  # fmt: skip
        if r["target"] == float("inf"):
            r["target"] = None
    meta = {"python": platform.python_version(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "date": time.strftime("%Y-%m-%dT%H:%M:%S")}  # fmt: skip
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps({"meta": meta, "results": rows}, indent=2) + "\n")
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
