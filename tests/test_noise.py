"""The noise study (issue 12): Remark 5's trade-off on the sampled loop, and its command line."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from exo_design.design.certificate import certify_cached
from exo_design.noise import noise_study
from exo_design.sim import load_scenario


def test_the_study_shows_the_trade_off_and_the_window():
    e_min = certify_cached("paper")["sampled"]["eps_min"]
    study = noise_study(None, "device", eps=[0.8 * e_min, 0.01, 0.1, 1.0])
    below, small, mid, large = study.points
    assert not below.stable and below.blowup_time is not None  # below eps_min: the sampled check's prediction
    assert small.stable and mid.stable and large.stable
    assert large.x1_rms > 10 * mid.x1_rms  # a large eps tracks badly
    assert small.tau_rms > 2 * mid.tau_rms  # a small eps feeds the noise into the torque
    # Without noise and quantisation the small-eps torque falls back: the noise is what raised it.
    quiet = load_scenario("device", ["implementation.noise=0.0", "implementation.encoder_counts=1000000000000"])
    calm = noise_study(None, quiet, eps=[0.01]).points[0]
    assert calm.stable and calm.tau_rms < 0.5 * small.tau_rms
    assert study.eps_min == pytest.approx(e_min, rel=1e-15) and study.proof == "lmi"


def test_the_noise_command_writes_the_study(tmp_path):
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "noise", "paper", "--out", str(tmp_path),
                        "--points", "3"], capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    data = json.loads((tmp_path / "noise.json").read_text())
    assert len(data["points"]) == 3 and data["sample_rate"] == pytest.approx(1000.0)
    assert (tmp_path / "noise.png").stat().st_size > 0 and (tmp_path / "noise.pdf").stat().st_size > 0
    for args, field in ((["--points", "1"], "--points"), (["--points", "many"], "--points"),
                        (["--scenario", "paper"], "implementation"),
                        (["--set", "implementation.noise=-1"], "implementation.noise")):  # fmt: skip
        r = subprocess.run([sys.executable, "-m", "exo_design.cli", "noise", "paper", "--out", str(tmp_path / "x"),
                            *args], capture_output=True, text=True, timeout=600)  # fmt: skip
        assert r.returncode == 2 and field in r.stderr and r.stderr.count("\n") == 1, (args, r.stderr)
