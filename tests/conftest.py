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
