"""The wearer's arm (issue 33, item 1): de Leva's segments, strapped to the links, in every form.

The independent routes: de Leva's printed Table 4 (typed here from the paper, not read from the package's data
file); a forward kinematics of the modified Denavit-Hartenberg rows written out below in numpy, whose potential's
finite-difference gradient is the wearer's gravity torque; Pinocchio on the loaded arm written to URDF; the
additive route (the wearer-only chain added to a form) against the exact composition into the links; energy
conservation of the loaded arm's passive motion.
"""

from __future__ import annotations

import dataclasses
import json
from fractions import Fraction

import numpy as np
import pinocchio as pin
import pytest
from conftest import cli_here as _cli
from conftest import pin_configuration, random_states

import exo_design as ex
from exo_design import ConfigError
from exo_design.model.chain import chain_of
from exo_design.model.links import load_links
from exo_design.model.urdf import write_urdf
from exo_design.patient import Patient, parse_patient, segments, wearing, worn

# de Leva (1996), Table 4, as printed: mass (% of body mass), CM (% of the length from the proximal end),
# radii of gyration (% of the length: sagittal, transverse, longitudinal), and the reference lengths (mm)
PRINTED = {
    "male": {"upper_arm": (2.71, 57.72, (28.5, 26.9, 15.8), 281.7), "forearm": (1.62, 45.74, (27.6, 26.5, 12.1), 268.9),
             "hand": (0.61, 79.00, (62.8, 51.3, 40.1), 86.2)},
    "female": {"upper_arm": (2.55, 57.54, (27.8, 26.0, 14.8), 275.1),
               "forearm": (1.38, 45.59, (26.1, 25.7, 9.4), 264.3), "hand": (0.56, 74.74, (53.1, 45.4, 33.5), 78.0)},
}  # fmt: skip
STATURE_REF = {"male": 1.741, "female": 1.735}



def test_the_patient_command_writes_the_published_fractions(tmp_path):
    out = tmp_path / "p.json"
    r = _cli("patient", "--body-mass", "100", "--stature", "1.85", "--sex", "male", "--json", str(out))
    assert r.returncode == 0, r.stderr
    assert "de Leva" in r.stdout and "kg m^2" in r.stdout and "upper arm on link 2" in r.stdout
    doc = json.loads(out.read_text())
    assert doc["table"]["name"] == "de_leva_1996" and "1996" in doc["table"]["source"]
    for row in doc["segments"]:
        mass_pct, com_pct, radii_pct, length_mm = PRINTED["male"][row["name"]]
        assert row["mass_kg"] == pytest.approx(mass_pct, rel=1e-9)  # percent of 100 kg
        assert row["mass_fraction"] == pytest.approx(mass_pct / 100, rel=1e-9)
        assert row["length_m"] == pytest.approx(length_mm / 1000 * 1.85 / 1.741, rel=1e-12)
        assert row["com_fraction"] == pytest.approx(com_pct / 100, rel=1e-12)
        got = list(row["radius_of_gyration_fraction"].values())
        assert got == pytest.approx([r / 100 for r in radii_pct], rel=1e-12)
    assert doc["total_mass_kg"] == pytest.approx(4.94, rel=1e-12)  # the "about 4.9 kg" for 100 kg


@pytest.mark.parametrize("sex", ["female", "male"])
def test_segments_follow_the_printed_table_for_both_sexes(sex):
    p = Patient(body_mass=61.0, stature=1.62, sex=sex)
    for s in segments(p):
        mass_pct, com_pct, radii_pct, length_mm = PRINTED[sex][s.name]
        length = length_mm / 1000 * 1.62 / STATURE_REF[sex]
        assert s.mass == pytest.approx(61.0 * mass_pct / 100, rel=1e-12)
        assert s.com == pytest.approx(length * com_pct / 100, rel=1e-12)
        assert s.inertia == pytest.approx([s.mass * (length * r / 100) ** 2 for r in radii_pct], rel=1e-12)
    # the default stature is the table's reference subject of that sex
    assert parse_patient({"body_mass": 70.0, "sex": sex}, file="t").stature == STATURE_REF[sex]


def _mdh(alpha_deg: float, a: float, d: float, q: float) -> np.ndarray:
    ca_, sa = np.cos(np.radians(alpha_deg)), np.sin(np.radians(alpha_deg))
    cq, sq = np.cos(q), np.sin(q)
    Rx = np.array([[1, 0, 0, 0], [0, ca_, -sa, 0], [0, sa, ca_, 0], [0, 0, 0, 1.0]])
    Tx = np.eye(4)
    Tx[0, 3] = a
    Rz = np.array([[cq, -sq, 0, 0], [sq, cq, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    Tz = np.eye(4)
    Tz[2, 3] = d
    return Rx @ Tx @ Rz @ Tz


# the AKB rows (alpha_{i-1} deg, a_{i-1} m, d_i m), MODEL_NOTES section 6; joint 6 held at 0
ROWS = [(0, 0, 0), (-90, 0, 0.2435), (0, 0.4318, -0.0934), (90, -0.0203, 0.4331), (-90, 0, 0), (90, 0, 0)]
# where the segments hang (link, proximal, long axis, flexion axis), as the shipped table's [[wearer]] rows say
CUFFS = {"upper_arm": (2, (0, 0, 0), (1, 0, 0)), "forearm": (3, (0, 0, 0), (0, -1, 0)), "hand": (6, (0, 0, 0), (0, 0, 1))}


def _segment_potential(q: np.ndarray, patient: Patient) -> float:
    """sum m g z_com of the segments, by a forward kinematics of the rows written above (J)."""
    frames, T = [], np.eye(4)
    for i, (al, a, d) in enumerate(ROWS):
        T = T @ _mdh(al, a, d, q[i] if i < 5 else 0.0)
        frames.append(T)
    V = 0.0
    for s in segments(patient):
        link, prox, along = CUFFS[s.name]
        c = frames[link - 1] @ np.array([*(np.array(prox) + s.com * np.array(along)), 1.0])
        V += s.mass * 9.81 * c[2]
    return V


def test_gravity_differs_by_the_segments_moments_at_the_reference_pose():
    from exo_design.sim.hybrid import bare_plant, plant_model
    from exo_design.sim.scenario import load_scenario

    bare = bare_plant(load_scenario("clinical"))  # the arm alone (the scenario carries a default wearer)
    loaded = plant_model(load_scenario("clinical", ["patient.body_mass=120", "patient.stature=1.741"]))
    patient = Patient(body_mass=120.0, stature=1.741, sex="male")
    for q in (np.array([0.0, 0.3, 0.6, 0.0, 0.0]), np.array([0.35, 0.9, 1.4, 0.3, -0.25])):  # the reach's ends
        h = 1e-6
        grad = np.array([(_segment_potential(q + h * e, patient) - _segment_potential(q - h * e, patient)) / (2 * h)
                         for e in np.eye(5)])  # fmt: skip
        diff = loaded.gravload(q) - bare.gravload(q)
        assert np.abs(diff - grad).max() < 1e-7, (diff, grad)
        assert abs(diff[1]) > 10.0  # joint 2 carries the arm's weight: some 16 N m for 120 kg at the start pose


def test_the_loaded_arm_agrees_with_pinocchio_and_the_additive_route(tmp_path):
    patient = Patient(body_mass=100.0, stature=1.85, sex="male")
    chain = worn(load_links(), patient)
    path = write_urdf(chain, tmp_path / "worn.urdf")
    pm = pin.buildModelFromUrdf(str(path))
    pm.armature = np.array([float(chain.bodies[i].motor_inertia * chain.bodies[i].gear_ratio ** 2)
                            for i in chain.moving])  # fmt: skip
    pm.gravity.linear = np.array([float(g) for g in chain.gravity])
    pd = pm.createData()
    exact = ex.build_model("links", links=chain, engine="recursive")
    added = wearing(ex.build_model("links", engine="recursive"), patient)
    worst = {"M": 0.0, "h": 0.0, "added": 0.0}
    for q, qd, _, tau in random_states(chain):
        qp = pin_configuration(pm, q)
        Mp = pin.crba(pm, pd, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        h_pin = pin.rnea(pm, pd, qp, qd, np.zeros(pm.nv))
        worst["M"] = max(worst["M"], float(np.abs(exact.inertia(q) - Mp).max()))
        worst["h"] = max(worst["h"], float(np.abs(exact.coriolis(q, qd) @ qd + exact.gravload(q) - h_pin).max()))
        worst["added"] = max(worst["added"], float(np.abs(added.fdyn(q, qd, tau) - exact.fdyn(q, qd, tau)).max()),
                             float(np.abs(added.inertia(q) - Mp).max()))  # fmt: skip
    assert max(worst.values()) < 1e-10, worst


def test_segments_are_composed_exactly_into_their_links():
    patient = Patient(body_mass=80.0, stature=1.7, sex="female")
    bare, loaded = chain_of(load_links()), worn(load_links(), patient)
    seg = {s.name: s for s in segments(patient)}
    for link, name in ((2, "upper_arm"), (3, "forearm"), (6, "hand")):
        b, w = bare.bodies[link - 1], loaded.bodies[link - 1]
        assert w.mass == b.mass + Fraction(repr(seg[name].mass))  # exact fractions, as the URDF lumping is
        assert float(w.mass) == pytest.approx(float(b.mass) + seg[name].mass, rel=1e-15)
    for link in (1, 4, 5):
        assert loaded.bodies[link - 1] == bare.bodies[link - 1]


def test_the_carrying_form_conserves_energy():
    """A passive motion (tau = 0) of the full form carrying a wearer keeps its energy (RK4, 0.5 s)."""
    model = wearing(ex.build_model("full"), Patient(body_mass=90.0, stature=1.8, sex="male"))
    q, qd = np.array([0.2, 0.5, -0.4, 0.3, 0.6]), np.array([0.5, -0.3, 0.4, 0.2, -0.6])
    E0, dt = float(model.energy(q, qd)), 1e-3

    def f(x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[5:], model.fdyn(x[:5], x[5:], np.zeros(5))])

    x = np.concatenate([q, qd])
    for _ in range(500):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert abs(float(model.energy(x[:5], x[5:])) - E0) < 1e-8 * max(1.0, abs(E0))
    assert np.abs(x[:5] - q).max() > 0.05  # it did move


def test_a_scenario_with_a_patient_runs_and_records_it(tmp_path):
    from exo_design.sim.hybrid import simulate
    from exo_design.sim.results import load_result
    from exo_design.sim.scenario import load_scenario

    sc = load_scenario("clinical", ["patient.body_mass=120", "horizon=6.0"])
    r = simulate(scenario=sc, compile_c=False)
    assert r.patient.startswith("male, 120 kg")
    r.to_netcdf(tmp_path / "r.nc")
    assert load_result(tmp_path / "r.nc").patient == r.patient
    bare = simulate(scenario=dataclasses.replace(load_scenario("clinical", ["horizon=6.0"]), patient=None),
                    compile_c=False)  # fmt: skip
    # the wearer's weight shows in the wrist joint's torque, which the paper's design holds at some 0.15 N m bare
    assert np.abs(r.tau[:, 4]).max() > 5 * np.abs(bare.tau[:, 4]).max()


@pytest.mark.parametrize("args, field", [
    (("--body-mass", "-5"), "--body-mass"), (("--body-mass", "1e308"), "--body-mass"),
    (("--body-mass", "nan"), "--body-mass"), (("--body-mass", "70", "--sex", "other"), "--sex"),
    (("--body-mass", "70", "--table", "winter"), "--table"), (("--body-mass", "70", "--stature", "7"), "--stature"),
])  # fmt: skip
def test_bad_patients_exit_2_naming_the_option(args, field):
    r = _cli("patient", *args)
    assert r.returncode == 2 and field in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_a_mapping_to_a_missing_link_and_an_arm_without_one_are_refused(tmp_path):
    text = (load_links().source and open(load_links().source).read()).replace("link = 6\n", "link = 9\n")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=r"wearer\[3\]\.link"):
        load_links(bad)
    r = _cli("simulate", "second-arm", "--set", "patient.body_mass=80")
    assert r.returncode == 2 and "patient" in r.stderr and "[[wearer]]" in r.stderr, r.stderr
    r = _cli("simulate", "clinical", "--set", "patient.body_mass=0")
    assert r.returncode == 2 and "patient.body_mass" in r.stderr, r.stderr
    with pytest.raises(ConfigError, match=r"patient\.segments\.hand\.com"):
        parse_patient({"body_mass": 70.0, "segments": {"hand": {"com": 0.5}}}, file="t")


def test_explicit_segment_values_replace_the_tables():
    p = parse_patient({"body_mass": 70.0, "sex": "female", "segments": {"forearm": {"mass": 1.5, "length": 0.25}}},
                      file="t")  # fmt: skip
    fa = {s.name: s for s in segments(p)}["forearm"]
    assert (fa.mass, fa.length) == (1.5, 0.25) and fa.origin.startswith("given")
    assert fa.com == pytest.approx(0.25 * 0.4559, rel=1e-12)


def test_the_audit_prints_where_the_wearer_is_strapped():
    r = _cli("audit")
    assert r.returncode == 0, r.stderr
    (line,) = [ln for ln in r.stdout.splitlines() if ln.startswith("link data: wearer:")]
    assert "upper arm on link 2" in line and "forearm on link 3" in line and "hand on link 6" in line


@pytest.mark.parametrize("form", ["full", "paper", "printed", "links"])
def test_every_form_carries_the_same_wearer(form):
    """Loaded minus bare is the wearer-only chain's M and G in every form: ``full`` by changes of its constants
    (its structure holds the wearer), ``paper`` and ``printed`` by added terms, ``links`` either way."""
    from exo_design.patient.wearer import wearer_only

    patient = Patient(body_mass=85.0, stature=1.78, sex="female")
    base = ex.build_model(form, **({"engine": "recursive"} if form == "links" else {}))
    loaded = wearing(base, patient)
    alone = ex.build_model("links", links=wearer_only(load_links(), patient), engine="recursive")
    assert (loaded.p.size == base.p.size) == (form == "full")  # the constants' route keeps the constants
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = rng.uniform(-np.pi, np.pi, 5), rng.uniform(-2, 2, 5)
        assert np.abs(loaded.inertia(q) - base.inertia(q) - alone.inertia(q)).max() < 1e-10
        assert np.abs(loaded.gravload(q) - base.gravload(q) - alone.gravload(q)).max() < 1e-10
        h = [m.coriolis(q, qd) @ qd + m.gravload(q) for m in (loaded, base, alone)]
        assert np.abs(h[0] - h[1] - h[2]).max() < 1e-10


def test_links_export_writes_the_arm_a_patient_wears(tmp_path):
    """`exo-design links export --body-mass ...` writes the loaded arm; Pinocchio's model of that file is the
    recursive engine's of `worn` (1e-10), and the bare export's differs by the wearer."""
    out = tmp_path / "worn.urdf"
    r = _cli("links", "export", "--urdf", str(out), "--body-mass", "90", "--stature", "1.8", "--sex", "female")
    assert r.returncode == 0 and "worn by a patient: female, 90 kg" in r.stdout, r.stderr
    chain = worn(load_links(), Patient(body_mass=90.0, stature=1.8, sex="female"))
    exact = ex.build_model("links", links=chain, engine="recursive")
    pm = pin.buildModelFromUrdf(str(out))
    pm.armature = np.array([float(chain.bodies[i].motor_inertia * chain.bodies[i].gear_ratio ** 2)
                            for i in chain.moving])  # fmt: skip
    pm.gravity.linear = np.array([float(g) for g in chain.gravity])
    pd = pm.createData()
    for q, *_ in random_states(chain, count=10, seed=4):
        qp = pin_configuration(pm, q)
        Mp = pin.crba(pm, pd, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert np.abs(exact.inertia(q) - Mp).max() < 1e-10
        assert np.abs(exact.gravload(q) - pin.computeGeneralizedGravity(pm, pd, qp)).max() < 1e-10
    r = _cli("links", "export", "--urdf", str(tmp_path / "x.urdf"), "--sex", "female")
    assert r.returncode == 2 and "--body-mass" in r.stderr
