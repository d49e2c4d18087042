"""Moving the paper's law into exo_design/control changes no number (issue 43).

``tests/data/law_move_reference.json`` was written by this file's ``record`` on the commit before the move
(``.venv/bin/python tests/test_law_move.py tests/data/law_move_reference.json``): six simulations of the paper's
law (continuous with and without adaptation, with anti-peaking saturation, the sampled device loop with its delay
and noise, its Euler observer without delay, and the clinical loop with a wearer), each at 41 of its samples, and
the sha256 of two certificates. Every later run must agree to 1e-12 relative, and the certificates bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

REFERENCE = Path(__file__).parent / "data" / "law_move_reference.json"
CASES = {  # the name before "+" is the shipped scenario; the overrides keep each run short, and past its fault
    "paper": ["horizon=6.0"],
    "paper-no-adaptation": ["horizon=5.0"],
    "paper-saturated": ["horizon=5.0"],
    "device": ["horizon=2.0"],
    "clinical": ["horizon=6.0"],
    "device+euler": ["horizon=2.0", "implementation.delay=0", 'implementation.observer="euler"'],
}
FIELDS = ("q", "qd", "x_hat", "u", "tau", "eps", "theta", "T")
DESIGNS = ("paper", "clinical-tuned")


def simulation_record(case: str) -> dict:
    """41 samples of every signal of the case's run, and its switch times."""
    import exo_design as ex
    from exo_design.sim.scenario import load_scenario

    r = ex.simulate(scenario=load_scenario(case.split("+")[0], CASES[case]))
    idx = np.unique(np.linspace(0, len(r.t) - 1, 41).round().astype(int))
    rec = {"t": r.t[idx].tolist(), "switches": [s.time for s in r.switches]}
    rec.update({f: np.asarray(getattr(r, f))[idx].tolist() for f in FIELDS})
    return rec


def certificate_sha256(design: str) -> str:
    import exo_design as ex
    from exo_design.design.certificate import certify_cached

    return hashlib.sha256(certify_cached(ex.load_design(design)).to_json().encode()).hexdigest()


@pytest.fixture(scope="module")
def reference() -> dict:
    return json.loads(REFERENCE.read_text())


@pytest.mark.parametrize("case", list(CASES))
def test_the_paper_laws_simulations_are_unchanged(case, reference):
    ref, now = reference["simulations"][case], simulation_record(case)
    assert now["t"] == ref["t"]
    np.testing.assert_allclose(now["switches"], ref["switches"], rtol=1e-12, atol=0.0)
    for f in FIELDS:
        a, b = np.asarray(now[f]), np.asarray(ref[f])
        scale = max(1.0, float(np.abs(b).max()))  # relative to the signal's own size (a zero stays near zero)
        assert np.abs(a - b).max() <= 1e-12 * scale, (case, f, float(np.abs(a - b).max()), scale)


@pytest.mark.parametrize("design", DESIGNS)
def test_the_paper_laws_certificates_are_bit_identical(design, reference):
    assert certificate_sha256(design) == reference["certificates"][design]


if __name__ == "__main__":  # write the reference (only on the commit before a change that must not move a number)
    data = {"simulations": {c: simulation_record(c) for c in CASES},
            "certificates": {d: certificate_sha256(d) for d in DESIGNS}}  # fmt: skip
    Path(sys.argv[1]).write_text(json.dumps(data))
