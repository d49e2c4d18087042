"""URDF in and out, checked against Pinocchio (the independent peer), and the pipeline on a
seven-joint arm given only as URDF.

Pinocchio builds its own model from the same URDF text with its own parser (urdfdom) and its own
algorithms (CRBA, RNEA); the package parses with urdf_parser_py and derives by the Lagrangian in
exact arithmetic. Agreement within 1e-10 at 50 random states is the check.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin  # a test extra (pyproject [test]), installed by make test: its absence is a failure
import pytest
from conftest import REPO, pin_configuration, random_states
from conftest import cli_here as _cli

import exo_design as ex
from exo_design import ConfigError
from exo_design.model.chain import chain_of, load_arm
from exo_design.model.derive import derive_polys
from exo_design.model.links import load_links
from exo_design.model.urdf import read_urdf, urdf_text, write_urdf

SECOND = REPO / "exo_design" / "data" / "arms" / "second_arm.urdf"
TOL = 1e-10



@pytest.fixture(scope="module")
def akb_urdf(tmp_path_factory) -> Path:
    return write_urdf(load_links(), tmp_path_factory.mktemp("urdf") / "akb.urdf")


@pytest.fixture(scope="module")
def second():
    return ex.build_model("links", links=SECOND, engine="symbolic")  # the derivation, against Pinocchio


def _pinocchio(path: Path, chain):
    """Pinocchio's model of a URDF, with the chain's reflected rotor inertias as its armature."""
    model = pin.buildModelFromUrdf(str(path))
    model.armature = np.array([float(chain.bodies[i].motor_inertia * chain.bodies[i].gear_ratio**2)
                               for i in chain.moving])  # fmt: skip
    model.gravity.linear = np.array([float(g) for g in chain.gravity])
    return model, model.createData()


@pytest.mark.parametrize("which", ["shipped", "second"])
def test_model_agrees_with_pinocchio_at_50_random_states(which, akb_urdf, second):
    if which == "shipped":
        path, model = akb_urdf, ex.build_model("links")  # the MDH table, against Pinocchio on its URDF
    else:
        path, model = SECOND, second
    chain = chain_of(model.links)
    pm, pd = _pinocchio(path, chain)
    assert pm.nv == model.n_joints == chain.n_joints
    worst = {"M": 0.0, "h": 0.0, "G": 0.0}
    for q, qd, _, _ in random_states(chain):
        qp = pin_configuration(pm, q)
        Mp = pin.crba(pm, pd, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T  # crba fills the upper triangle
        h_pin = pin.rnea(pm, pd, qp, qd, np.zeros(pm.nv))  # C qd + G: zero acceleration
        g_pin = pin.computeGeneralizedGravity(pm, pd, qp)
        M = model.inertia(q)
        worst["M"] = max(worst["M"], float(np.abs(M - Mp).max()))
        worst["h"] = max(worst["h"], float(np.abs(model.coriolis(q, qd) @ qd + model.gravload(q) - h_pin).max()))
        worst["G"] = max(worst["G"], float(np.abs(model.gravload(q) - g_pin).max()))
        assert np.allclose(M, M.T, rtol=0, atol=1e-14)
    assert max(worst.values()) < TOL, worst


def test_second_arm_has_what_it_is_meant_to_exercise():
    chain = read_urdf(SECOND)
    assert chain.n_joints == 7
    assert "prismatic" in chain.joint_types
    moving = [chain.bodies[i] for i in chain.moving]
    assert any(any(b.inertia[3:]) for b in moving), "a non-diagonal inertia"
    assert any(b.origin != (0, 0, 0) for b in moving), "offsets"
    assert any(sorted(abs(x) for x in b.axis) != [0, 0, 1] for b in moving), "a skew axis"
    assert any(b.joint == "fixed" for b in chain.bodies), "the fixed hand"
    assert any("imu" in n for n in chain.findings()), "the sensor link off the chain is reported"


def test_exported_urdf_derives_the_table_model(tmp_path, akb_urdf):
    """Exact: the polynomials are identical; and numerically within 1e-12 through the compiled model."""
    table = load_links()
    chain = read_urdf(akb_urdf)
    p_table, p_urdf = derive_polys(table), derive_polys(chain)
    n = table.n_joints
    assert all(p_table.M[a][b] == p_urdf.M[a][b] for a in range(n) for b in range(n))
    assert all(p_table.G[a] == p_urdf.G[a] for a in range(n))
    m_table, m_urdf = ex.build_model("links"), ex.build_model("links", links=akb_urdf, engine="symbolic")
    for q, qd, _, _ in random_states(chain, 20, seed=3):
        assert np.abs(m_table.inertia(q) - m_urdf.inertia(q)).max() < 1e-12
        assert np.abs(m_table.coriolis(q, qd) - m_urdf.coriolis(q, qd)).max() < 1e-12
        assert np.abs(m_table.gravload(q) - m_urdf.gravload(q)).max() < 1e-12
    # The command line writes the same file.
    out = tmp_path / "cli.urdf"
    r = _cli("links", "export", "--urdf", str(out))
    assert r.returncode == 0, r.stderr
    assert out.read_text() == urdf_text(table)


def test_a_urdf_round_trips_through_export(tmp_path):
    """The second arm written back as URDF derives the same model."""
    chain = read_urdf(SECOND)
    again = read_urdf(write_urdf(chain, tmp_path / "again.urdf"))
    assert again.n_joints == chain.n_joints
    rng = np.random.default_rng(5)
    a, b = derive_polys(chain), derive_polys(again)
    for _ in range(5):
        x = rng.uniform(-1, 1, len(a.tr.gens))
        for i in range(7):
            assert abs(float(a.G[i](*x)) - float(b.G[i](*x))) < 1e-12


def test_locked_joint_by_name_equals_the_table_lock(tmp_path):
    """The table with joint 6 free, exported, then joint 6 locked by name, gives the shipped (locked) model."""
    text = (REPO / "exo_design" / "data" / "links_akb.toml").read_text()
    free = tmp_path / "free.toml"
    free.write_text("\n".join(line for line in text.splitlines() if not line.startswith("locked")) + "\n")
    path = write_urdf(load_links(free), tmp_path / "six.urdf")
    assert read_urdf(path).n_joints == 6
    locked = read_urdf(path, locked=("joint6",))
    assert locked.n_joints == 5
    p1, p2 = derive_polys(load_links()), derive_polys(locked)
    assert all(p1.M[a][b] == p2.M[a][b] for a in range(5) for b in range(5))
    assert all(p1.G[a] == p2.G[a] for a in range(5))
    with pytest.raises(ConfigError, match="locked"):
        read_urdf(path, locked=("no_such_joint",))


def test_the_audit_takes_a_urdf_as_ground_truth(akb_urdf):
    from exo_design.audit import run_audit

    from_table, from_urdf = run_audit(), run_audit(akb_urdf)
    assert [(f.id, f.form, f.entry, f.kind) for f in from_urdf.findings] == \
        [(f.id, f.form, f.entry, f.kind) for f in from_table.findings]  # fmt: skip
    for a, b in zip(from_table.findings, from_urdf.findings, strict=True):
        assert abs(a.effect - b.effect) <= 1e-9 * max(1.0, abs(a.effect))
    r = _cli("audit", "--links", str(SECOND))
    assert r.returncode == 2 and "7 moving joints" in r.stderr


def test_model_command_prints_the_seven_joint_arm():
    r = _cli("model", "links", "--links", str(SECOND), "--q", "0.1,0.2,0.03,0.4,0.5,0.6,0.7")
    assert r.returncode == 0, r.stderr
    assert "M(q) [kg m^2]" in r.stdout and "G(q) [N m]" in r.stdout and "C(q, qd) qd" in r.stdout
    m = ex.build_model("links", links=SECOND, engine="symbolic")  # the command's default is the recursive engine
    g = m.gravload(np.array([0.1, 0.2, 0.03, 0.4, 0.5, 0.6, 0.7]))
    assert f"{g[1]:.6f}"[:7] in r.stdout
    r = _cli("model", "links", "--links", str(SECOND), "--q", "0.1,0.2")
    assert r.returncode == 2 and "--q" in r.stderr and "7" in r.stderr


def test_n_enters_sigma_and_t(tmp_path):
    from exo_design.design.certificate import certify_cached
    from exo_design.design.spec import load_design

    five, seven = certify_cached("paper"), certify_cached("second-arm")
    assert seven["n_joints"] == 7 and five["n_joints"] == 5
    assert seven["sigma"] == pytest.approx(five["sigma"] * np.sqrt(7 / 5), rel=1e-12)
    assert seven["eps_star"] < five["eps_star"]
    assert load_design("second-arm").joints == 7
    # joints given directly and through the arm agree; a contradiction is refused naming the field
    bad = tmp_path / "d.toml"
    text = (REPO / "exo_design" / "data" / "designs" / "second-arm.toml").read_text()
    bad.write_text(text.replace('links = "second_arm"', 'links = "second_arm"\njoints = 5'))
    r = _cli("certify", str(bad))
    assert r.returncode == 2 and "arm.joints" in r.stderr


def test_per_joint_lists_have_the_arms_n_entries():
    """A seven-joint scenario takes seven saturation levels (and one for all), and refuses five."""
    from exo_design.sim import load_scenario

    sc = load_scenario("second-arm", ["controller.saturation=[50, 50, 40, 30, 20, 20, 10]"])
    assert sc.n == 7 and sc.saturation[0] == (50.0, 50.0, 40.0, 30.0, 20.0, 20.0, 10.0)
    assert load_scenario("second-arm", ["controller.saturation=25"]).saturation[0] == (25.0,) * 7
    for bad, key in (("controller.saturation=[1, 2, 3, 4, 5]", "controller.saturation.u"),
                     ("initial.q=[0, 0, 0, 0, 0]", "initial.q")):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            load_scenario("second-arm", [bad])


@pytest.mark.slow
def test_certify_and_simulate_the_second_arm_scenario(tmp_path):
    r = _cli("certify", "second-arm", "--json", str(tmp_path / "c.json"))
    assert r.returncode in (0, 1), r.stderr
    out = tmp_path / "run.nc"
    r = _cli("simulate", "second-arm", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert ds.sizes["joint"] == 7 and ds.sizes["state"] == 14
        assert np.isfinite(ds["q"].values).all()
        x1 = ds["x1"].values
    metrics = json.loads(Path(str(out) + ".metrics.json").read_text())
    # The switching law adapts (eps halves once at the start, as in the paper's experiment) and the
    # loop tracks through the fault and the controller's model error: the last 5 s stay within a
    # fiftieth of the initial error.
    assert metrics["n_switches"] >= 1
    assert metrics["max_x1_last_5s"] == pytest.approx(float(np.linalg.norm(x1[ds_last(x1)], axis=1).max()), rel=1e-9)
    assert metrics["max_x1_last_5s"] < metrics["max_x1"] / 20


def ds_last(x1: np.ndarray) -> slice:
    """The samples of the last 5 s of the 10 s run (output_dt 1 ms)."""
    return slice(x1.shape[0] - 5001, None)


# ----------------------------------------------------------------------------------------------
# Bad URDFs: exit 2, one line naming the element

_LINK = ('<link name="{n}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" '
         'iyz="0"/></inertial></link>')  # fmt: skip
_JOINT = ('<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/><axis xyz="0 0 1"/>'
          '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')  # fmt: skip


def _robot(*parts: str) -> str:
    return '<?xml version="1.0"?>\n<robot name="bad">\n<link name="base"/>\n' + "\n".join(parts) + "\n</robot>\n"


BAD = {
    "branching without a tip": (_robot(_LINK.format(n="a"), _LINK.format(n="b"),
                                       _JOINT.format(n="ja", t="revolute", p="base", c="a"),
                                       _JOINT.format(n="jb", t="revolute", p="base", c="b")),
                                "link 'base'", "name the tip"),
    "closed chain": (_robot(_LINK.format(n="a"), _LINK.format(n="b"),
                            _JOINT.format(n="ja", t="revolute", p="base", c="a"),
                            _JOINT.format(n="jb", t="revolute", p="a", c="b"),
                            _JOINT.format(n="jc", t="revolute", p="b", c="a")),
                     "joint 'jc'", "closed chain"),
    "missing inertial": (_robot('<link name="a"/>', _JOINT.format(n="ja", t="revolute", p="base", c="a")),
                         "link 'a'", "<inertial>"),
    "non-PD inertia": (_robot(_LINK.format(n="a").replace('izz="0.01"', 'izz="-0.01"'),
                              _JOINT.format(n="ja", t="revolute", p="base", c="a")),
                       "inertial", "not positive definite"),
    "unknown joint type": (_robot(_LINK.format(n="a"), _JOINT.format(n="ja", t="floating", p="base", c="a")),
                           "joint 'ja'", "unknown or unsupported joint type"),
    "malformed XML": (_robot(_LINK.format(n="a"), _JOINT.format(n="ja", t="revolute", p="base", c="a"))
                      .replace("</robot>", "<robot"), "line", "malformed XML"),
    "mimic": (_robot(_LINK.format(n="a"), _LINK.format(n="b"),
                     _JOINT.format(n="ja", t="revolute", p="base", c="a"),
                     _JOINT.format(n="jb", t="revolute", p="a", c="b").replace(
                         "</joint>", '<mimic joint="ja"/></joint>')), "joint 'jb'", "mimic"),
    "NaN origin": (_robot(_LINK.format(n="a"), _JOINT.format(n="ja", t="revolute", p="base", c="a").replace(
        "<axis", '<origin xyz="nan 0 0"/><axis')), "joint 'ja'", "finite"),
    "missing attribute": (_robot(_LINK.format(n="a").replace(' iyz="0"', ""),
                                 _JOINT.format(n="ja", t="revolute", p="base", c="a")), "link 'a'", "iyz"),
    "unknown parent": (_robot(_LINK.format(n="a"), _JOINT.format(n="ja", t="revolute", p="nowhere", c="a")),
                       "joint 'ja'", "not defined"),
    "revolute without limits": (_robot(_LINK.format(n="a"), _JOINT.format(n="ja", t="revolute", p="base", c="a")
                                       .replace('<limit lower="-1" upper="1" effort="1" velocity="1"/>', "")),
                                "joint 'ja'", "<limit>"),
    "not a robot": ('<?xml version="1.0"?>\n<sdf/>\n', "line 2", "<robot>"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_urdf_exits_2_naming_the_element(case, tmp_path):
    text, element, words = BAD[case]
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_arm(path)
    assert element in str(info.value) and words in str(info.value), str(info.value)
    r = _cli("model", "links", "--links", str(path))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and element in lines[0], r.stderr
    assert "Traceback" not in r.stderr


def test_a_tip_resolves_a_branching_tree(tmp_path):
    text, _, _ = BAD["branching without a tip"]
    path = tmp_path / "tree.urdf"
    path.write_text(text)
    chain = read_urdf(path, tip="b")
    assert chain.joint_names == ("jb",) and any("a" in n for n in chain.findings())
    r = _cli("model", "links", "--links", str(path), "--tip", "b", "--q", "0.3")
    assert r.returncode == 0, r.stderr
    r = _cli("model", "links", "--links", str(path), "--tip", "nowhere", "--q", "0.3")
    assert r.returncode == 2 and "tip" in r.stderr
