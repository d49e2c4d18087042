"""A clinical specification a device can meet (issue 41): the drives sized for the wearers, the reference started at
the measured pose, and what no device can do refused before any run.

Every number is recomputed here by another route: the drives' derivation by the package's population need (which
tests/test_population.py checks against Pinocchio), the measured start's blend by finite differences and by the
encoder's reading written in numpy, the joint ranges' breach by sampling the reference by hand.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from importlib import resources

import numpy as np
import pytest
from conftest import cli_here as _cli

from exo_design.errors import ConfigError
from exo_design.sim.reference import reference_expressions, reference_values
from exo_design.sim.scenario import load_scenario
from exo_design.sim.start import measured_pose, resolve_start

RATINGS = (15.0, 140.0, 35.0, 5.0, 5.0)  # N m, the decision
DEVICE = ["implementation.sample_rate=1000.0", "implementation.delay=1", "implementation.encoder_counts=65536",
          "implementation.noise=5e-5"]  # the clinical requirements' electronics  # fmt: skip



def _data(*parts):
    return tomllib.loads(resources.files("exo_design.data").joinpath(*parts).read_text())


def _header_numbers(text: str, rho: str) -> list[float]:
    line = next(ln for ln in text.splitlines() if re.match(rf"#\s+rho = {re.escape(rho)}:", ln))
    return [float(x) for x in re.search(r"\(([^)]*)\)", line).group(1).split(",")]


def test_the_drives_ratings_are_the_populations_need_with_room_for_the_feedback():
    """The scenario's [limits], the premises' torque_max and the requirements' bounds (90 %) are the issue's
    ratings, and the scenario's header quotes what the package computes: the largest torque following the reference
    exactly takes over the population, at rho = 0.75 and 0.6, to the header's printed digits."""
    from exo_design.report.patient import drive_sizing

    sc = load_scenario("clinical")
    assert sc.torque_limits == RATINGS
    assert tuple(_data("premises", "clinical.toml")["torque_max"]) == RATINGS
    req = _data("requirements", "clinical.toml")["requirements"]["torque"]["max"]
    assert req == pytest.approx([0.9 * r for r in RATINGS], rel=1e-12)
    header = resources.files("exo_design.data").joinpath("scenarios", "clinical.toml").read_text()
    sizing = drive_sizing(RATINGS)
    for rho in ("0.75", "0.6"):
        printed, need = _header_numbers(header, rho), sizing[rho]["need"]
        assert printed == pytest.approx(need, rel=6e-3), (rho, printed, need)  # three significant digits
        assert all(n < r for n, r in zip(need, RATINGS, strict=True))  # the whole population, even at rho = 0.6
    room = sizing["0.6"]["room"]
    assert f"{100 * room[1]:.1f} % of joint 2's" in header and f"{100 * room[2]:.1f} % of joint 3's" in header
    assert 0.2 < room[1] < 0.3 and 0.25 < room[2] < 0.35  # "about 25 % of joint 2's and 30 % of joint 3's"
    # the old drives served too few: joint 2's 80 N m is below the heaviest wearers' need at rho = 0.75
    assert sizing["0.75"]["need"][1] > 80.0


def test_the_measured_start_blends_the_offset_out_by_the_first_segment():
    """q_d = first waypoint + d (1 - s) + the segments' blends: q_d(0) is the measured pose, q_d(T_1) the first
    waypoint after it, the rest unchanged; the analytic rate and acceleration are the central differences of q_d,
    and the casadi expression with a symbolic offset equals the numpy values."""
    import casadi as ca

    sc = load_scenario("clinical")
    d = np.array([0.02, -0.02, 0.015, -0.01, 0.02])
    moved = resolve_start(dataclasses.replace(sc, q0=tuple(np.asarray(sc.q0) + d)))
    ref = moved.reference
    assert ref.start == "measured" and np.asarray(ref.start_offset) == pytest.approx(d, abs=1e-15)
    t = np.linspace(0.0, 7.5, 1501)
    q, _, _ = reference_values(ref, t)
    fixed_q, _, _ = reference_values(dataclasses.replace(ref, start="fixed"), t)
    assert q[0] == pytest.approx(np.asarray(sc.q0) + d, abs=1e-15)
    after = t >= 3.0
    assert np.abs(q[after] - fixed_q[after]).max() < 1e-15  # from the first waypoint on, the reference as written
    h = 1e-6
    for tk in (0.4, 1.3, 2.2, 2.9, 5.1):
        qp, qdp, _ = reference_values(ref, np.array([tk + h]))
        qm, qdm, _ = reference_values(ref, np.array([tk - h]))
        _, qd1, qdd1 = reference_values(ref, np.array([tk]))
        assert qd1[0] == pytest.approx((qp[0] - qm[0]) / (2 * h), abs=1e-8)
        assert qdd1[0] == pytest.approx((qdp[0] - qdm[0]) / (2 * h), abs=1e-7)
    ts, off = ca.SX.sym("t"), ca.SX.sym("d", 5)
    f = ca.Function("ref", [ts, off], list(reference_expressions(ref, ts, off)))
    for tk in (0.0, 1.7, 3.5):
        got = [np.asarray(v).ravel() for v in f(tk, d)]
        want = [v[0] for v in reference_values(ref, np.array([tk]))]
        for a, b in zip(got, want, strict=True):
            assert a == pytest.approx(b, abs=1e-14)


def test_the_devices_reading_is_the_sampled_loops():
    """measured_pose is quantise(q0 + n_0) with the sampled loop's own seeded draw (numpy here, by hand)."""
    sc = load_scenario("clinical", DEVICE)
    impl = sc.implementation
    n0 = np.random.default_rng(impl.seed).normal(0.0, impl.noise, size=(int(sc.horizon * impl.sample_rate), 5))[0]
    by_hand = impl.resolution * np.floor((np.asarray(sc.q0) + n0) / impl.resolution + 0.5)
    assert measured_pose(sc) == pytest.approx(by_hand, abs=0.0)
    assert np.asarray(measured_pose(load_scenario("clinical"))) == pytest.approx(np.asarray(sc.q0), abs=0.0)


def _measurement_error(sc) -> float:
    impl = sc.implementation
    return math.sqrt(sc.n) * (impl.resolution / 2 + 4 * impl.noise)


def test_a_donning_offset_moves_the_start_not_the_error():
    """Issue 41's acceptance: with a donning offset of 0.02 rad per joint and the measured start, ||x1(0)|| is at
    most the measurement's error (none in the continuous loop; the reading's on the device), and the premises'
    initial set is that error (half the quantum plus the noise at 4 sigma, per joint). With the fixed start the
    same offset is the whole error, and the reference's rates stay inside the premises' per-joint bounds."""
    from exo_design.design.premises import parse_premises
    from exo_design.sim import simulate

    for sets in ([], DEVICE):
        sc = load_scenario("clinical", ["horizon=5.5", *sets])
        donned = dataclasses.replace(sc, q0=tuple(np.asarray(sc.q0) + 0.02))
        run = simulate(scenario=donned)
        x10 = float(np.linalg.norm(run.x1[0]))
        if sets:
            err = float(np.linalg.norm(measured_pose(donned) - np.asarray(donned.q0)))
            assert x10 == pytest.approx(err, rel=1e-9) and 0 < x10 <= _measurement_error(sc)
        else:
            assert x10 <= 1e-15
        fixed = simulate(scenario=dataclasses.replace(donned, reference=dataclasses.replace(sc.reference,
                                                                                            start="fixed")))
        assert float(np.linalg.norm(fixed.x1[0])) == pytest.approx(0.02 * math.sqrt(5), rel=1e-12)
        # the run's own reference rates stay inside the region's per-joint bounds
        _, region, _ = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=(0.6, 1.2))
        assert (np.abs(run.qd_d).max(axis=0) <= np.asarray(region.qd_joint_max)).all()
    sc = load_scenario("clinical", DEVICE)
    _, region, _ = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=(0.6, 1.2))
    assert region.initial_x1 == pytest.approx(_measurement_error(sc), rel=2e-4)
    assert region.initial_x1 >= _measurement_error(sc)
    # joint by joint the same reading: half the quantum plus 4 sigma, sqrt(n) times below the norm's
    per = _measurement_error(sc) / math.sqrt(sc.n)
    assert all(b == pytest.approx(per, rel=2e-4) and b >= per for b in region.initial_x1_joint)


def test_the_envelope_check_takes_the_measured_start():
    """A design whose premises are derived for the clinical conditions: a donned run with the measured start is
    inside the initial set (no envelope line), the same run with the fixed start is not."""
    from exo_design.design.spec import load_design
    from exo_design.sim.envelope import envelope_breaches

    des = load_design("clinical-tuned", ['premises.kind="derived"', 'premises.conditions="clinical"'])
    sc = load_scenario("clinical")
    donned = dataclasses.replace(sc, q0=tuple(np.asarray(sc.q0) + 0.02))
    assert not any("initial offset" in b for b in envelope_breaches(donned, des))
    fixed = dataclasses.replace(donned, reference=dataclasses.replace(sc.reference, start="fixed"))
    assert any("initial offset" in b for b in envelope_breaches(fixed, des))
    # one joint off by 3e-4 rad, inside the norm's 5.545e-4 but beyond the per-joint 2.4794e-4: that joint is named
    one = dataclasses.replace(fixed, q0=tuple(np.asarray(sc.q0) + np.array([0.0, 3e-4, 0.0, 0.0, 0.0])))
    found = [b for b in envelope_breaches(one, des) if "initial offset" in b]
    assert found == ["initial offset |q_d,2(0) - q_2(0)| = 3e-4 rad > 2.479e-4"], found


LEAVING = ('reference.waypoints=[[0.0, 0.3, 0.6, 0.0, 0.0], [0.35, 0.9, 1.8, 0.3, -0.25], '
           '[0.35, 0.9, 1.8, 0.3, -0.25], [0.0, 0.3, 0.6, 0.0, 0.0]]')  # the elbow beyond its full extension


def test_a_reference_that_leaves_the_ranges_is_refused_naming_joint_time_and_margin():
    """The elbow asked to 1.8 rad, beyond its stop at pi/2: refused on load (exit 2, one line) with the joint, the
    first time and the margin that the reference sampled here by hand gives."""
    with pytest.raises(ConfigError) as exc:
        load_scenario("clinical", [LEAVING])
    assert exc.value.key == "reference"
    sc = load_scenario("clinical", [LEAVING, 'limits.joint_ranges="stress"'])
    t = np.linspace(0.0, sc.horizon, int(sc.horizon * 1000) + 1)
    q, _, _ = reference_values(resolve_start(sc).reference, t)
    first = float(t[np.argmax(q[:, 2] > math.pi / 2)])
    margin = float(q[:, 2].max() - math.pi / 2)
    msg = str(exc.value)
    assert "joint 3's range" in msg and f"t = {first:.4g} s" in msg and f"by {margin:.3g} rad" in msg, msg
    r = _cli("simulate", "clinical", "--set", LEAVING, "--quiet")
    assert r.returncode == 2 and r.stdout == "" and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "reference: the reference leaves joint 3's range" in r.stderr


@pytest.mark.slow
def test_a_stress_case_runs_and_its_verdict_says_so():
    r = _cli("simulate", "clinical", "--set", LEAVING, "--set", 'limits.joint_ranges="stress"', "--set",
             "horizon=5.5", "--quiet")  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "STRESS CASE: the reference leaves joint 3's range by" in r.stdout


def test_the_papers_experiment_runs_with_its_initial_state_as_a_line():
    """The paper's reference (sin(t + i pi / 5), 1 rad) stays inside the device's ranges; its initial state
    (0, 4, 5.5, 5.5, 5) rad does not, which is a line in the verdict, not a refusal."""
    from exo_design.sim.joint_ranges import device_ranges, joint_range_lines, joint_range_metric

    sc = load_scenario("paper")
    m = joint_range_metric(sc)
    ranges, _ = device_ranges(sc)
    by_hand = [min(q - a, b - q) for q, (a, b) in zip(sc.q0, ranges, strict=True)]
    assert m["reference_inside"] and not m["stress"]
    assert m["reference_margin"] == pytest.approx(math.radians(60.0) - 1.0, abs=1e-6)  # the elbow at -1 rad
    assert not m["initial_inside"] and m["initial_margin"] == pytest.approx(min(by_hand), rel=1e-12)
    lines = joint_range_lines(m)
    assert any("the initial state lies outside" in ln for ln in lines)


@pytest.mark.parametrize(("sets", "key"), [
    (['reference.start="now"'], "reference.start"),
    (['limits.joint_ranges="sometimes"'], "limits.joint_ranges"),
    (["reference.waypoints=[[0.0, 0.3, 0.6, 0.0, 0.0], [0.35, 0.9], [0.35, 0.9, 1.4, 0.3, -0.25], "
      "[0.0, 0.3, 0.6, 0.0, 0.0]]"], "reference.waypoints[2]"),
])  # fmt: skip
def test_bad_starts_and_policies_name_the_field(sets, key):
    with pytest.raises(ConfigError) as exc:
        load_scenario("clinical", sets)
    assert exc.value.key == key, exc.value
    r = _cli("simulate", "clinical", *[a for s in sets for a in ("--set", s)])
    assert r.returncode == 2 and key in r.stderr and "Traceback" not in r.stderr


def test_the_controllers_model_carries_the_entered_wearer_and_the_plant_his_drawn_spread():
    """Issue 41 item 4: with plant and controller of one form, the controller's G equals the loaded plant's for the
    entered wearer (1e-9 N m); the plant's wearer drawn with the spread differs from it by the spread's share: the
    wearer's share of G is linear in the segments' masses, affine in their centres of mass (the cuffs sit at the
    arm's joints) and free of their inertias, which the factors check exactly."""
    from exo_design.patient.population import with_factors
    from exo_design.sim.hybrid import bare_plant, controller_model, plant_model

    sc = load_scenario("clinical", ['plant.form="paper"'])
    assert sc.patient.body_mass == 75.0 and sc.controller_fitted
    ctrl, plant, bare = controller_model(sc), plant_model(sc), bare_plant(sc)
    rng = np.random.default_rng(41)
    qs = rng.uniform(np.radians([-60, -30, -30, -60, -60]), np.radians([60, 120, 85, 60, 60]), (12, 5))
    for q in qs:
        assert np.abs(ctrl.gravload(q) - plant.gravload(q)).max() < 1e-9
    assert max(np.abs(ctrl.gravload(q) - bare.gravload(q)).max() for q in qs) > 5.0  # the wearer is there
    def share(factors, q):
        model = plant_model(dataclasses.replace(sc, patient=with_factors(sc.patient, np.tile(factors, (3, 1)))))
        return model.gravload(q) - bare.gravload(q)

    drawn = with_factors(sc.patient, np.tile([1.15, 0.9, 1.3], (3, 1)))
    assert controller_model(dataclasses.replace(sc, patient=drawn)).gravload(qs[0]) == pytest.approx(
        ctrl.gravload(qs[0]), abs=1e-9)  # the controller is fitted to the entered wearer, not the drawn segments
    assert np.abs(plant_model(dataclasses.replace(sc, patient=drawn)).gravload(qs[0])
                  - ctrl.gravload(qs[0])).max() > 0.1  # fmt: skip
    for q in qs[:4]:
        entered = ctrl.gravload(q) - bare.gravload(q)
        assert share([1.15, 1.0, 1.0], q) == pytest.approx(1.15 * entered, abs=1e-9)  # linear in the masses
        assert share([1.0, 1.0, 1.3], q) == pytest.approx(entered, abs=1e-9)  # the inertia is not in G
        assert share([1.0, 0.9, 1.0], q) + share([1.0, 1.1, 1.0], q) == pytest.approx(2 * entered, abs=1e-9)  # affine
    unfitted = controller_model(dataclasses.replace(sc, controller_fitted=False))
    assert np.abs(unfitted.gravload(qs[0]) - bare.gravload(qs[0])).max() < 1e-12


def test_the_requirements_draw_the_population_with_the_segments_spread():
    """The clinical requirements draw wearers of 45-120 kg, 1.50-1.95 m, both sexes, each segment's mass, centre of
    mass and inertia within 20 % of the table's means for the drawn body; a run's record gives the wearer back."""
    from exo_design.campaign import draw
    from exo_design.patient import segments
    from exo_design.patient.population import patient_from_inputs
    from exo_design.requirements import load_requirements

    req = load_requirements("clinical")
    pop = req.conditions.patient
    assert pop.body_mass == (45.0, 120.0) and pop.stature == (1.5, 1.95) and pop.spread == 0.2
    sexes = set()
    for i in range(20):
        inp = draw(req.conditions, i)
        who = patient_from_inputs(inp["patient"])
        sexes.add(who.sex)
        assert 45.0 <= who.body_mass <= 120.0 and 1.5 <= who.stature <= 1.95
        means = {s.name: s for s in segments(dataclasses.replace(who, given=()))}
        for s in segments(who):
            m = means[s.name]
            for got, mean in ((s.mass, m.mass), (s.com, m.com), *zip(s.inertia, m.inertia, strict=True)):
                assert 0.8 * mean - 1e-12 <= got <= 1.2 * mean + 1e-12
        assert any(abs(s.mass / means[s.name].mass - 1) > 1e-6 for s in segments(who))
    assert sexes == {"female", "male"}


@pytest.mark.parametrize(("spread", "why"), [("-0.1", "fraction in [0, 1]"), ("1.5", "fraction in [0, 1]"),
                                             ('"wide"', "")])  # fmt: skip
def test_a_bad_spread_is_refused_naming_the_field(tmp_path, spread, why):
    from exo_design.campaign import load_campaign

    p = tmp_path / "c.toml"
    p.write_text(f'scenario = "clinical"\nruns = 2\nseed = 1\n[vary]\npatient = {{ body_mass = [45.0, 120.0], '
                 f'spread = {spread} }}\n')  # fmt: skip
    with pytest.raises(ConfigError) as exc:
        load_campaign(p)
    assert exc.value.key == "vary.patient.spread" and why in str(exc.value), exc.value


def test_a_wearer_entered_for_a_controller_whose_arm_cannot_hold_him_is_refused(tmp_path):
    """The plant's arm has the [[wearer]] mapping; the controller's link table (the same arm written without it)
    does not: refused naming controller.fitted, and accepted with the controller unfitted."""
    text = resources.files("exo_design.data").joinpath("links_akb.toml").read_text()
    cut = text[: text.index("\n[[wearer]]\n")]
    arm = tmp_path / "arm.toml"
    arm.write_text(cut)
    base = ['plant.form="links"', 'controller.form="links"', f'controller.links="{arm}"']
    with pytest.raises(ConfigError) as exc:
        load_scenario("clinical", base)
    assert exc.value.key == "controller.fitted", exc.value
    sc = load_scenario("clinical", [*base, "controller.fitted=false"])
    assert not sc.controller_fitted
    with pytest.raises(ConfigError) as exc:
        load_scenario("clinical", ["controller.fitted=3"])
    assert exc.value.key == "controller.fitted"


@pytest.mark.slow
def test_the_fitted_controller_holds_a_heavy_wearer_the_unfitted_one_drops():
    """Issue 41's acceptance on the clinical reach with a 120 kg, 1.90 m man: clinical-tuned fitted to him keeps
    ||x1|| within 1e-2 rad from 1 s on outside the second after the fault, and every torque under 90 % of its
    rating; unfitted, his 21 N m on joint 2 is model error and the wrist drops."""
    from exo_design.design.spec import load_design
    from exo_design.sim import simulate

    des = load_design("clinical-tuned")
    heavy = ["patient.body_mass=120.0", "patient.stature=1.9", 'patient.sex="male"']
    runs = {}
    for fitted in ("true", "false"):
        runs[fitted] = simulate(scenario=load_scenario("clinical", [*heavy, f"controller.fitted={fitted}"]),
                                design=des)  # fmt: skip
    r = runs["true"]
    x = np.linalg.norm(r.x1, axis=1)
    outside = (r.t >= 1.0) & ~((r.t >= 5.0) & (r.t < 6.0))
    assert x[outside].max() <= 1e-2
    assert (np.abs(r.tau).max(axis=0) < 0.9 * np.asarray(RATINGS)).all()
    peak_unfitted = np.linalg.norm(runs["false"].x1, axis=1).max()
    assert x.max() < peak_unfitted and peak_unfitted > 0.1


# -- item 8: hardening -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("command", [("patient", "--body-mass", "70"), ("parameters",)])
def test_an_empty_json_path_is_refused(command):
    r = _cli(*command, "--json", "")
    assert r.returncode == 2 and "--json" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def _arm_without_wearer_joints(tmp_path, motion=None):
    text = resources.files("exo_design.data").joinpath("links_akb.toml").read_text()
    if motion is None:
        text = text[: text.index("\n[[wearer_joint]]\n")]
    else:
        text = text.replace('positive = "elbow_extension"', f'positive = "{motion}"')
    arm = tmp_path / "arm.toml"
    arm.write_text(text)
    return arm


@pytest.mark.parametrize("motion", [None, "elbow_hyperextension"])
def test_an_arm_that_cannot_hold_the_wearers_ranges_is_refused_before_any_run(tmp_path, motion):
    """An arm without [[wearer_joint]] rows, or with a row naming a motion the AAOS table has not, is refused when
    a scenario straps a wearer on it, or a campaign draws wearers on it: exit 2 naming the scenario (or campaign),
    the field and the link table, before any run."""
    from exo_design.campaign import load_campaign

    arm = _arm_without_wearer_joints(tmp_path, motion)
    sets = ['plant.form="links"', f'plant.links="{arm}"', 'controller.form="links"', f'controller.links="{arm}"']
    with pytest.raises(ConfigError) as exc:
        load_scenario("clinical", sets)
    assert exc.value.key == "patient" and str(arm) in str(exc.value), exc.value
    r = _cli("simulate", "clinical", *[a for s in sets for a in ("--set", s)], "--quiet")
    assert r.returncode == 2 and "patient" in r.stderr and str(arm) in r.stderr and r.stdout == "", r.stderr
    scenario = tmp_path / "s.toml"
    text = resources.files("exo_design.data").joinpath("scenarios", "clinical.toml").read_text()
    text = text.replace('[plant]\nform = "full"', f'[plant]\nform = "links"\nlinks = "{arm}"')
    text = text.replace('[controller]\nform = "paper"', f'[controller]\nform = "links"\nlinks = "{arm}"')
    scenario.write_text(text[: text.index("[patient]")])
    camp = tmp_path / "c.toml"
    camp.write_text(f'scenario = "{scenario}"\nruns = 3\nseed = 1\n[vary]\npatient = {{ body_mass = [45.0, 120.0] }}\n')
    with pytest.raises(ConfigError) as exc:
        load_campaign(camp)
    assert exc.value.key == "vary.patient" and str(arm) in str(exc.value), exc.value


def test_an_interval_names_its_entry_by_index(tmp_path):
    from exo_design.campaign import load_campaign

    camp = tmp_path / "c.toml"
    camp.write_text('scenario = "clinical"\nruns = 2\nseed = 1\n[vary]\npatient = { body_mass = [45.0, "heavy"] }\n')
    with pytest.raises(ConfigError) as exc:
        load_campaign(camp)
    assert exc.value.key == "vary.patient.body_mass[2]", exc.value


DERIVED = ['premises.kind="derived"', 'premises.conditions="clinical"']


def test_the_envelope_line_appears_for_a_wearer_a_torque_or_a_population_the_plant_set_lacks():
    """A design whose derived plant set holds no wearer and no interaction torque: a run with a wearer, a spastic
    elbow's torque, and requirements that draw a population each get the "leaves the envelope" line."""
    from exo_design.check import envelope_note
    from exo_design.design.spec import load_design
    from exo_design.patient.torques import Interaction
    from exo_design.report.patient import SPASTIC_CATCH
    from exo_design.requirements import load_requirements
    from exo_design.sim.envelope import envelope_breaches, envelope_warning

    des = load_design("clinical-tuned", DERIVED)
    heavy = load_scenario("clinical", ["patient.body_mass=120.0"])
    assert any("a wearer on the links" in b for b in envelope_breaches(heavy, des))
    assert "leaves the envelope" in envelope_warning(heavy, des)
    bare = dataclasses.replace(heavy, patient=None)
    assert not any("wearer" in b for b in envelope_breaches(bare, des))
    spastic = dataclasses.replace(bare, interactions=(Interaction(kind="spasticity", **SPASTIC_CATCH),))
    assert any("the wearer's torques" in b for b in envelope_breaches(spastic, des))
    covered = load_design("clinical-tuned", [*DERIVED, "premises.interaction=100.0"])
    assert not any("the wearer's torques" in b for b in envelope_breaches(spastic, covered))
    note = envelope_note(load_requirements("clinical"), des)
    assert note is not None and "leave the envelope" in note and "wearer" in note, note


def test_the_search_leaves_out_what_no_candidate_can_meet_and_the_validation_keeps_it(tmp_path):
    """clinical's search.exclude = ["certified"]: the tune's candidates are held to torque, tracking and observer
    (certified asks for derived premises holding on the run, which no candidate's assumed premises give), the
    validation to every requirement; a bad list is refused naming search.exclude."""
    from exo_design.requirements import load_requirements
    from exo_design.tune import searched, tune_key

    req = load_requirements("clinical")
    assert req.search.exclude == ("certified",)
    assert tune_key(req) == tune_key(searched(req))  # a left-out requirement changes no evaluation (a tune resumes)
    assert [q.kind for q in searched(req).requirements] == [q.kind for q in req.requirements if q.kind != "certified"]
    assert "certified" in [q.kind for q in req.requirements]
    text = resources.files("exo_design.data").joinpath("requirements", "clinical.toml").read_text()
    for bad in ('["tracking"]', '["stiffness"]', '"certified"', '["certified", "certified"]'):
        p = tmp_path / "r.toml"
        p.write_text(text.replace('exclude = ["certified"]', f"exclude = {bad}"))
        with pytest.raises(ConfigError) as exc:
            load_requirements(p)
        assert exc.value.key == "search.exclude", (bad, exc.value)


def test_a_designs_wearer_takes_the_scenarios_place_in_the_controllers_model(tmp_path):
    """A design's [patient] is the wearer it was fitted to: its controller's model carries him (de Leva's means),
    whoever the scenario straps on; written back by to_dict, refused with explicit segments or a bad body mass."""
    from exo_design.design.spec import load_design
    from exo_design.sim.hybrid import bare_plant, controller_model, plant_model
    from exo_design.sim.scenario import with_design

    des = load_design("clinical-tuned", ["patient.body_mass=120.0", "patient.stature=1.9"])
    assert des.to_dict()["patient"] == {"body_mass": 120.0, "stature": 1.9, "sex": "male", "table": "de_leva_1996"}
    heavy = load_scenario("clinical", ['plant.form="paper"', "patient.body_mass=120.0", "patient.stature=1.9"])
    default = load_scenario("clinical", ['plant.form="paper"'])  # the scenario's 75 kg man on the plant
    q = np.array([0.1, 0.5, 0.9, 0.1, -0.1])
    fitted = controller_model(with_design(default, des)).gravload(q)
    assert fitted == pytest.approx(plant_model(heavy).gravload(q), abs=1e-9)
    assert np.abs(fitted - controller_model(default).gravload(q)).max() > 5.0
    assert np.abs(bare_plant(default).gravload(q) - fitted).max() > 10.0
    with pytest.raises(ConfigError) as exc:
        load_design("clinical-tuned", ["patient.body_mass=1e308"])
    assert exc.value.key == "patient.body_mass"
    text = resources.files("exo_design.data").joinpath("designs", "clinical-tuned.toml").read_text()
    p = tmp_path / "d.toml"
    p.write_text(text + '\n[patient]\nbody_mass = 70.0\nsegments = { hand = { mass = 0.5 } }\n')
    with pytest.raises(ConfigError) as exc:
        load_design(p)
    assert exc.value.key.startswith("patient"), exc.value
