"""Campaigns on Dask: equal to a serial run, resumable, robust to a failing run, checked inputs."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from exo_design import ConfigError, SimulationError
from exo_design.campaign import campaign_table, draw, load_campaign, run_campaign

CAMPAIGN = """
scenario = "paper"
scenario_set = ["horizon=6.0"]
runs = 20
seed = 7
[vary]
plant = "tolerances"
fault_time = [3.0, 5.0]
rho = [1.0, 1.4]
friction = [0.0, 1.0]
initial_q = 0.2
"""


@pytest.fixture
def campaign_file(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(CAMPAIGN)
    return f


def _strip(rows):
    return [{k: v for k, v in r.items()} for r in rows]


def test_local_cluster_equals_serial_run_by_run(campaign_file, tmp_path):
    c = load_campaign(campaign_file)
    serial = run_campaign(c, tmp_path / "serial", workers=0)
    cluster = run_campaign(c, tmp_path / "cluster", workers=2)
    assert len(serial) == len(cluster) == 20
    for a, b in zip(serial, cluster, strict=True):
        # exact: equal inputs give equal floats whichever process runs them (the point: no dependence on workers)
        assert a == b  # inputs and metrics, run by run (wall time is not in a row)
    assert all(r["status"] == "ok" for r in serial)
    ds, summary = campaign_table(serial)
    assert ds.sizes["run"] == 20 and summary.runs == 20 and 0.0 <= summary.within_bound <= 1.0


def test_few_runs_without_workers_run_here_and_many_on_a_cluster(campaign_file, tmp_path, monkeypatch):
    """Fewer than LOCAL_RUNS runs with no --workers and no scheduler run in this process (a cluster's start costs
    more than they take); LOCAL_RUNS of them, or any given --workers, go to Dask; the --workers help says so."""
    import dataclasses

    from exo_design import campaign, check
    from exo_design.cli import WORKERS_HELP
    from exo_design.requirements import load_requirements

    class ClusterAskedError(RuntimeError):
        pass

    def refuse(**kw):
        raise ClusterAskedError(kw)

    monkeypatch.setattr(campaign, "dask_client", refuse)
    n = campaign.LOCAL_RUNS
    assert [campaign.resolve_workers(r, workers=w, scheduler=s) for r, w, s in
            [(n - 1, None, None), (n, None, None), (1, 2, None), (1, None, "tcp://h:1"), (n, 0, None)]] == [
        0, None, 2, None, 0]  # fmt: skip
    assert f"fewer than {n} runs" in WORKERS_HELP
    c = dataclasses.replace(load_campaign(campaign_file), runs=2)
    assert len(run_campaign(c, tmp_path / "few")) == 2  # no cluster asked for
    with pytest.raises(ClusterAskedError):
        run_campaign(dataclasses.replace(c, runs=n), tmp_path / "many")
    with pytest.raises(ClusterAskedError):
        run_campaign(c, tmp_path / "given", workers=1)
    req = load_requirements("clinical")
    assert check.check_design(req, req.base, runs=1).runs == 1
    with pytest.raises(ClusterAskedError):
        check.check_design(req, req.base, runs=n)


def test_draws_depend_on_the_run_only(campaign_file):
    c = load_campaign(campaign_file)
    assert draw(c, 5) == draw(c, 5) and draw(c, 5) != draw(c, 6)
    d = draw(c, 3)
    assert 3.0 <= d["fault_time"] <= 5.0 and 1.0 <= d["rho"] <= 1.4 and max(abs(x) for x in d["dq0"]) <= 0.2


def test_an_interrupted_campaign_resumes_to_the_same_table(campaign_file, tmp_path):
    whole = run_campaign(load_campaign(campaign_file), tmp_path / "whole", workers=0)
    out = tmp_path / "resumed"
    cmd = [sys.executable, "-m", "exo_design.cli", "campaign", str(campaign_file), "--out", str(out), "--workers", "0",
           "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    def finished_rows() -> int:
        return len(list((out / "runs").glob("run_*.json"))) if (out / "runs").exists() else 0

    deadline = time.time() + 120
    while time.time() < deadline and finished_rows() < 6 and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    half = len(list((out / "runs").glob("run_*.json")))
    assert 0 < half < 20, half  # killed half-way
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    resumed = [json.loads((out / "runs" / f"run_{i:06d}.json").read_text()) for i in range(20)]
    assert resumed == whole
    assert (out / "table.nc").exists() and (out / "error_distribution.png").exists()


def test_a_failing_run_is_recorded_and_the_campaign_finishes(campaign_file, tmp_path, monkeypatch):
    from exo_design.sim import hybrid

    real = hybrid.simulate

    def flaky(*, design=None, scenario, **kw):
        if abs(scenario.q0[0] - draw(load_campaign(campaign_file), 4)["dq0"][0]) < 1e-15:
            raise SimulationError("the closed loop blew up (injected)", time=1.5, state=np.zeros(22))
        return real(design=design, scenario=scenario, **kw)

    monkeypatch.setattr("exo_design.sim.simulate", flaky)
    c = load_campaign(campaign_file, ["runs=6"])
    rows = run_campaign(c, tmp_path / "f", workers=0)
    assert [r["status"] for r in rows].count("failed") == 1
    bad = rows[4]
    assert bad["status"] == "failed" and bad["inputs"]["seed"] == [7, 4] and "injected" in bad["reason"]
    ds, summary = campaign_table(rows)
    assert summary.failed == 1 and int(ds["status"].values[4]) == 1


BAD = {
    "runs < 1": (["runs=0"], "runs"),
    "negative seed": (["seed=-3"], "seed"),
    "unknown key": (["speed=2"], "speed"),
    "unknown vary key": (["vary.mass=[1, 2]"], "vary.mass"),
    "reversed range": (["vary.rho=[1.4, 1.0]"], "vary.rho"),
    "rho <= 0": (["vary.rho=[0.0, 1.0]"], "vary.rho"),
    "fault after the horizon": (["vary.fault_time=[3.0, 7.0]"], "vary.fault_time"),
    "unknown plant variation": (["vary.plant=everything"], "vary.plant"),
    "negative spread": (["vary.initial_q=-0.1"], "vary.initial_q"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD))
def test_invalid_campaign_field_exits_2(campaign_file, tmp_path, case):
    sets, field = BAD[case]
    args = [a for s in sets for a in ("--set", s)]
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "campaign", str(campaign_file), "--out",
                        str(tmp_path / "o"), "--quiet", *args], capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and field in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_a_varied_fault_must_exist_in_the_scenario(tmp_path):
    f = tmp_path / "n.toml"
    f.write_text(CAMPAIGN.replace('scenario = "paper"', 'scenario = "nominal"'))
    with pytest.raises(ConfigError, match=r"no .*fault to vary"):
        load_campaign(f)
