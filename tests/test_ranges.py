"""The wearer's ranges of motion (issue 33, item 3): the AAOS table on the arm's joints, flagged by simulate and
check, and bounding the premises' region and the safe set.

The independent route: the AAOS mean values as Norkin and White print them (Table A.1), typed here, against what
the package reads from its data file and maps through the arm's [[wearer_joint]] rows.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import cli_here as _cli

from exo_design import ConfigError
from exo_design.model.links import load_links
from exo_design.patient.ranges import range_check, wearer_ranges

# AAOS column of Norkin & White, Table A.1 (degrees from the anatomical zero)
AAOS = {"shoulder_flexion": 180, "shoulder_extension": 60, "shoulder_abduction": 180, "elbow_flexion": 150,
        "elbow_extension": 0, "forearm_pronation": 80, "forearm_supination": 80, "wrist_flexion": 80,
        "wrist_extension": 70}  # fmt: skip

HOLD = """
design = "paper"
horizon = 1.5
[reference]
kind = "hold"
q = [0.0, 0.3, {q3}, 0.0, 0.0]
[initial]
q = [0.0, 0.3, {q3}, 0.0, 0.0]
[supervisor]
kind = "tracking"
adaptation = true
bound = 0.02
eps_min = 0.01
[limits]
joint_ranges = "stress"  # a hold outside the wearer's range is refused otherwise (tests/test_joint_ranges.py)
[patient]
body_mass = 70.0
"""



def test_the_wearers_ranges_are_the_aaos_values_on_the_arms_joints():
    """q2 and q3 extend the shoulder and the elbow from their anatomical zeros at pi/2 (the geometry: the next
    test); q1, q4 and q5 move from q = 0."""
    ranges, source = wearer_ranges(load_links())
    d = [(math.degrees(a), math.degrees(b)) for a, b in ranges]
    assert d[0][0] == -math.inf and d[0][1] == pytest.approx(AAOS["shoulder_abduction"])  # no adduction in the table
    assert d[1] == pytest.approx((90.0 - AAOS["shoulder_flexion"], 90.0 + AAOS["shoulder_extension"]))
    assert d[2] == pytest.approx((90.0 - AAOS["elbow_flexion"], 90.0 + AAOS["elbow_extension"]))
    assert d[3] == pytest.approx((-AAOS["forearm_pronation"], AAOS["forearm_supination"]))
    assert d[4] == pytest.approx((-AAOS["wrist_extension"], AAOS["wrist_flexion"]))
    assert "AAOS" in source and "Norkin" in source


def _segment_axes(q):
    """The wearer's upper arm and forearm long axes in frame 0, by the arm's [[wearer]] rows ("along", in the
    frame of the link each is strapped to) on frames computed in the test (conftest.akb_frames)."""
    from conftest import akb_frames

    chain_rows = {w["segment"]: w for w in _links_doc()["wearer"]}
    f = akb_frames(q)
    return [f[chain_rows[s]["link"] - 1][:3, :3] @ np.array(chain_rows[s]["along"]) for s in ("upper_arm", "forearm")]


def _links_doc():
    import tomllib
    from importlib import resources

    return tomllib.loads(resources.files("exo_design.data").joinpath("links_akb.toml").read_text())


@pytest.mark.parametrize("flexion_deg", [-60.0, -20.0, 0.0, 45.0, 90.0, 150.0, 180.0])
def test_the_wearers_anatomical_angles_are_the_arms_geometry(flexion_deg):
    """Facing +x0 with gravity along -z0: the shoulder's flexion is the upper arm's angle forward from hanging
    (negative: behind, extension), and the elbow's the angle between the upper arm and the forearm, the forearm
    rising for a forward, horizontal upper arm. At the q the [[wearer_joint]] rows give for an anatomical angle,
    the segments computed from the link rows make that angle."""
    ranges, _ = wearer_ranges(load_links())
    rows = {r["link"]: r for r in _links_doc()["wearer_joint"]}

    def q_of(link, angle):  # the rows' map: positive motion is increasing q from the zero
        sign = 1.0 if rows[link]["positive"].endswith("flexion") else -1.0
        return rows[link]["zero"] + sign * math.radians(angle)

    q2 = q_of(2, flexion_deg)
    upper, _ = _segment_axes([0.0, q2, 0.0, 0.0, 0.0])
    assert math.degrees(math.atan2(upper[0], -upper[2])) == pytest.approx(flexion_deg, abs=1e-9)
    assert abs(upper[1]) < 1e-12
    if 0.0 <= flexion_deg <= 150.0:  # the elbow's range: extension 0 to flexion 150
        q3 = q_of(3, flexion_deg)
        upper, fore = _segment_axes([0.0, 0.0, q3, 0.0, 0.0])
        angle = math.degrees(math.acos(np.clip(upper @ fore / np.linalg.norm(upper) / np.linalg.norm(fore), -1, 1)))
        assert angle == pytest.approx(flexion_deg, abs=1e-7)
        if 0.0 < flexion_deg < 150.0:
            assert fore[2] > 0  # flexing raises the forearm of a forward, horizontal upper arm
        assert ranges[2][0] - 1e-12 <= q3 <= ranges[2][1] + 1e-12
    assert (ranges[1][0] - 1e-12 <= q2 <= ranges[1][1] + 1e-12) is (-60.0 <= flexion_deg <= 180.0)


def test_range_check_measures_the_margin_and_the_first_exit():
    t = np.linspace(0, 1, 11)
    q = np.zeros((11, 2))
    q[:, 1] = np.linspace(0.0, 1.0, 11)  # reaches 1.0 against a range ending at 0.75
    out = range_check(q, t, [(-1.0, 1.0), (-0.5, 0.75)])
    assert not out["inside"] and out["joint"] == 2 and out["margin"] == pytest.approx(-0.25)
    assert out["joints"][1]["left_at"] == pytest.approx(0.8)
    assert out["joints"][0]["margin"] == pytest.approx(1.0) and out["joints"][0]["left_at"] is None


@pytest.mark.parametrize("q3, inside", [(0.6, True), (1.7, False)])
def test_simulate_flags_a_run_that_leaves_the_wearers_range(tmp_path, q3, inside):
    """An elbow held at 1.7 rad (hyperextended by 0.13 rad, beyond AAOS's 0 at q3 = pi/2) leaves the wearer's range
    from the start."""
    from exo_design.sim import simulate
    from exo_design.sim.scenario import load_scenario

    p = tmp_path / "hold.toml"
    p.write_text(HOLD.format(q3=q3))
    run = simulate(scenario=load_scenario(p), compile_c=False)
    rom = run.metrics["range_of_motion"]
    assert rom["inside"] is inside and rom["table"] == "aaos"
    lo, hi = math.pi / 2 - math.radians(AAOS["elbow_flexion"]), math.pi / 2  # the elbow's range, by hand
    by_hand = min(run.q[:, 2].min() - lo, hi - run.q[:, 2].max())  # the run's own extremes against it
    if not inside:
        assert rom["joint"] == 3 and rom["margin"] == pytest.approx(by_hand, rel=1e-12)
        assert by_hand <= math.pi / 2 - 1.7 + 1e-12  # held there from t = 0 (the controller fitted to the wearer)
        assert rom["joints"][2]["left_at"] == pytest.approx(0.0, abs=1e-9)
        r = _cli("simulate", str(p), "--quiet")
        assert r.returncode == 0 and "LEFT on joint 3" in r.stdout, r.stdout + r.stderr
    else:
        assert rom["margin"] == pytest.approx(by_hand, rel=1e-12) and 0.0 < by_hand < math.pi / 2 - 0.6  # sags


def test_check_fails_a_run_that_leaves_the_wearers_range(tmp_path):
    from exo_design.check import evaluate_run
    from exo_design.design.spec import load_design
    from exo_design.requirements import load_requirements

    p = tmp_path / "hold.toml"
    p.write_text(HOLD.format(q3=1.7))
    req = tmp_path / "req.toml"
    req.write_text(f'objective = "tracking"\npass_fraction = 1.0\n[conditions]\nscenario = "{p}"\nruns = 1\nseed = 1\n'
                   '[conditions.vary]\ninitial_q = 0.0\n[design]\nbase = "paper"\n[requirements.tracking]\n'
                   'bound = 10.0\nsettle = 0.5\nrecovery = 0.0\n[variables]\neps0 = [0.02, 0.3]\n')  # fmt: skip
    row = evaluate_run(load_requirements(req), load_design("paper"), 0)
    assert row["status"] == "ok", row
    assert row["values"]["tracking"]["margin"] > 0  # the tracking itself is fine
    assert row["values"]["range_of_motion"]["margin"] < 0 and row["meets"] is False


def test_premises_hold_the_box_and_the_safe_set_to_the_wearers_ranges():
    from exo_design.design.certificate.safe_set import safe_set_section
    from exo_design.design.premises.region import parse_premises

    base = {"kind": "derived", "conditions": "clinical"}
    _, region, _ = parse_premises({**base, "range_of_motion": "aaos", "q_max": [0.4, 0.7, 1.7, 0.35, 0.05]},
                                  source="t", n=5, rho=(0.6, 1.2))  # fmt: skip
    assert region.q_max[2] == math.pi / 2 and region.range_of_motion == "aaos"  # cut at the elbow's extension end
    guarantee = {"envelope": {"x1": 0.01, "x2": 0.1, "e2": 0.1}, "invariant": True,
                 "torque_envelope": [1.0] * 5}  # fmt: skip
    section = safe_set_section(guarantee, region, "full")
    claim = section["claims"]["joint_range"]
    assert "AAOS" in claim["limits_from"]
    elbow = claim["joints"][2]
    # the device's stops are the wearer's ranges (issue 41): 150 degrees of flexion, none of extension, zero at 90
    assert elbow["limits"][0] == pytest.approx(-math.radians(60.0)) and elbow["limits"][1] == pytest.approx(math.pi / 2)
    with pytest.raises(ConfigError, match="range_of_motion"):
        parse_premises({**base, "range_of_motion": "aaos", "q_min": [-0.05, 0.25, 1.7, -0.05, -0.3],
                        "q_max": [0.4, 0.7, 1.9, 0.35, 0.05]}, source="t", n=5, rho=(0.6, 1.2))  # fmt: skip
    with pytest.raises(ConfigError, match="range_of_motion"):
        parse_premises({**base, "range_of_motion": "nowhere"}, source="t", n=5, rho=(0.6, 1.2))
