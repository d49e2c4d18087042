"""A design names its law: a baseline's design file, read by the loader and the JSON Schema alike, and every
command that runs a design (simulate, check, export) running it; certify gives the law's certificate."""

from __future__ import annotations

import copy
import ctypes
import shutil
import subprocess
import sys
import tomllib

import jsonschema
import numpy as np
import pytest
from conftest import cli_here
from test_tune import SMALL

from exo_design import ConfigError
from exo_design.control import Device, SlidingMode, Velocity
from exo_design.design.schema import design_schema
from exo_design.design.spec import load_design, parse_design, parse_design_text

SMC = """
[about]
name = "smc-probe"
rationale = "a sliding mode probe for the tests"

[law]
name = "sliding-mode"
lam = 8.0
k = [25.0, 25.0, 25.0, 20.0, 20.0]
phi = 0.05

[law.velocity]
source = "filter"
cutoff = 200.0

[uncertainty]
c = 0.5
v = 0.5
rho_min = 0.6
rho_max = 1.2

[implementation]
sample_rate = 1000.0
delay = 1
"""
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-O2"]


@pytest.fixture()
def smc(tmp_path):
    path = tmp_path / "smc.toml"
    path.write_text(SMC)
    return path


def test_a_baseline_design_loads_round_trips_and_validates(smc):
    d = load_design(str(smc))
    assert d.law == SlidingMode(Velocity("filter", cutoff=200.0), lam=8.0, k=(25.0, 25.0, 25.0, 20.0, 20.0),
                                phi=0.05)  # fmt: skip
    assert d.eps0 is None and d.k is None and d.sample_rate == 1000.0
    again = parse_design(d.to_dict(), source="again")
    assert again.law == d.law and again.canonical_sha256() == d.canonical_sha256()
    jsonschema.validate(tomllib.loads(SMC), design_schema(), cls=jsonschema.Draft202012Validator)
    jsonschema.validate(d.to_dict(), design_schema(), cls=jsonschema.Draft202012Validator)


HOSTILE = {  # a change to the sliding-mode design -> what the loader names
    "a paper section": (lambda d: d.update(gains={"controller_poles": [-1.0, -2.0]}), "gains"),
    "unknown law": (lambda d: d["law"].update(name="fuzzy"), "law.name"),
    "missing gain": (lambda d: d["law"].pop("k"), "law.k"),
    "negative gain": (lambda d: d["law"].update(k=-1.0), "law.k"),
    "gain 1e308": (lambda d: d["law"].update(k=1e308), "law.k"),
    "gain nan": (lambda d: d["law"].update(phi=float("nan")), "law.phi"),
    "three gains": (lambda d: d["law"].update(lam=[1.0, 2.0, 3.0]), "law.lam"),
    "another law's key": (lambda d: d["law"].update(kp=3.0), "law.kp"),
    "measured rate": (lambda d: d["law"]["velocity"].update(source="measured"), "law.velocity.source"),
    "unstable observer": (lambda d: d["law"]["velocity"].update(source="observer", poles=[-10.0, 5.0]),
                          "law.velocity.poles"),
    "unknown velocity key": (lambda d: d["law"]["velocity"].update(gain=3.0), "law.velocity.gain"),
    "no uncertainty": (lambda d: d.pop("uncertainty"), "uncertainty"),
}  # fmt: skip


def _toml(doc, prefix="") -> str:
    import json

    def val(v):
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, float) and v != v:
            return "nan"
        return repr(v)

    out, subs = [], []
    for key, v in doc.items():
        (subs if isinstance(v, dict) else out).append((key, v))
    lines = [f"{k} = {val(v)}" for k, v in out]
    for key, table in subs:
        lines += [f"[{prefix}{key}]", _toml(table, f"{prefix}{key}.")]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_baseline_designs_are_refused_by_the_schema_and_the_loader(case):
    change, field = HOSTILE[case]
    doc = copy.deepcopy(tomllib.loads(SMC))
    change(doc)
    if case not in ("gain nan", "three gains"):  # JSON has no NaN; a per-joint list's length is the loader's
        assert list(jsonschema.Draft202012Validator(design_schema()).iter_errors(doc)), case
    with pytest.raises(ConfigError) as exc:
        parse_design_text(_toml(doc), source="hostile.toml")
    assert field in str(exc.value), (case, str(exc.value))


def test_a_baselines_noise_study_sweeps_the_encoders_noise_and_certify_says_what_is_covered(smc, tmp_path):
    """A baseline has no eps: its study runs the device at each noise level. The point at the scenario's own level
    is the scenario's run (the same seeded noise: its RMS values to 1e-12), a hundred times the noise does not track
    better, and an eps grid is refused naming the law."""
    import dataclasses

    from exo_design.noise import noise_study
    from exo_design.sim import load_scenario, simulate

    sc = load_scenario("device", ["horizon=5.5"])
    design = load_design(str(smc))
    level = sc.implementation.noise
    study = noise_study(design, sc, levels=[level, 100.0 * level])
    own, loud = study.points
    assert study.axis == "noise" and own.eps == 0.0 and own.noise == level and own.stable and loud.stable
    r = simulate(scenario=dataclasses.replace(sc, design=design), design=design)
    last = r.t >= r.t[-1] - 5.0
    assert own.x1_rms == pytest.approx(float(np.sqrt(np.mean(np.linalg.norm(r.x1[last], axis=1) ** 2))), rel=1e-12)
    assert own.tau_rms == pytest.approx(float(np.sqrt(np.mean(np.linalg.norm(r.tau[last], axis=1) ** 2))), rel=1e-12)
    assert loud.x1_rms > own.x1_rms
    with pytest.raises(ConfigError, match="no eps to sweep"):
        noise_study(design, sc, eps=[0.01])
    r = cli_here("noise", str(smc), "--out", str(tmp_path / "noise"), "--points", "2", "--set", "horizon=5.5")
    assert r.returncode == 0 and r.stdout.count("noise = ") == 2, r.stderr
    assert (tmp_path / "noise" / "noise.png").stat().st_size > 0
    r = cli_here("certify", str(smc))  # the law's certificate (exo_design.design.law_certificate): nothing covered
    assert r.returncode == 1 and "tracking: not covered" in r.stdout


def test_simulate_and_check_run_a_baseline_design(smc, tmp_path):
    r = cli_here("simulate", "device", "--design", str(smc), "--set", "horizon=2.0", "--out", str(tmp_path / "r.nc"))
    assert r.returncode == 0, r.stderr
    from exo_design.sim.results import load_result

    res = load_result(tmp_path / "r.nc")
    assert res.certified_by == "none" and np.isfinite(res.tau).all() and (res.eps == 0.0).all()
    r = cli_here("check", "clinical", str(smc), "--runs", "2")
    assert r.returncode == 1, r.stderr  # it runs, and a law without a run certificate misses `certified`
    assert "certified: missed on 2 of 2 runs: 2 of a law without a run certificate" in r.stdout


@pytest.mark.parametrize("which", ["probe", "clinical-smc"])
def test_export_of_a_baseline_design_compiles_as_strict_c99_and_is_its_step(smc, tmp_path, which):
    """The probe and the shipped clinical-smc (issue 43's acceptance: `exo-design export clinical-smc --out c/`)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc is not None, "a C compiler is needed (Debian: build-essential)"
    design = str(smc) if which == "probe" else which
    out = tmp_path / "c"
    r = cli_here("export", design, "--out", str(out))
    assert r.returncode == 0, r.stderr
    so = out / "libexo.so"
    c = subprocess.run([cc, *FLAGS, "-shared", "-fPIC", str(out / "exo_controller.c"), "-o", str(so)],
                       capture_output=True, text=True)  # fmt: skip
    assert c.returncode == 0, c.stderr
    import json

    import exo_design as ex

    meta = json.loads((out / "exo_controller.json").read_text())
    d = load_design(design)
    f = d.law.step_function(ex.build_model("paper"), Device(sample_rate=1000.0, delay=1))
    ns = int(f.size1_in(4))
    assert meta["state_length"] == ns and len(meta["initial_state"]) == ns
    lib = ctypes.CDLL(str(so))
    arr = lambda x: (ctypes.c_double * len(x))(*x)  # noqa: E731
    rng = np.random.default_rng(3)
    state = np.array(meta["initial_state"])
    for _ in range(50):
        q, q_d, qd_d, qdd_d = (rng.uniform(-1.0, 1.0, 5) for _ in range(4))
        tau_c, nxt = (ctypes.c_double * 5)(), (ctypes.c_double * ns)()
        assert lib.exo_step(arr(q), arr(q_d), arr(qd_d), arr(qdd_d), arr(state), tau_c, nxt) == 0
        tau, st_n, _, _ = (np.asarray(x).ravel() for x in f(q, q_d, qd_d, qdd_d, state))
        assert np.abs(np.array(tau_c[:]) - tau).max() <= 1e-12 * max(1.0, np.abs(tau).max())
        assert np.abs(np.array(nxt[:]) - st_n).max() <= 1e-12 * max(1.0, np.abs(st_n).max())
        state = st_n
    r = cli_here("export", design, "--out", str(tmp_path / "c2"), "--u-max", "3")
    assert r.returncode == 2 and "--u-max" in r.stderr and r.stderr.count("\n") == 1


# test_tune's small tune (the clinical movement in 2 s, two search runs, two generations) on the sliding mode's
# design, with its own variables
TUNE = (SMALL.replace('base = "paper"\nset = ["uncertainty.rho_min=0.6"]', 'base = "smc.toml"')
        .replace("[requirements.certified]\n", "").replace("runs = 3\n", "runs = 2\n")
        .split("[variables]")[0] + "[variables]\nlaw_k = [10.0, 40.0]\nlaw_lam_2 = [4.0, 12.0]\nlaw_cutoff = [100.0, 300.0]\n")


def test_a_baseline_is_tuned_by_its_own_variables(smc, tmp_path):
    req_file = tmp_path / "tune.toml"
    req_file.write_text(TUNE)
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "tune", str(req_file), "--out", str(tmp_path / "t"),
                        "--workers", "0", "--quiet"], capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode in (0, 1), r.stderr
    import json

    evals = [json.loads(f.read_text()) for f in (tmp_path / "t" / "evals").glob("*.json")]
    assert evals and all(e["runs"] >= 1 and not e["reason"] for e in evals)  # every candidate was simulated
    d = load_design(str(tmp_path / "t" / "design.toml"))
    assert isinstance(d.law, SlidingMode) and d.law.phi == 0.05  # the base's, not searched
    k = d.law.k if isinstance(d.law.k, float) else d.law.k[0]
    lam = d.law.lam
    assert 10.0 <= k <= 40.0 and 100.0 <= d.law.velocity.cutoff <= 300.0
    assert isinstance(lam, tuple) and 4.0 <= lam[1] <= 12.0 and lam[0] == 8.0  # joint 2's own, the others the base's


@pytest.mark.parametrize(("variables", "field", "what"), [
    ("eps0 = [0.02, 0.3]", "variables.eps0", "belongs to the paper's law"),
    ("law_kp = [1.0, 2.0]", "variables.law_kp", "has no parameter 'kp'"),
])  # fmt: skip
def test_a_variable_of_another_law_is_refused(smc, tmp_path, variables, field, what):
    from exo_design.requirements import load_requirements

    f = tmp_path / "tune.toml"
    f.write_text(TUNE.split("[variables]")[0] + "[variables]\n" + variables + "\n")
    with pytest.raises(ConfigError) as exc:
        load_requirements(f)
    assert field in str(exc.value) and what in str(exc.value)


def test_a_law_variable_on_the_papers_design_is_refused(tmp_path):
    from exo_design.requirements import load_requirements

    f = tmp_path / "tune.toml"
    f.write_text(TUNE.replace('base = "smc.toml"', 'base = "paper"').split("[variables]")[0]
                 + "[variables]\nlaw_k = [1.0, 2.0]\n")  # fmt: skip
    with pytest.raises(ConfigError, match="belongs to a baseline law's design") as exc:
        load_requirements(f)
    assert "variables.law_k" in str(exc.value)
