"""Hostile input, run as a new user would: every bad input, extreme number, unusable output path and
interrupt gives exit 2, 3 or 130 with one line on standard error (no traceback, no library warnings),
and no command reports a certificate it cannot prove (issue 10)."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest import SHIPPED_CONSTANTS

HANG = 60  # s: a guard against hangs, not a timing assertion (a refusal takes about a second)
CLI = [sys.executable, "-m", "exo_design.cli"]


def _run(args: list[str], cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "EXO_DESIGN_DEBUG"}
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=HANG, cwd=cwd, env=env)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    (d / "a_file").write_text("x")
    (d / "a_dir").mkdir()
    (d / "garbage.json").write_bytes(bytes(range(256)) * 4)
    (d / "not_json.json").write_text("{ this is not json")
    text = SHIPPED_CONSTANTS.read_text()
    start = text.index("[constants.I2]")
    end = text.index("[constants.", start + 5)
    block = text[start:end]
    bad = block.replace("value = 1.43", "value = -100.0")
    assert bad != block
    (d / "indefinite.toml").write_text(text.replace(block, bad))
    (d / "huge.toml").write_text(text.replace(block, block.replace("value = 1.43", "value = 1e308")))
    (d / "scen_missing_design.toml").write_text((Path(__file__).parents[1] / "exo_design/data/scenarios/nominal.toml")
                                                .read_text().replace('design = "paper"', 'design = "no_such.toml"'))
    (d / "camp_missing_scenario.toml").write_text('scenario = "no_such.toml"\nruns = 2\n')
    arm = (Path(__file__).parents[1] / "exo_design/data/arms/second_arm.urdf").read_text()
    (d / "huge.urdf").write_text(arm.replace('<mass value="2.2"/>', '<mass value="1e308"/>'))
    (d / "nan.urdf").write_text(arm.replace('<origin xyz="0 0 0.1" rpy="0 0 0"/>', '<origin xyz="nan 0 0.1" rpy="0 0 0"/>'))
    (d / "tiny.urdf").write_text(arm.replace('ixx="0.012"', 'ixx="1e-300"'))
    (d / "entity.urdf").write_text('<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
                                   '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>\n<robot name="&b;"><link name="x"/></robot>\n')
    return d


def _cases(f: Path) -> list[tuple[list[str], int, str]]:
    """(arguments, exit code, a text the one-line message holds)."""
    return [
        # certify: extreme numbers are refused, naming the field (eps* falls like 1/d: 1e308 would overflow).
        (["certify", "paper", "--set", "lyapunov.d=1e308"], 2, "lyapunov.d"),
        (["certify", "paper", "--set", "lyapunov.d_bounds=[1e-300, 1e300]"], 2, "lyapunov.d_bounds"),
        (["certify", "paper", "--set", "lyapunov.d=nan"], 2, "lyapunov.d"),
        (["certify", "paper", "--set", "switching.eps0=1e308"], 2, "switching.eps0"),
        (["certify", "paper", "--set", "switching.a=1.0000000000001"], 2, "switching.a"),
        (["certify", "paper", "--set", "uncertainty.c=1e308"], 2, "uncertainty.c"),
        (["certify", "paper", "--set", "uncertainty.rho_max=1e300"], 2, "uncertainty.rho_max"),
        (["certify", "paper", "--set", "check.eps=1e-300"], 2, "check.eps"),
        (["certify", "paper", "--set", "gains.controller_poles=[-1e200, -2e200]"], 2, "gains.controller_poles"),
        (["certify", "paper", "--set", "gains.k1=-1e300", "--set", "gains.k2=-5.0"], 2, "gains.k1"),
        (["certify", "paper", "--set", "about.name=1979-05-27"], 2, "TOML date 1979-05-27"),
        (["certify", "paper", "--set", "about.name=07:32:00"], 2, "TOML time"),
        # A design whose Lyapunov solution python-control cannot deliver: a failed computation, no verdict.
        (["certify", "paper", "--set", "gains.controller_poles=[[-1e-6, 1e6], [-1e-6, -1e6]]"], 3, "no verdict"),
        # unusable outputs, refused before any work
        (["certify", "paper", "--json", "/proc/no/x.json"], 2, "--json"),
        (["certify", "paper", "--json", str(f / "a_dir")], 2, "is a folder"),
        (["certify", "paper", "--json", str(f / "a_file" / "x.json")], 2, "is not a folder"),
        (["simulate", "paper", "--quiet", "--out", str(f / "a_file" / "x.nc")], 2, "--out"),
        (["simulate", "paper", "--quiet", "--out", str(f / "a_dir")], 2, "is a folder"),
        (["simulate", "paper", "--quiet", "--out", "/proc/x.nc"], 2, "cannot write into /proc"),
        (["audit", "--json", str(f / "a_file" / "a.json")], 2, "--json"),
        (["claims", "--json", str(f / "a_dir")], 2, "--json"),
        (["parameters", "--json", "/sys/x.json"], 2, "--json"),
        (["patient", "--body-mass", "70", "--json", str(f / "a_dir")], 2, "--json"),
        (["patient", "--body-mass", "1e-300"], 2, "--body-mass"),
        (["simulate", "paper", "--quiet", "--set", "patient.body_mass=1e308"], 2, "patient.body_mass"),
        (["simulate", "paper", "--quiet", "--set", "patient.stature=nan", "--set", "patient.body_mass=70"], 2,
         "patient.stature"),
        (["tables", "--out", str(f / "a_file")], 2, "--out"),
        (["plot", str(f / "a_file"), "--out", str(f / "a_file")], 2, "--out"),
        # unreadable or foreign inputs
        (["verify", str(f / "a_dir")], 2, "is a directory"),
        (["verify", str(f / "garbage.json")], 2, "not UTF-8"),
        (["verify", str(f / "not_json.json")], 2, "not valid JSON"),
        (["verify", "/proc/self/mem"], 2, "cannot be read"),
        (["certify", "/dev/null"], 2, "not a regular file"),
        (["simulate", str(f / "a_dir"), "--quiet"], 2, "not a regular file"),
        (["plot", str(f / "garbage.json"), "--out", str(f / "figs")], 2, "not an exo_design result"),
        (["tables", "--grid", "0", "--out", str(f / "t")], 2, "--grid"),
        # simulate: limits on the horizon, the samples, the solver; the model; outer files named
        (["simulate", "paper", "--quiet", "--set", "horizon=1e308"], 2, "horizon"),
        (["simulate", "paper", "--quiet", "--set", "horizon=1e6"], 2, "horizon"),
        (["simulate", "paper", "--quiet", "--set", "solver.window=1e-300"], 2, "solver.window"),
        (["simulate", "paper", "--quiet", "--set", "output_dt=1e-9"], 2, "output_dt"),
        (["simulate", "paper", "--quiet", "--set", "horizon=3600", "--set", "output_dt=1e-5"], 2, "output_dt"),
        (["simulate", "paper", "--quiet", "--set", "initial.q=1e308"], 2, "initial.q"),
        (["simulate", "paper", "--quiet", "--set", "fault=[]", "--set", "supervisor.eps=1e-300"], 2, "supervisor.eps"),
        (["simulate", "paper", "--quiet", "--set", "plant.overrides={I2 = -100.0}"], 2, "I2 = -100"),
        (["simulate", "paper", "--quiet", "--set", 'design="nope"'], 2, "paper: design: names a design"),
        (["simulate", str(f / "scen_missing_design.toml"), "--quiet"], 2, "scen_missing_design.toml: design"),
        (["simulate", "paper", "--quiet", "--set", "solver.max_switches=0"], 3, "max_switches"),
        (["model", "full", "--params", str(f / "indefinite.toml")], 2, "I2 = -100"),
        (["model", "full", "--params", str(f / "huge.toml")], 2, "constants.I2.value"),
        # campaigns: sizes, workers, schedulers, outer files
        (["campaign", "paper-tolerances", "--out", str(f / "c1"), "--set", "runs=1e12"], 2, "runs"),
        (["campaign", "paper-tolerances", "--out", str(f / "c1"), "--set", "runs=1000000000000"], 2, "runs"),
        (["campaign", "paper-tolerances", "--out", str(f / "c1"), "--workers", "-1", "--set", "runs=2"], 2,
         "--workers"),
        (["campaign", "paper-tolerances", "--out", str(f / "c1"), "--scheduler", "notaurl", "--set", "runs=2"], 2,
         "--scheduler"),
        (["campaign", "paper-tolerances", "--out", str(f / "c1"), "--scheduler", "tcp://127.0.0.1:9", "--set",
          "runs=2", "--quiet"], 2, "no Dask scheduler answered"),
        (["campaign", "paper-tolerances", "--out", str(f / "a_file"), "--set", "runs=2"], 2, "--out"),
        (["campaign", "paper-tolerances", "--out", str(f / "c1"), "--set", "vary.initial_q=1e308"], 2,
         "vary.initial_q"),
        (["campaign", str(f / "camp_missing_scenario.toml"), "--out", str(f / "c1")], 2,
         "camp_missing_scenario.toml: scenario"),
        # requirements, check and tune (issue 13)
        (["check", "clinical", "paper", "--runs", "1e308"], 2, "--runs"),
        (["check", "clinical", "paper", "--runs", "0"], 2, "--runs"),
        (["check", "clinical", "paper", "--seed", "-1"], 2, "--seed"),
        (["check", "clinical", "paper", "--workers", "99", "--runs", "1"], 2, "--workers"),
        (["check", "clinical", "paper", "--runs", "1", "--json", str(f / "a_dir")], 2, "--json"),
        (["check", "no_such_requirements", "paper"], 2, "no_such_requirements"),
        (["check", str(f / "garbage.json"), "paper"], 2, "not UTF-8"),
        (["check", "clinical", "no_such_design"], 2, "no_such_design"),
        (["tune", "clinical", "--out", str(f / "a_file")], 2, "--out"),
        (["tune", "clinical", "--out", "/proc/t"], 2, "--out"),
        (["tune", "clinical", "--out", str(f / "t1"), "--set", "search.maxiter=1e308"], 2, "search.maxiter"),
        (["tune", "clinical", "--out", str(f / "t1"), "--set", "search.margin=nan"], 2, "search.margin"),
        (["tune", "clinical", "--out", str(f / "t1"), "--set", "pass_fraction=2"], 2, "pass_fraction"),
        (["tune", "clinical", "--out", str(f / "t1"), "--workers", "-1"], 2, "--workers"),
        # arms from URDF (issue 15): extreme numbers, entities, unusable files, an n the design does not have
        (["model", "links", "--links", str(f / "huge.urdf")], 2, "mass"),
        (["model", "links", "--links", str(f / "nan.urdf")], 2, "joint 'shoulder_yaw'"),
        (["model", "links", "--links", str(f / "tiny.urdf")], 2, "not positive definite"),
        (["model", "links", "--links", str(f / "entity.urdf")], 2, "no joint moves"),
        (["model", "links", "--links", str(f / "a_dir") + ".urdf"], 2, "cannot be read"),
        (["model", "links", "--links", "/proc/self/mem.urdf"], 2, "cannot be read"),
        (["links", "export", "--urdf", str(f / "a_dir")], 2, "--urdf"),
        (["links", "export", "--urdf", "/proc/x.urdf"], 2, "--urdf"),
        (["certify", "paper", "--set", "arm.joints=1e308"], 2, "arm.joints"),
        (["certify", "paper", "--set", "arm.joints=0"], 2, "arm.joints"),
        (["certify", "paper", "--set", 'arm.links="no_such.urdf"'], 2, "arm.links"),
        (["simulate", "paper", "--quiet", "--set", "design=\"second-arm\""], 2, "design"),
        (["simulate", "second-arm", "--quiet", "--set", "controller.perturb={mass = 1e308}"], 2,
         "controller.perturb.mass"),
        (["export", "paper", "--set", "arm.joints=7", "--out", str(f / "x")], 2, "arm.links"),
    ]  # fmt: skip


def test_every_hostile_input_gives_one_line_and_a_documented_exit_code(files):
    cases = _cases(files)
    with ThreadPoolExecutor(max_workers=3) as pool:
        results = list(pool.map(lambda c: _run(c[0]), cases))
    problems = []
    for (args, code, text), r in zip(cases, results, strict=True):
        lines = [x for x in r.stderr.splitlines() if x.strip()]
        if r.returncode != code or len(lines) != 1 or text not in r.stderr or "Traceback" in r.stderr:
            problems.append(f"{args}: exit {r.returncode} (expected {code}), stderr {r.stderr!r}")
    assert not problems, "\n".join(problems)


def test_a_closed_stdout_is_one_line_not_a_broken_pipe():
    r = subprocess.run(f"{sys.executable} -m exo_design.cli audit | head -1", shell=True, capture_output=True,
                       text=True, timeout=HANG)  # fmt: skip
    assert r.stdout.startswith("audit of the model forms")
    assert "Traceback" not in r.stderr and "BrokenPipeError" not in r.stderr
    assert len(r.stderr.strip().splitlines()) <= 1  # the reader may also close only after the last line


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_exits_130_and_leaves_nothing_half_written(sig, tmp_path):
    out = tmp_path / "run.nc"
    # The command as a terminal starts it, whatever this suite was started from: a shell without job control starts
    # a background job (`make test &`) with SIGINT ignored, every process below it inherits that, and the command
    # rightly leaves an ignored signal ignored (exo_design.signals.install).
    p = subprocess.Popen([*CLI, "simulate", "paper", "--quiet", "--set", "horizon=3600", "--set", "output_dt=0.01",
                          "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    time.sleep(3.0)  # well into the integration (some 12 s of it here), past the imports
    p.send_signal(sig)
    _, err = p.communicate(timeout=HANG)
    assert p.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # no result, no metrics, no hidden temporary file


def test_no_input_certifies_without_a_confirmed_finite_eps_star():
    """The certificate's verdict needs eps* finite, positive, and confirmed by the closed form and by
    float64 eigenvalues of T(eps); at the edges of the documented ranges the verdicts stay proofs."""
    import numpy as np

    from exo_design.design.certificate import certify
    from exo_design.design.gains import design_gains
    from exo_design.design.lemma1 import solve_lyapunov, t_matrix
    from exo_design.design.lmi import closed_loop
    from exo_design.design.spec import load_design

    edges = ["lyapunov.d=1e9", "lyapunov.d=1e-9", "lyapunov.d_bounds=[1e-9, 1e9]", "uncertainty.c=1e6",
             "uncertainty.rho_max=1e3", "uncertainty.rho_min=1e-6", "gains.controller_poles=[-1e-6, -2e-6]",
             "gains.observer_poles=[-1e6, -1e6]", "switching.eps0=1e-6", "switching.a=1e6"]  # fmt: skip
    for override in edges:
        des = load_design("paper", [override])
        cert = certify(des)
        if cert.certified:
            e = cert.eps_star
            assert 0 < e < float("inf"), override
            ly = solve_lyapunov(design_gains(des))
            for frac in (1e-3, 0.5, 0.999):
                ev = np.linalg.eigvalsh(t_matrix(frac * e, cert["d"], cert["worst_c"], cert["worst_rho"], ly))
                assert ev.min() > 0, override
        # The LMI's evidence implies that the loop without delta is stable at both rho vertices.
        g = design_gains(des)
        for entry in cert["lmi"]["evidence"]:
            for rho in (des.rho_min, des.rho_max):
                A = closed_loop((g.k1, g.k2), (g.l1, g.l2), rho, entry["eps"])
                assert np.linalg.eigvals(A).real.max() < 0, override


def test_verify_refuses_non_finite_and_inconsistent_certificates(tmp_path):
    from exo_design import ConfigError
    from exo_design.design.certificate import certify_cached, verify

    good = json.loads(certify_cached("paper").to_json())
    path = tmp_path / "c.json"
    path.write_text(json.dumps(good))
    assert verify(path) == []
    for mutate, expect in [
        (lambda d: d.update(eps_star=float("inf")), "Infinity"),
        (lambda d: d["norms"].update(P_K=float("nan")), "NaN"),
    ]:
        d = json.loads(json.dumps(good))
        mutate(d)
        path.write_text(json.dumps(d))  # Python writes Infinity and NaN, which JSON does not have
        with pytest.raises(ConfigError, match=expect):
            verify(path)
    d = json.loads(json.dumps(good))
    d["input_sha256"] = hashlib.sha256(b"another file").hexdigest()
    path.write_text(json.dumps(d))
    assert any(x.startswith("input_sha256") for x in verify(path))
    d = json.loads(json.dumps(good))
    d["input"]["text"] = d["input"]["text"].replace("c = 0.5", "c = 0.7")
    d["input_sha256"] = hashlib.sha256(d["input"]["text"].encode()).hexdigest()
    path.write_text(json.dumps(d))
    assert any(x.startswith("design: differs") for x in verify(path))
    d = json.loads(json.dumps(good))
    d["verdict"], d["eps_star"] = "certified", None
    path.write_text(json.dumps(d))
    assert any("verdict" in x for x in verify(path))


def test_a_resumed_campaign_refuses_rows_of_another_effective_campaign(tmp_path):
    from exo_design import ConfigError
    from exo_design.campaign import check_resumable, load_campaign, run_campaign

    text = 'scenario = "nominal"\nscenario_set = ["horizon=0.5"]\nruns = 2\nseed = 3\n[vary]\ninitial_q = 0.1\n'
    f = tmp_path / "c.toml"
    f.write_text(text)
    out = tmp_path / "out"
    rows = run_campaign(load_campaign(f), out, workers=0)
    assert all(r["status"] == "ok" for r in rows)
    check_resumable(load_campaign(f, ["runs=3"]), out)  # more runs of the same campaign: resumable
    for override in ("seed=7", "vary.initial_q=0.2", 'scenario_set=["horizon=0.6"]'):
        with pytest.raises(ConfigError, match="another campaign"):
            run_campaign(load_campaign(f, [override]), out, workers=0)
    # The same campaign resumes without redoing a row.
    again = run_campaign(load_campaign(f, ["runs=3"]), out, workers=0)
    assert again[:2] == rows and len(again) == 3  # exact: the first two rows are read back, not recomputed


def test_a_campaign_where_every_run_fails_writes_json_and_exits_3(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text('design = "paper"\nhorizon = 0.5\n[reference]\nkind = "hold"\nq = 0.0\n[initial]\n'
                    'q = [0.0, 4.0, 5.5, 5.5, 5.0]\n'
                    '[supervisor]\nkind = "estimation"\n[solver]\nmax_switches = 0\n')  # fmt: skip
    camp = tmp_path / "c.toml"
    camp.write_text('scenario = "s.toml"\nruns = 2\n[vary]\ninitial_q = 0.5\n')
    r = _run(["campaign", str(camp), "--out", str(tmp_path / "out"), "--workers", "0", "--quiet"])
    assert r.returncode == 3 and "every one of the 2 runs failed" in r.stderr and len(r.stderr.splitlines()) == 1
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["failed"] == 2 and summary["eps_star"] is None and summary["eps_reached"] is None


def test_a_scenario_design_path_is_relative_to_the_scenario_only(tmp_path, monkeypatch):
    from exo_design import ConfigError
    from exo_design.sim import load_scenario

    nominal = (Path(__file__).parents[1] / "exo_design/data/scenarios/nominal.toml").read_text()
    design = (Path(__file__).parents[1] / "exo_design/data/designs/paper.toml").read_text()
    (tmp_path / "cwd").mkdir()
    (tmp_path / "cwd" / "mine.toml").write_text(design)  # a design in the current directory only
    (tmp_path / "scen").mkdir()
    scen = tmp_path / "scen" / "s.toml"
    scen.write_text(nominal.replace('design = "paper"', 'design = "mine.toml"'))
    monkeypatch.chdir(tmp_path / "cwd")
    with pytest.raises(ConfigError, match=r"s\.toml: design: no design file 'mine\.toml' in the scenario's folder"):
        load_scenario(scen)
    (tmp_path / "scen" / "mine.toml").write_text(design)
    assert load_scenario(scen).design.source == str(tmp_path / "scen" / "mine.toml")


def test_simulate_uses_the_certificate_cache_and_imports_neither_control_nor_sympy(tmp_path):
    code = ("import sys\nfrom exo_design.sim import load_scenario, simulate\n"
            "r = simulate(scenario=load_scenario('nominal', ['horizon=0.2']))\n"
            "r.to_netcdf(sys.argv[1])\n"
            "print(int('control' in sys.modules), int('sympy' in sys.modules), int('xarray' in sys.modules))")  # fmt: skip
    first = subprocess.run([sys.executable, "-c", code, str(tmp_path / "a.nc")], capture_output=True, text=True,
                           timeout=HANG)  # fmt: skip
    assert first.returncode == 0, first.stderr
    second = subprocess.run([sys.executable, "-c", code, str(tmp_path / "b.nc")], capture_output=True, text=True,
                            timeout=HANG)  # fmt: skip
    assert second.returncode == 0, second.stderr
    assert second.stdout.split() == ["0", "0", "0"]  # warm caches: no python-control, sympy or xarray


def test_the_cached_certificate_is_the_certificate():
    from exo_design.design.certificate import certify, certify_cached
    from exo_design.design.spec import load_design

    des = load_design("paper", ["uncertainty.c=0.4"])
    a, b, c = certify(des).to_dict(), certify_cached(des).to_dict(), certify_cached(des).to_dict()
    assert a == b == c  # exact: the cache returns the stored certificate, whose numbers are the computed ones
    other = certify_cached(load_design("paper", ["uncertainty.c=0.45"]))
    assert other["eps_star"] != a["eps_star"]  # another design, another entry
    assert certify_cached("paper").to_dict() == certify("paper").to_dict()  # a shipped name, as certify takes it


def test_an_indefinite_plant_is_refused_naming_the_constant_and_the_state():
    from exo_design import ConfigError
    from exo_design.sim import load_scenario, simulate

    with pytest.raises(ConfigError, match=r"plant.overrides: M\(q\) is not positive definite at q = \[.*I2 = -100"):
        simulate(scenario=load_scenario("nominal", ["plant.overrides={I2 = -100.0}"]))


def test_an_error_inside_a_run_is_recorded_not_raised(tmp_path, monkeypatch):
    """Whatever a run raises (here a bug stand-in), the row says so and the campaign goes on."""
    from exo_design import campaign as camp_module
    from exo_design.campaign import load_campaign, run_campaign
    from exo_design.sim import hybrid

    f = tmp_path / "c.toml"
    f.write_text('scenario = "nominal"\nscenario_set = ["horizon=0.3"]\nruns = 3\n')
    calls = {"n": 0}
    real = hybrid.simulate

    def flaky(**kw):
        calls["n"] += 1
        if calls["n"] == 2:
            raise ZeroDivisionError("a stand-in for a bug")
        return real(**kw)

    monkeypatch.setattr(hybrid, "simulate", flaky)
    monkeypatch.setattr("exo_design.sim.simulate", flaky)
    rows = run_campaign(load_campaign(f), tmp_path / "out", workers=0)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert rows[1]["reason"] == "internal error: ZeroDivisionError: a stand-in for a bug"
    assert camp_module.campaign_table(rows)[1].failed == 1
