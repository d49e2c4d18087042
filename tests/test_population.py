"""A population of wearers (issue 33, item 4): campaigns and checks that draw patients, and the pass fraction per
patient stratum.

Independent routes: the draws against their intervals and against a campaign without wearers (the other draws
must not move); the strata's counts and fractions against the rows they summarise.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import REST_START

from exo_design import ConfigError
from exo_design.campaign import _variant, draw, load_campaign

SCENARIO = """
design = "paper"
horizon = 2.0
[reference]
kind = "minimum_jerk"
times = [0.0, 1.5]
waypoints = [[0.0, 0.3, 0.6, 0.0, 0.0], [0.2, 0.6, 1.0, 0.1, -0.1]]
""" + REST_START + """[[fault]]
time = 1.0
kind = "effectiveness"
rho = 0.8
[[interaction]]
kind = "voluntary"
torque = [0.0, 1.0, 0.0, 0.0, 0.0]
"""


def _campaign(tmp_path, vary: str, runs: int = 6):
    (tmp_path / "s.toml").write_text(SCENARIO)
    p = tmp_path / "c.toml"
    p.write_text(f'scenario = "s.toml"\nruns = {runs}\nseed = 3\n[vary]\nrho = [0.7, 0.9]\ninitial_q = 0.01\n{vary}')
    return load_campaign(p)


def test_a_campaign_draws_wearers_and_leaves_its_other_draws_alone(tmp_path):
    bare = _campaign(tmp_path, "")
    worn = _campaign(tmp_path, 'patient = { body_mass = [45.0, 120.0], stature = [1.5, 1.95], sex = ["female", '
                               '"male"] }\ninteraction = [0.5, 2.0]\n')  # fmt: skip
    assert bare.key != worn.key
    sexes = set()
    for i in range(40):
        a, b = draw(bare, i), draw(worn, i)
        assert {k: v for k, v in b.items() if k not in ("patient", "interaction_scale")} == a
        p = b["patient"]
        assert 45.0 <= p["body_mass"] <= 120.0 and 1.5 <= p["stature"] <= 1.95 and p["table"] == "de_leva_1996"
        assert 0.5 <= b["interaction_scale"] <= 2.0
        sexes.add(p["sex"])
        sc = _variant(worn, b)
        assert sc.patient.body_mass == p["body_mass"] and sc.patient.sex == p["sex"]
        assert sc.interactions[0].torque[1] == pytest.approx(b["interaction_scale"], rel=1e-15)
    assert sexes == {"female", "male"}
    assert "patient" not in draw(bare, 0)  # a campaign without wearers draws as before (its rows unchanged)


@pytest.mark.parametrize("vary, field", [
    ("patient = { body_mass = [10.0, 500.0] }", "vary.patient.body_mass"),
    ('patient = { body_mass = [50.0, 60.0], sex = ["x"] }', "vary.patient.sex"),
    ("patient = { body_mass = [50.0, 60.0], stature = [2.0, 1.0] }", "vary.patient.stature"),
    ('patient = { body_mass = [50.0, 60.0], table = "winter" }', "vary.patient.table"),
    ("patient = { mass = [50.0, 60.0] }", "vary.patient.body_mass"),
])  # fmt: skip
def test_bad_populations_exit_2_naming_the_field(tmp_path, vary, field):
    with pytest.raises(ConfigError) as info:
        _campaign(tmp_path, vary + "\n")
    assert info.value.key == field, str(info.value)


def test_a_check_reports_the_pass_fraction_per_patient_stratum(tmp_path):
    (tmp_path / "s.toml").write_text(SCENARIO)
    req = tmp_path / "req.toml"
    req.write_text('objective = "torque"\npass_fraction = 0.5\n[conditions]\nscenario = "s.toml"\nruns = 6\n'
                   'seed = 5\n[conditions.vary]\npatient = { body_mass = [45.0, 120.0], sex = ["female", "male"] }\n'
                   '[design]\nbase = "paper"\n[requirements.torque]\nmax = [5.0, 80.0, 20.0, 2.0, 2.0]\n'
                   '[variables]\neps0 = [0.02, 0.3]\n')  # fmt: skip
    out = tmp_path / "check.json"
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "check", str(req), "paper", "--workers", "0",
                        "--json", str(out)], capture_output=True, text=True)  # fmt: skip
    assert r.returncode in (0, 1), r.stderr
    assert "per patient stratum" in r.stdout, r.stdout
    doc = json.loads(out.read_text())
    strata, rows = doc["strata"], doc["rows"]
    assert sum(s["runs"] for s in strata) == len(rows) == 6
    for s in strata:
        lo, hi = s["body_mass"]
        members = [row for row in rows if row["inputs"]["patient"]["sex"] == s["sex"]
                   and lo <= row["inputs"]["patient"]["body_mass"] < (hi if hi is not None else 1e9)]  # fmt: skip
        assert len(members) == s["runs"]
        assert s["fraction"] == pytest.approx(sum(m["meets"] for m in members) / len(members))
        for kind, frac in s["requirements"].items():  # each requirement's share in the stratum, by the margins
            assert frac == pytest.approx(sum(m["values"][kind]["margin"] >= 0 for m in members) / len(members))
        sim = [all(m["values"][k]["margin"] >= 0 for k in m["values"] if k not in ("certified", "guaranteed"))
               for m in members]  # fmt: skip
        assert s["simulated"] == pytest.approx(sum(sim) / len(members)) and set(s["requirements"]) >= {"torque"}
    # the wearer's ranges of motion count in every row's verdict
    assert all("range_of_motion" in row["values"] for row in rows if row["status"] == "ok")


def test_the_share_of_a_population_the_drives_serve_is_the_reference_need_by_pinocchio(tmp_path):
    """population_need's per-draw need, recomputed by Pinocchio's RNEA on each drawn wearer's loaded arm (the
    link table with the segments composed in, written to URDF) along the clinical reference: the largest |tau| before
    the fault, and after it divided by rho; the shares over the bounds and per stratum follow from those."""
    import numpy as np
    import pinocchio as pin
    from conftest import pin_configuration

    from exo_design.model.links import load_links
    from exo_design.model.urdf import write_urdf
    from exo_design.patient import Patient, worn
    from exo_design.report.patient import population_need
    from exo_design.sim.reference import reference_values
    from exo_design.sim.scenario import load_scenario

    bounds = (4.5, 60.0, 14.0, 1.8, 1.8)
    res = population_need(bounds, draws=5, seed=11, samples=141, sets=('plant.form="links"',))
    sc = load_scenario("clinical")
    t = np.linspace(0.0, max(sc.reference.times), 141)
    q, qd, qdd = reference_values(sc.reference, t)
    over = []
    for i, row in enumerate(res["draws"]):
        chain = worn(load_links(), Patient(**row["patient"]))
        pm = pin.buildModelFromUrdf(str(write_urdf(chain, tmp_path / f"w{i}.urdf")))
        pm.armature = np.array([float(chain.bodies[k].motor_inertia * chain.bodies[k].gear_ratio ** 2)
                                for k in chain.moving])  # fmt: skip
        pm.gravity.linear = np.array([float(g) for g in chain.gravity])
        pd = pm.createData()
        tau = np.abs([pin.rnea(pm, pd, pin_configuration(pm, a), b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
        need = np.maximum(tau[t < row["fault_time"]].max(axis=0), tau[t >= row["fault_time"]].max(axis=0) / row["rho"])
        assert row["need"] == pytest.approx(need, rel=1e-9, abs=1e-9)
        assert 45.0 <= row["patient"]["body_mass"] <= 120.0 and 0.75 <= row["rho"] <= 0.95
        over.append(need > np.array(bounds))
    over = np.array(over)
    assert res["fraction"] == pytest.approx(over.mean(axis=0).tolist(), abs=1e-15)
    assert res["any"] == pytest.approx(float(over.any(axis=1).mean()), abs=1e-15) and 0.0 < res["any"] < 1.0
    assert sum(s["runs"] for s in res["strata"]) == 5
