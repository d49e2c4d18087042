"""Requirements and gain synthesis (issue 13): the requirement functions, check, tune (deterministic, resumable)."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from exo_design.check import requirement_values
from exo_design.cli import main
from exo_design.design.spec import load_design, parse_design
from exo_design.requirements import Requirement, design_with, load_requirements, shipped_requirements
from exo_design.sim.results import SimulationResult

# A small tune: the clinical movement squeezed into 2 s, two search runs, two variables, two generations.
SMALL = """
objective = "tracking"
[conditions]
scenario = "clinical"
scenario_set = ["horizon=2.0", 'fault=[{time = 1.0, kind = "effectiveness", rho = 0.8}]',
                "reference.times=[0.0, 1.0, 1.5, 2.0]"]
runs = 3
seed = 7
[conditions.vary]
fault_time = [0.8, 1.2]
initial_q = 0.01
[design]
base = "paper"
set = ["uncertainty.rho_min=0.6"]
[requirements.tracking]
bound = 0.01
settle = 0.5
recovery = 0.3
[requirements.certified]
[search]
runs = 2
seed = 3
popsize = 2
maxiter = 2
validation_runs = 2
validation_seed = 11
[variables]
eps0 = [0.02, 0.5]
saturation_u = [5.0, 200.0]
"""


@pytest.fixture
def small(tmp_path):
    f = tmp_path / "small.toml"
    f.write_text(SMALL)
    return f


def _result(t, x1, tau, *, x_hat=None, eps=None, faults=(), lmi_eps=(0.1,), eps_min=0.01, eps_star_lmi=1.0,
            premises=("derived", True)):
    n = t.size
    z5 = np.zeros((n, 5))
    return SimulationResult(
        scenario="s", design="d", t=t, q=z5, qd=z5, q_d=z5, qd_d=z5, x1=x1, x2=z5,
        x_hat=np.zeros((n, 10)) if x_hat is None else x_hat, u=z5, tau=tau,
        eps=np.full(n, 0.1) if eps is None else eps, theta=np.zeros(n), T=np.ones(n), rho=np.ones((n, 5)),
        friction=z5, mode=np.zeros(n, dtype=np.int32), switches=(), eps_star=0.03, fault_times=tuple(faults),
        horizon=float(t[-1]), wall_time=0.0, metrics={"premises": {"kind": premises[0], "holds": premises[1]}},
        eps_star_lmi=eps_star_lmi, lmi_eps=lmi_eps,
        eps_min_sampled=eps_min,
    )  # fmt: skip


def test_requirement_values_against_closed_forms():
    t = np.linspace(0.0, 4.0, 4001)
    x1 = np.zeros((t.size, 5))
    x1[:, 1] = 0.02 * np.exp(-t)  # decays: its largest value from 1 s on is 0.02 e^-1
    x1[(t >= 2.0) & (t < 2.5), 2] = 0.5  # a burst inside the recovery window of the fault at 2 s
    tau = np.zeros((t.size, 5))
    tau[:, 0] = 3.0 * np.sin(t)  # peak 3 (at t = pi/2)
    reqs = (Requirement("torque", bound=(4.0, 1.0, 1.0, 1.0, 1.0)), Requirement("tracking", (0.01,), 1.0, 0.6),
            Requirement("certified"))  # fmt: skip
    v = requirement_values(_result(t, x1, tau, faults=(2.0,)), reqs)
    assert v["torque"]["value"][0] == pytest.approx(3.0, rel=1e-6)
    assert v["torque"]["margin"] == pytest.approx((4.0 - 3.0) / 4.0, rel=1e-6)
    assert v["tracking"]["value"] == pytest.approx(0.02 * np.exp(-1.0), rel=1e-12)  # the burst is left out
    assert v["tracking"]["margin"] == pytest.approx((0.01 - 0.02 * np.exp(-1.0)) / 0.01, rel=1e-12)
    # a recovery shorter than the burst: the burst counts
    v2 = requirement_values(_result(t, x1, tau, faults=(2.0,)), (Requirement("tracking", (0.01,), 1.0, 0.2),))
    first = 2.2  # the first sample of the burst outside the 0.2 s window after the fault (the grid holds 2.2)
    assert v2["tracking"]["value"] == pytest.approx(np.hypot(0.5, 0.02 * np.exp(-first)), rel=1e-9)
    assert v2["tracking"]["margin"] < 0
    # certified: evidence at the final eps 0.1, window (0.01, 1.0): one decade inside each way
    assert v["certified"]["evidence"] and v["certified"]["margin"] == pytest.approx(1.0, rel=1e-12)
    no = requirement_values(_result(t, x1, tau, lmi_eps=(0.2,)), (Requirement("certified"),))["certified"]
    assert not no["evidence"] and no["margin"] < 0
    below = requirement_values(_result(t, x1, tau, eps_min=0.2, lmi_eps=(0.1,)), (Requirement("certified"),))
    assert below["certified"]["margin"] < 0  # below the sampled-data limit
    # the same run under assumed premises, or derived ones that the run violates: not certified
    for prem in (("assumed", False), ("assumed", True), ("derived", False)):
        v3 = requirement_values(_result(t, x1, tau, premises=prem), (Requirement("certified"),))["certified"]
        assert v3["evidence"] and v3["margin"] < 0 and v3["premises"] == prem[0], prem


def test_observer_requirement_is_the_estimation_error():
    t = np.linspace(0.0, 2.0, 201)
    x1 = np.zeros((t.size, 5))
    x1[:, 0] = 0.3
    xh = np.zeros((t.size, 10))
    xh[:, 0] = 0.1  # error 0.2 on x1_1
    v = requirement_values(_result(t, x1, np.zeros((t.size, 5)), x_hat=xh), (Requirement("observer", (0.5,), 0.0),))
    assert v["observer"]["value"] == pytest.approx(0.2, rel=1e-12)


def test_design_controller_section_round_trips_and_reaches_the_loop():
    base = load_design("paper")
    d = parse_design({**base.to_dict(), "controller": {"dead_zone": 0.002, "eps_min": 0.05, "track_bound": 0.003,
                                                       "mu_track": 50.0, "observer_start": "measured",
                                                       "saturation": {"u": 20.0, "estimates": "auto"}}},
                     source="x")  # fmt: skip
    assert d.dead_zone == 0.002 and d.eps_min == 0.05 and d.saturation == ((20.0,) * 5, True)
    assert parse_design(d.to_dict(), source="y").to_dict() == d.to_dict()
    from exo_design.sim.scenario import load_scenario, with_design

    sc = with_design(load_scenario("paper"), d)
    assert sc.supervisor.dead_zone == 0.002 and sc.supervisor.eps_min == 0.05 and sc.saturation == d.saturation
    assert sc.supervisor.kind == "tracking" and sc.supervisor.bound == 0.003 and sc.supervisor.mu_track == 50.0
    # the observer starts at the first measurement: x1_hat(0) = q_d(0) - q(0) (the reference at t = 0, closed form)
    q_d0 = np.sin(np.pi * np.array([0.2, 0.4, 0.6, 0.8, 1.0]))
    np.testing.assert_allclose(sc.x_hat0[:5], q_d0 - np.array(sc.q0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(sc.x_hat0[5:], np.cos(np.pi * np.array([0.2, 0.4, 0.6, 0.8, 1.0])), rtol=0, atol=1e-12)
    assert with_design(load_scenario("paper-saturated"), base).saturation == load_scenario("paper-saturated").saturation


def test_design_with_sets_the_variables_and_the_operating_eps():
    req = load_requirements("clinical")
    assert [v.name for v in req.variables][-5:] == ["track_bound", "mu_track", "saturation_u", "saturation_u_1",
                                                    "saturation_u_2"]  # fmt: skip
    x = np.array([-2.123456, -3.0, -6.0, -8.0, 0.1, 2.0, 1.0, 0.001, 0.0123456, 0.004, 100.0, 50.0, 0.5, 5.0])
    d = design_with(req.base, req.variables, x)
    assert d.controller_poles[0] == complex(-2.123, 0.0)  # four significant digits
    assert d.eps_min == 0.01235 and d.eps == d.eps_min and d.dead_zone == 0.001
    assert d.saturation == ((0.5, 5.0, 50.0, 50.0, 50.0), True) and d.rho_min == 0.6 and d.sample_rate == 1000.0
    assert d.observer_start == "measured" and d.track_bound == 0.004 and d.mu_track == 100.0


@pytest.mark.parametrize(("edit", "field"), [
    (("[requirements.certified]", "[requirements.settling]"), "requirements.settling"),  # unknown requirement
    (("eps0 = [0.02, 0.5]", "eps0 = [0.5, 0.02]"), "variables.eps0"),  # inverted bounds
    (("eps0 = [0.02, 0.5]", "eps0 = 0.1"), "variables.eps0"),  # a variable without bounds
    (("eps0 = [0.02, 0.5]\nsaturation_u = [5.0, 200.0]", ""), "variables"),  # an empty search space
    (("eps0 = [0.02, 0.5]", "gain = [0.02, 0.5]"), "variables.gain"),  # unknown variable
    (("bound = 0.01", "bound = -0.01"), "requirements.tracking.bound"),
    (('objective = "tracking"', 'objective = "certified"'), "objective"),
    (("validation_seed = 11", "validation_seed = 3"), "search.validation_seed"),
    (("fault_time = [0.8, 1.2]", "fault_time = [1.2, 0.8]"), "conditions.vary.fault_time"),
])  # fmt: skip
def test_bad_requirement_files_exit_2_naming_the_field(tmp_path, capsys, edit, field):
    text = SMALL.replace(*edit)
    assert text != SMALL
    f = tmp_path / "bad.toml"
    f.write_text(text)
    code = main(["check", str(f), "paper", "--runs", "1", "--workers", "0"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and field in err[0] and "bad.toml" in err[0], err


def test_check_prints_the_table_and_writes_every_number(small, tmp_path, capsys):
    out = tmp_path / "check.json"
    code = main(["check", str(small), "paper", "--runs", "2", "--seed", "5", "--workers", "0", "--json", str(out),
                 "--quiet"])  # fmt: skip
    text = capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["runs"] == 2 and doc["seed"] == 5 and len(doc["rows"]) == 2
    meets = [all(r["values"][k]["margin"] >= 0 for k in ("tracking", "certified")) for r in doc["rows"]]
    assert doc["fraction"] == pytest.approx(np.mean(meets), abs=1e-12)
    assert code == (0 if doc["fraction"] >= 0.95 else 1)
    for row in doc["table"]:
        assert row["requirement"] in text
        assert row["worst_margin"] == pytest.approx(min(r["values"][row["requirement"]]["margin"]
                                                        for r in doc["rows"]), abs=1e-12)  # fmt: skip


def _tune(small, out):
    return subprocess.run([sys.executable, "-m", "exo_design.cli", "tune", str(small), "--out", str(out), "--workers",
                           "0", "--quiet"], capture_output=True, text=True, timeout=600)  # fmt: skip


def test_tune_is_deterministic_and_a_killed_tune_resumes_to_the_same_design(small, tmp_path):
    a = _tune(small, tmp_path / "a")
    assert a.returncode in (0, 1), a.stderr
    design_a = (tmp_path / "a" / "design.toml").read_text()
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["evaluations"] == len(list((tmp_path / "a" / "evals").glob("*.json")))
    # the same seed again, in a fresh folder, killed after a few evaluations, then resumed: the same design, only
    # the rest evaluated, and every evaluation (those of the killed process and those of the resumed one) the same
    # as the first tune's but for its time
    out = tmp_path / "c"
    proc = subprocess.Popen([sys.executable, "-m", "exo_design.cli", "tune", str(small), "--out", str(out),
                             "--workers", "0", "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and len(list((out / "evals").glob("*.json"))) < 3:
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = len(list((out / "evals").glob("*.json")))
    assert 0 < before < summary["evaluations"], before
    c = _tune(small, out)
    assert c.returncode == a.returncode and (out / "design.toml").read_text() == design_a
    again = json.loads((out / "summary.json").read_text())
    assert again["evaluated_now"] == summary["evaluations"] - before

    def untimed(path):
        doc = json.loads(path.read_text())
        assert doc.pop("seconds") >= 0
        return doc

    evals = sorted(p.name for p in (out / "evals").glob("*.json"))
    assert evals == sorted(p.name for p in (tmp_path / "a" / "evals").glob("*.json"))
    assert all(untimed(out / "evals" / n) == untimed(tmp_path / "a" / "evals" / n) for n in evals)
    # the design file is valid and its header says where it comes from
    d = tomllib.loads(design_a)
    assert parse_design(d, source="tuned").name == "small-tuned"
    assert "differential_evolution" in design_a and "Validation (paper)" in design_a


def test_a_folder_of_another_tune_is_refused(small, tmp_path, capsys):
    out = tmp_path / "t"
    out.mkdir()
    (out / "tune.json").write_text(json.dumps({"key": "another"}))
    assert main(["tune", str(small), "--out", str(out), "--workers", "0"]) == 2
    assert "--out" in capsys.readouterr().err


def test_shipped_requirements_load_and_say_why():
    assert "clinical" in shipped_requirements()
    req = load_requirements("clinical")
    text = req.text
    for word in ("0.1 mm", "torque", "tracking", "observer", "certified", "pass_fraction"):
        assert word in text
    assert req.pass_fraction == pytest.approx(0.95, abs=1e-12) and req.requirement("tracking").bound == (1e-2,)
    assert dataclasses.asdict(req.search)["validation_seed"] not in (req.search.seed, req.conditions.seed)


def test_acceptance_clinical_tuned_passes_held_out_runs_but_not_certified_and_paper_does_not(tmp_path):
    """`exo-design check clinical clinical-tuned` on the check's default campaign (seed 7, 100 runs; the search
    used seed 1), and `paper` on the same requirements."""
    out = tmp_path / "tuned.json"
    # in this process (--workers 0): the suite's workers already hold the cores (test_campaign holds that a local
    # cluster gives the same rows)
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "check", "clinical", "clinical-tuned", "--json",
                        str(out), "--quiet", "--workers", "0"], capture_output=True, text=True, timeout=900)  # fmt: skip
    doc = json.loads(out.read_text())
    # Since issue 22 `certified` needs derived premises that hold on the run: clinical-tuned's are assumed, so it
    # fails that requirement on every run, and meets every other one on at least 95 % of them.
    assert r.returncode == 1, r.stdout + r.stderr
    assert doc["runs"] == 100 and doc["seed"] == 7 and doc["fraction"] == 0.0
    table = {row["requirement"]: row for row in doc["table"]}
    assert table["certified"]["fraction"] == 0.0
    assert all(r_["values"]["certified"]["premises"] == "assumed" for r_ in doc["rows"])
    assert all(r_["premises"]["kind"] == "assumed" and 0 <= r_["premises"]["violated_fraction"] <= 1
               for r_ in doc["rows"])  # the measured premises, per run
    assert all(row["fraction"] >= 0.95 - 1e-12 for k, row in table.items() if k != "certified"), table
    p = subprocess.run([sys.executable, "-m", "exo_design.cli", "check", "clinical", "paper", "--runs", "20",
                        "--quiet"], capture_output=True, text=True, timeout=900)  # fmt: skip
    assert p.returncode == 1, p.stdout + p.stderr
    assert "fail" in p.stdout.splitlines()[-1]
    # the shipped design's header gives the requirements, the margins, the optimiser, its seed and evaluations
    text = (Path(ex_data()) / "designs" / "clinical-tuned.toml").read_text()
    for word in ("clinical", "differential_evolution", "seed 1", "candidates evaluated", "margin", "Validation"):
        assert word in text, word


def ex_data():
    from importlib import resources

    return str(resources.files("exo_design.data"))


def test_the_designs_floor_of_eps_holds_in_the_loop():
    from exo_design.sim import load_scenario, simulate

    sc = load_scenario("paper", ["horizon=1.0", "fault=[]"])
    free = simulate(scenario=sc)
    assert free.eps.min() < 0.3  # the paper's loop switches below 0.3 within the first 10 ms
    d = parse_design({**load_design("paper").to_dict(), "controller": {"eps_min": 0.3}}, source="floor")
    held = simulate(scenario=sc, design=d)
    # no switch goes below the floor: the next eps of the sequence, 0.25, is below 0.3, so eps stays at 0.5
    assert held.eps.min() >= 0.3 and held.eps[-1] == pytest.approx(0.5, rel=1e-12) and not held.switches
