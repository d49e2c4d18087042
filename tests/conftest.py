"""Shared fixtures: a private compiled-function cache per test session, and the shipped models."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("exo", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("exo")

# Point the compiled-function cache at a directory of this session, so that tests neither read
# nor write the user's cache (set before any model is built).
_CACHE = Path(tempfile.mkdtemp(prefix="exo-design-test-cache-"))
os.environ["EXO_DESIGN_CACHE"] = str(_CACHE)

REPO = Path(__file__).resolve().parents[1]
SHIPPED_CONSTANTS = REPO / "exo_design" / "data" / "constants.toml"

# The reference states of MODEL_NOTES sections 3 and 5.
Q_TEST = np.array([0.5, 0.4, -0.9, 0.6, -0.7])
QD_TEST = np.array([0.3, -0.2, 0.5, 0.1, -0.4])


@pytest.fixture(scope="session")
def full():
    import exo_design as ex

    return ex.build_model("full")


@pytest.fixture(scope="session")
def paper():
    import exo_design as ex

    return ex.build_model("paper")


@pytest.fixture(scope="session")
def printed():
    import exo_design as ex

    return ex.build_model("printed")


@pytest.fixture
def rng():
    return np.random.default_rng(20130730)


@pytest.fixture
def verify_json(tmp_path):
    """``exo-design verify`` on a certificate given as a JSON document (written to a file of the test's own)."""
    import json
    import subprocess
    import sys

    def run(doc):
        path = tmp_path / "verify.json"
        path.write_text(json.dumps(doc))
        return subprocess.run([sys.executable, "-m", "exo_design.cli", "verify", str(path)], capture_output=True,
                              text=True)  # fmt: skip

    return run


def pin_configuration(model, q: np.ndarray) -> np.ndarray:
    """Pinocchio's configuration vector of joint angles q (a continuous joint is (cos q, sin q))."""
    out: list[float] = []
    for joint, qi in zip(model.joints[1:], q, strict=True):
        out += [np.cos(qi), np.sin(qi)] if joint.nq == 2 else [qi]
    return np.array(out)


def random_states(chain, count: int = 50, seed: int = 0):
    """``count`` seeded states (q within the joints' ranges, qd, qdd, tau) of a chain's moving joints."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = np.array([rng.uniform(*b.range) if np.isfinite(b.range).all() else rng.uniform(-np.pi, np.pi)
                      for b in (chain.bodies[i] for i in chain.moving)])  # fmt: skip
        n = chain.n_joints
        yield q, rng.uniform(-2.0, 2.0, n), rng.uniform(-3.0, 3.0, n), rng.uniform(-5.0, 5.0, n)
