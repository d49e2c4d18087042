"""Feasibility first (issue 32, item 1): the torque that holding the region's references needs, against the limits.

The bound is checked against a hand computation at one state (the notes' reference values of M and G at q = 0),
against the model at random and adversarial points of the clinical region, the plant set and both ends of the fault
set, and its witnesses are re-evaluated by the casadi model. The certificate's claim, its words and `verify`'s
refusal of a tampered need or witness are checked through the command line.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import cli_here as _cli

from exo_design.config import ConfigError
from exo_design.design.premises import PlantSet, Region, derived_cached, parse_premises
from exo_design.design.premises.derive import holding_bounds
from exo_design.design.premises.feasibility import check_witness, feasibility_section
from exo_design.design.spec import load_design
from exo_design.model.core import build_model
from exo_design.parameters import load_parameters

DERIVED = ['premises.kind="derived"', 'premises.conditions="clinical"']
RHO = (0.6, 1.2)



def _point(q, *, qd_max=0.0, qdd_max=0.0, qdd_joint=None):
    z = tuple(float(x) for x in q)
    return Region(q_min=z, q_max=z, qd_max=qd_max, qdd_max=qdd_max, x1_max=0.1, x2_max=0.1, e2_max=0.1,
                  qdd_joint_max=qdd_joint)  # fmt: skip


PAPER = PlantSet(plant="paper", controller="paper", tolerance=0.0, rho_min=0.6, rho_max=1.2, friction=0.3)
# the notes' reference values at q = 0 (model "paper", corrected constants): row 2 of M and G2
M2_AT_0, G2_AT_0 = np.array([-0.11063, 6.7735, 0.3245, 0.0, 0.0]), -36.951


def test_the_need_matches_a_hand_computation_at_one_state():
    """At q = 0 with qd_d = 0 the need is |G_2| + sup |M_2,: qdd_d| + friction: ||M_2,:|| a on the ball, and
    |M_2,:| . box on the per-joint box when that is smaller; the witness attains it."""
    a = 2.0
    h = holding_bounds(_point(np.zeros(5), qdd_max=a), PAPER)[1]
    by_hand = abs(G2_AT_0) + a * float(np.linalg.norm(M2_AT_0)) + PAPER.friction  # 36.951 + 2 x 6.7822 + 0.3
    assert h["bound"] == pytest.approx(by_hand, rel=2e-5)  # the notes' five digits
    assert h["witness"]["torque"] == pytest.approx(h["bound"], rel=1e-5)  # a point region: the bound is exact
    box = (0.1,) * 5
    hb = holding_bounds(_point(np.zeros(5), qdd_max=a, qdd_joint=box), PAPER)[1]
    by_hand = abs(G2_AT_0) + float(np.abs(M2_AT_0) @ np.array(box)) + PAPER.friction  # the box is the smaller
    assert hb["bound"] == pytest.approx(by_hand, rel=2e-5)
    assert hb["witness"]["torque"] == pytest.approx(hb["bound"], rel=1e-5)
    w = hb["witness"]
    # along sign(M_2,:) on the box (M_24 = M_25 = 0 at q = 0: those joints do not matter), at rest
    assert np.abs(w["qdd"])[:3] == pytest.approx(box[:3], rel=1e-12) and w["qd"] == pytest.approx([0.0] * 5, abs=0.0)
    assert check_witness(w, joint=1, plant="paper") is None


@pytest.fixture(scope="module")
def clinical():
    _, region, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=RHO)
    return region, pset, derived_cached(region, pset)  # the premises' test derives the same, once (cache)


def _box_plant(pset, rng, signs=None):
    table = load_parameters(which="corrected")
    plant = build_model(pset.plant)
    names = [s.name for s in plant.sym.constants]
    s = rng.choice([-1.0, 1.0], size=len(names)) if signs is None else signs
    vals = {k: table.nominal[k] + pset.tolerance * x * table.tolerance[k] for k, x in zip(names, s, strict=True)}
    return plant.with_params(table.replace(**vals))


def _in_set(rng, k, radius, box):
    """k points of the ball of ``radius`` intersected with the box |x_j| <= box_j (a third on the box's vertices,
    shrunk into the ball)."""
    x = rng.normal(size=(k, 5))
    x *= radius * rng.uniform(0, 1, size=(k, 1)) ** 0.2 / np.linalg.norm(x, axis=1, keepdims=True)
    x = np.clip(x, -box, box)
    v = np.where(rng.uniform(size=(k, 5)) < 0.5, -box, box)
    v *= np.minimum(1.0, radius / np.linalg.norm(v, axis=1, keepdims=True))
    return np.where(rng.uniform(size=(k, 1)) < 1 / 3, v, x)


def test_the_need_bounds_the_holding_torque_over_the_region_plants_and_faults(clinical):
    region, pset, d = clinical
    need = np.array([h["bound"] for h in d.holding])
    rng = np.random.default_rng(32)
    lo, hi = np.array(region.q_min), np.array(region.q_max)
    bd, ba = np.array(region.qd_joint_max), np.array(region.qdd_joint_max)
    worst = np.zeros(5)
    for _ in range(12):
        plant = _box_plant(pset, rng)
        q = lo + (hi - lo) * rng.uniform(size=(2000, 5))
        q = np.where(rng.uniform(size=q.shape) < 0.3, np.where(rng.uniform(size=q.shape) < 0.5, lo, hi), q)
        qd, qdd = _in_set(rng, 2000, region.qd_max, bd), _in_set(rng, 2000, region.qdd_max, ba)
        M = plant.inertia(q)
        # adversarial accelerations: per joint i, along sign(M_i,:) on the box, shrunk into the ball
        i = rng.integers(0, 5, size=2000)
        v = np.sign(M[np.arange(2000), i]) * ba * np.where(rng.uniform(size=(2000, 1)) < 0.5, -1.0, 1.0)
        v *= np.minimum(1.0, region.qdd_max / np.linalg.norm(v, axis=1, keepdims=True))
        qdd = np.where(rng.uniform(size=(2000, 1)) < 0.5, v, qdd)
        tau = np.einsum("pab,pb->pa", M, qdd) + np.einsum("pab,pb->pa", plant.coriolis(q, qd), qd) + plant.gravload(q)
        for rho in (pset.rho_min, pset.rho_max):  # the fault set's ends: the command that holds the reference
            cmd = (np.abs(tau) + pset.friction) / rho
            assert (cmd <= need / pset.rho_min).all(), (cmd.max(axis=0), need / pset.rho_min)
        worst = np.maximum(worst, (np.abs(tau) + pset.friction).max(axis=0))
    assert (worst <= need).all()
    assert worst[1] >= 0.97 * need[1] and worst[2] >= 0.9 * need[2]  # the gravity joints: the bound is tight
    wit = np.array([h["witness"]["torque"] for h in d.holding])
    assert (wit <= need).all()
    assert (wit[:3] >= 0.97 * need[:3]).all()  # the bracket of the arm's joints is narrow (1.9, 0.3, 0.2 % measured)


def test_each_witness_is_a_state_of_the_sets_that_the_model_confirms(clinical):
    region, pset, d = clinical
    reg = dataclasses.asdict(region)
    for i, h in enumerate(d.holding):
        w = h["witness"]
        assert check_witness(w, joint=i, plant=pset.plant, region=reg, tolerance=pset.tolerance,
                             friction=pset.friction) is None  # fmt: skip
        names = list(w["constants"])
        table = load_parameters(which="corrected")
        signs = [round((w["constants"][k] - table.nominal[k]) / table.tolerance[k]) if table.tolerance[k] else 0.0
                 for k in names]  # fmt: skip
        plant = _box_plant(pset, None, signs=np.array(signs, dtype=float))  # the same plant, rebuilt by its vertex
        tau = (plant.inertia(w["q"]) @ w["qdd"] + plant.coriolis(w["q"], w["qd"]) @ w["qd"] + plant.gravload(w["q"]))
        assert float(tau[i]) == pytest.approx(w["tau_ff"], rel=1e-9, abs=1e-12)
        assert w["torque"] == pytest.approx(abs(w["tau_ff"]) + pset.friction, rel=1e-12)
    bad = copy.deepcopy(d.holding[1]["witness"])
    bad["tau_ff"] *= 1.01
    assert "recorded" in check_witness(bad, joint=1, plant=pset.plant)
    bad = copy.deepcopy(d.holding[1]["witness"])
    bad["qdd"] = [3.0 * x for x in bad["qdd"]]
    assert "outside" in check_witness(bad, joint=1, plant=pset.plant, region=reg) or "exceeds" in check_witness(
        bad, joint=1, plant=pset.plant, region=reg)  # fmt: skip
    bad = copy.deepcopy(d.holding[1]["witness"])
    bad["q"] = [float("nan")] * 5
    assert "finite" in check_witness(bad, joint=1, plant=pset.plant)


def test_the_section_decides_by_the_bracket_and_gives_the_fault_set_the_drives_allow(clinical):
    _, _, d = clinical
    need = [h["bound"] for h in d.holding]
    wit = [h["witness"]["torque"] for h in d.holding]
    lim = (5.0, 80.0, 20.0, 2.0, 2.0)
    s = feasibility_section(d.holding, limits=lim, rho_min=0.6, rho_max=1.2)
    allowed = max(n / x for n, x in zip(need, lim, strict=True))
    assert s["rho_min_allowed"] == pytest.approx(allowed, rel=1e-12)
    assert s["rho_min_witness"] == pytest.approx(max(w / x for w, x in zip(wit, lim, strict=True)), rel=1e-12)
    assert s["holds"] is False and s["rho_min_witness"] > 0.6  # joint 2's lost gravity at rho_min = 0.6
    assert any("joint 2" in r and "no controller" in r for r in s["reasons"])
    assert all(e["margin"] == pytest.approx(e["limit"] - e["need"], rel=1e-12) for e in s["joints"])
    ok = feasibility_section(d.holding, limits=lim, rho_min=allowed * (1 + 1e-9), rho_max=1.2)
    assert ok["holds"] is True and not ok["reasons"]  # the largest fault set the drives allow is feasible
    mid = feasibility_section(d.holding, limits=lim, rho_min=0.5 * (allowed + s["rho_min_witness"]), rho_max=1.2)
    assert mid["holds"] is None and "not decided" in " ".join(mid["reasons"])
    none = feasibility_section(d.holding, limits=None, rho_min=0.6, rho_max=1.2)
    assert none["holds"] is None and none["rho_min_allowed"] is None


@pytest.fixture(scope="module")
def cert_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("feasibility") / "c.json"
    r = _cli("certify", "clinical-tuned", *[x for s in DERIVED for x in ("--set", s)], "--json", str(out))
    assert r.returncode == 1, r.stdout + r.stderr  # not certified
    return out, r.stdout


def test_certify_states_feasibility_and_verify_rechecks_it(cert_file, tmp_path):
    path, stdout = cert_file
    doc = json.loads(path.read_text())
    f = doc["feasibility"]
    # the drives of issue 41, (15, 140, 35, 5, 5) N m, hold the arm's references at rho_min = 0.6 (they were 80 N m
    # on joint 2, which needed 81.1): feasible, with each joint's need below its limit by the sound bound
    assert f["holds"] is True and doc["verdict"] == "not certified"
    assert not any(r.startswith("feasibility: no controller meets these limits") for r in doc["reasons"])
    assert all(e["need"] <= e["limit"] for e in f["joints"]) and f["joints"][1]["need"] > 80.0
    line = next(x for x in stdout.splitlines() if "feasibility" in x)
    assert line.split(None, 1)[1].startswith("holds at rho_min = 0.6"), line
    r = _cli("verify", str(path))
    assert r.returncode == 0, r.stdout + r.stderr
    d2 = copy.deepcopy(doc)  # a halved need on joint 2 and a witness of joint 3 moved out of the region
    d2["feasibility"]["joints"][1]["need"] *= 0.5
    d2["feasibility"]["joints"][2]["witness"]["qdd"][2] *= 3.0
    p = tmp_path / "tampered.json"
    p.write_text(json.dumps(d2))
    r = _cli("verify", str(p))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "feasibility.joints[1].need" in r.stdout, r.stdout
    assert "feasibility.joints[2].witness: the witness's rate or acceleration is outside" in r.stdout, r.stdout


@pytest.mark.parametrize("field", ["q", "qdd", "constants", "tau_ff", "friction", "torque"])
def test_verify_refuses_a_witness_value_of_the_wrong_type(cert_file, tmp_path, field):
    """Issue 41 item 8: a string, null, a list or an object where the witness holds a number, a vector or the
    constants is refused (exit 1, naming the witness), never an internal error (exit 4)."""
    path, _ = cert_file
    doc = json.loads(path.read_text())
    for k, bad in enumerate(("a string", None, [], [1.0, "x"], {"a": 1.0})):
        d2 = copy.deepcopy(doc)
        d2["feasibility"]["joints"][1]["witness"][field] = bad
        p = tmp_path / f"bad{k}.json"
        p.write_text(json.dumps(d2))
        r = _cli("verify", str(p))
        assert r.returncode == 1, (field, bad, r.stdout + r.stderr)
        assert "feasibility.joints[1].witness" in r.stdout and "Traceback" not in r.stderr, (field, bad, r.stdout)


def test_verify_refuses_a_certificate_with_a_duplicate_key(cert_file, tmp_path):
    """Two "verdict" entries, the first "certified": JSON readers disagree about which counts, so the certificate
    is refused (exit 2, naming the file and the key), wherever the duplicate sits."""
    path, _ = cert_file
    text = path.read_text()
    top = text.replace('{', '{"verdict": "certified", ', 1)
    inner = text.replace('"feasibility": {', '"feasibility": {"holds": true, ', 1)
    for k, t in enumerate((top, inner)):
        p = tmp_path / f"dup{k}.json"
        p.write_text(t)
        r = _cli("verify", str(p))
        assert r.returncode == 2, r.stdout + r.stderr
        assert str(p) in r.stderr and "twice in one object" in r.stderr and len(r.stderr.splitlines()) == 1


@pytest.mark.parametrize(("value", "why"), [("[0.2, 0.3]", "5"), ("[0.2, 0.3, 0.5, -0.1, 0.1]", ""),
                                            ('"fast"', ""), ("[1e308, 0.3, 0.5, 0.1, 0.1]", "")])  # fmt: skip
def test_bad_per_joint_reference_bounds_name_the_field(value, why):
    with pytest.raises(ConfigError) as exc:
        load_design("clinical-tuned", [*DERIVED, f"premises.qd_joint_max={value}"])
    assert exc.value.key == "premises.qd_joint_max", exc.value
    assert why in str(exc.value)


def test_the_clinical_scenario_stays_inside_the_per_joint_reference_bounds():
    """The per-joint bounds are the minimum-jerk moves' closed forms (15/8 and 10/sqrt(3) times the move over the
    time), the first move lengthened by the largest donning offset (the reference starts at the measured pose),
    rounded up: the worst donned reference stays inside them, and a faster move breaks them, by name."""
    from conftest import worst_donned_clinical

    from exo_design.sim.envelope import envelope_breaches
    from exo_design.sim.reference import reference_values

    des = load_design("clinical-tuned", DERIVED)
    sc = dataclasses.replace(worst_donned_clinical(), patient=None)  # the wearer: its own envelope line
    t = np.linspace(0.0, sc.horizon, 20001)
    _, qd, qdd = reference_values(sc.reference, t)
    assert (np.abs(qd).max(axis=0) <= np.array(des.region.qd_joint_max)).all()
    assert (np.abs(qdd).max(axis=0) <= np.array(des.region.qdd_joint_max)).all()
    assert (np.abs(qd).max(axis=0) >= 0.97 * np.array(des.region.qd_joint_max)).all()  # rounded up, not padded
    assert envelope_breaches(sc, des) == []
    tight = load_design("clinical-tuned", [*DERIVED, "premises.qd_joint_max=[0.1, 0.376, 0.501, 0.188, 0.157]"])
    assert any(b.startswith("joint 1's reference rate") for b in envelope_breaches(sc, tight))
    assert math.isfinite(des.region.qdd_joint_max[0])


def test_the_report_puts_the_need_beside_the_simulated_peaks(clinical):
    from types import SimpleNamespace

    from exo_design.report.premises import feasibility_table

    _, _, d = clinical
    s = feasibility_section(d.holding, limits=(5.0, 80.0, 20.0, 2.0, 2.0), rho_min=0.6, rho_max=1.2)
    run = SimpleNamespace(rho=np.array([1.0, 1.0, 0.75]), metrics={"peak_abs_tau": [4.0, 70.0, 9.0, 0.1, 0.2]})
    text = feasibility_table(s, {"run": run})
    rows = [r for r in text.splitlines() if r.startswith("| 2 |")]
    assert len(rows) == 1
    need2 = s["joints"][1]["need"]
    assert f"{need2 * 0.6 / 0.75:.3g}" in rows[0] and "70" in rows[0]  # the need at the run's rho, its peak
    assert "No controller meets these limits" in text and "joint 2" in text


def test_the_wearers_box_holds_every_drawn_wearers_change_of_the_constants():
    """The wearers enter the feasibility check as a box of the full form's constants' changes: every wearer the
    clinical requirements draw (with the segments' spread) moves the constants inside it, as wearing's own fit of
    the loaded arm gives them (route 1, checked there against the wearer's M, G and C qd + G to 1e-9)."""
    from exo_design.campaign import draw
    from exo_design.design.premises.wearers import wearer_box
    from exo_design.model.core import build_model
    from exo_design.model.links import load_links
    from exo_design.patient.population import patient_from_inputs
    from exo_design.patient.wearer import _as_constants, wearer_only
    from exo_design.requirements import load_requirements

    req = load_requirements("clinical")
    box = wearer_box(req.conditions.patient)
    lo, hi = np.array(box.low), np.array(box.high)
    base, arm = build_model("full"), load_links()
    assert tuple(base.params.names) == box.names
    for i in range(12):
        who = patient_from_inputs(draw(req.conditions, i)["patient"])
        dp = _as_constants(base, wearer_only(arm, who))
        assert dp is not None and (lo <= dp).all() and (dp <= hi).all(), who.label()
    g1 = box.names.index("g1")
    assert lo[g1] < -20.0 and hi[g1] < -3.0  # the shoulder's gravity constant: some 4 to 22 N m more for a wearer


def test_the_wearers_feasibility_bounds_the_populations_need_and_verify_rechecks_it(cert_file, tmp_path):
    """feasibility.wearers: the sound need over the plant set carrying any wearer bounds the need the population's
    drawn wearers have along the clinical reference (exo_design.report.patient.population_need at rho = 0.6, which
    tests/test_population.py recomputes with Pinocchio), holds on the drives of issue 41, would not on the previous
    (joint 2's 80 N m), and verify refuses a witness moved outside the widened box or a tampered shift."""
    from exo_design.report.patient import population_need

    path, stdout = cert_file
    doc = json.loads(path.read_text())
    w = doc["feasibility"]["wearers"]
    assert w["holds"] is True and w["population"]["body_mass"] == [45.0, 120.0] and w["population"]["spread"] == 0.2
    sampled = population_need((15.0, 140.0, 35.0, 5.0, 5.0), rho=(0.6, 0.6), draws=60, seed=5)
    worst = np.max([d["need"] for d in sampled["draws"]], axis=0)
    need = np.array([e["need"] for e in w["joints"]])
    assert (need >= worst).all() and need[1] > 80.0 > worst[1] * 0.7
    assert all(e["need"] <= e["limit"] for e in w["joints"])
    assert "with the wearers (45-120 kg, spread 0.2) it holds" in stdout
    for k, change in enumerate(("witness", "shift")):
        d2 = copy.deepcopy(doc)
        if change == "witness":
            d2["feasibility"]["wearers"]["joints"][1]["witness"]["constants"]["g1"] -= 30.0
        else:
            d2["feasibility"]["wearers"]["constants_shift"]["g1"] = [0.0, 0.0]
        p = tmp_path / f"t{k}.json"
        p.write_text(json.dumps(d2))
        r = _cli("verify", str(p))
        assert r.returncode == 1 and "feasibility.wearers" in r.stdout, (change, r.stdout + r.stderr)
