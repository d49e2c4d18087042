"""Published robot descriptions read as they ship, and the recursive dynamics (issue 24).

The robots come from ``example-robot-data`` (Pinocchio's collection on PyPI, a test extra), read straight from the
installed package. Pinocchio is the independent peer: its own URDF parser (urdfdom), its ``buildReducedModel`` for
the joints off the chain (locked at 0, their bodies kept), and its own CRBA, RNEA, ABA and Coriolis matrix.
"""

from __future__ import annotations

import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin  # a test extra
import pytest
from conftest import REPO, pin_configuration, random_states
from conftest import cli_here as _cli

import exo_design as ex
from exo_design import ConfigError
from exo_design.model.chain import chain_of
from exo_design.model.recursive import moving_bodies, recursive_functions
from exo_design.model.urdf import read_urdf

ROBOTS = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
SECOND = REPO / "exo_design" / "data" / "arms" / "second_arm.urdf"
TOL = 1e-10

#: name -> (file under ROBOTS, tip, what it exercises)
PUBLISHED = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", None, "massless frames (tool0, ee_link)"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp", "two prismatic fingers off the chain"),
    "z1": ("z1_description/urdf/z1.urdf", "gripperStator", "a one-joint gripper below the flange"),
    "talos-arm": ("talos_data/robots/talos_left_arm.urdf", "arm_left_7_link", "a humanoid's gripper and sensor"),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", "continuous joints, zero axes"),
}



def _path(name: str) -> Path:
    path = ROBOTS / PUBLISHED[name][0]
    assert path.is_file(), f"example-robot-data is a test extra (pyproject [test]): {path} is missing"
    return path


def _reduced(path: Path, chain) -> tuple:
    """Pinocchio's model of the file with every joint off the chain locked at 0 (bodies kept), the chain's gravity
    and rotor inertias."""
    full = pin.buildModelFromUrdf(str(path))
    keep = set(chain.joint_names)
    lock = [full.getJointId(n) for n in full.names[1:] if n not in keep]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    model.gravity.linear = np.array([float(g) for g in chain.gravity])
    model.armature = np.array([float(chain.bodies[i].motor_inertia * chain.bodies[i].gear_ratio**2)
                               for i in chain.moving])  # fmt: skip
    assert list(model.names[1:]) == list(chain.joint_names)
    return model, model.createData()


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def _against_pinocchio(path: Path, chain, F) -> dict[str, float]:
    """The worst relative differences of M, C qd + G, G, RNEA, ABA and the Coriolis matrix at 50 random states."""
    pm, pd = _reduced(path, chain)
    worst: dict[str, float] = {}
    for q, qd, qdd, tau in random_states(chain):
        qp = pin_configuration(pm, q)
        Mp = pin.crba(pm, pd, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        M = np.array(F["inertia"](q, []))
        G = np.array(F["gravload"](q, [])).ravel()
        C = np.array(F["coriolis"](q, qd, []))
        got = {"M": _rel(M, Mp), "G": _rel(G, pin.computeGeneralizedGravity(pm, pd, qp)),
               "h": _rel(C @ qd + G, pin.rnea(pm, pd, qp, qd, np.zeros(pm.nv))),
               "rnea": _rel(np.array(F["rnea"](q, qd, qdd, [])).ravel(), pin.rnea(pm, pd, qp, qd, qdd)),
               "aba": _rel(np.array(F["fdyn"](q, qd, tau, [])).ravel(), pin.aba(pm, pd, qp, qd, tau)),
               "C": _rel(C, pin.computeCoriolisMatrix(pm, pd, qp, qd))}  # fmt: skip
        for k, v in got.items():
            worst[k] = max(worst.get(k, 0.0), v)
    return worst


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_published_descriptions_agree_with_pinocchios_reduced_model(name):
    """Read with only the tip given: bodies off the chain lumped, and the recursive dynamics equal to Pinocchio's."""
    path = _path(name)
    chain = read_urdf(path, tip=PUBLISHED[name][1])
    _, F = recursive_functions(chain)
    worst = _against_pinocchio(path, chain, F)
    assert max(worst.values()) < TOL, worst


def test_what_was_lumped_is_said_in_one_line():
    panda = read_urdf(_path("panda"), tip="panda_hand_tcp")
    lines = [n for n in panda.notes if "lumped" in n]
    assert len(lines) == 1 and "panda_leftfinger" in lines[0] and "panda_rightfinger" in lines[0], panda.notes
    assert "'panda_hand'" in lines[0] and "locked at 0" in lines[0]
    ur5 = read_urdf(_path("ur5"))
    assert not any("lumped" in n for n in ur5.notes)  # nothing with mass hangs off its chain
    assert any("no mass and no inertia" in n and "tool0" in n for n in ur5.notes)  # its frames are named, not hidden
    r = _cli("model", "links", "--links", str(_path("panda")), "--tip", "panda_hand_tcp", "--engine", "recursive")
    assert r.returncode == 0, r.stderr
    assert sum("lumped" in line for line in (r.stdout + r.stderr).splitlines()) == 1


def test_the_lumped_mass_is_the_whole_mass():
    """The chain's moving bodies carry every kilogram below the first moving joint (an invariant of lumping)."""
    import xml.etree.ElementTree as ET

    for name in ("panda", "z1", "talos-arm", "kinova"):
        path = _path(name)
        chain = read_urdf(path, tip=PUBLISHED[name][1])
        total = sum(b.mass for b in moving_bodies(chain))
        root = ET.parse(path).getroot()
        child_of = {j.find("child").get("link"): j for j in root.findall("joint")}
        # links whose path to the root crosses a moving joint of the chain
        first = chain.bodies[chain.moving[0]].name

        def below(link: str, child_of=child_of, first=first) -> bool:
            while link in child_of:
                if link == first:
                    return True
                link = child_of[link].find("parent").get("link")
            return link == first

        masses = {ln.get("name"): float(ln.find("inertial/mass").get("value")) for ln in root.findall("link")
                  if ln.find("inertial/mass") is not None}  # fmt: skip
        expected = sum(m for link, m in masses.items() if below(link))
        assert total == pytest.approx(expected, rel=1e-12), name


def test_a_link_locked_off_the_chain_at_a_value_moves_its_body():
    """Panda's fingers locked at 0.03 m: the model changes as Pinocchio's reduced model at that reference."""
    path = _path("panda")
    chain = read_urdf(path, tip="panda_hand_tcp", locked=("panda_finger_joint1=0.03", "panda_finger_joint2=0.03"))
    _, F = recursive_functions(chain)
    full = pin.buildModelFromUrdf(str(path))
    ref = pin.neutral(full)
    for jn in ("panda_finger_joint1", "panda_finger_joint2"):
        ref[full.joints[full.getJointId(jn)].idx_q] = 0.03
    lock = [full.getJointId(n) for n in full.names[1:] if n not in set(chain.joint_names)]
    pm = pin.buildReducedModel(full, lock, ref)
    pd = pm.createData()
    q = np.array([0.1, -0.3, 0.2, -1.5, 0.3, 1.2, 0.4])
    Mp = pin.crba(pm, pd, q)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    assert _rel(np.array(F["inertia"](q, [])), Mp) < TOL
    at0 = np.array(recursive_functions(read_urdf(path, tip="panda_hand_tcp"))[1]["inertia"](q, []))
    assert _rel(at0, Mp) > 1e-6  # the value matters
    with pytest.raises(ConfigError, match="outside its limits"):
        read_urdf(path, tip="panda_hand_tcp", locked=("panda_finger_joint1=0.5",))


def test_a_zero_axis_is_fine_on_a_fixed_joint_and_an_error_on_a_moving_one(tmp_path):
    text = SECOND.read_text()
    fixed = text.replace('type="fixed">', 'type="fixed">\n    <axis xyz="0 0 0"/>', 1)
    assert fixed != text
    (tmp_path / "fixed.urdf").write_text(fixed)
    r = _cli("model", "links", "--links", str(tmp_path / "fixed.urdf"))
    assert r.returncode == 0, r.stderr
    kinova = read_urdf(_path("kinova"), tip="j2s6s200_end_effector")  # its fixed joints are written that way
    assert kinova.n_joints == 6
    moving = text.replace('<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>', 1)
    assert moving != text
    (tmp_path / "moving.urdf").write_text(moving)
    r = _cli("model", "links", "--links", str(tmp_path / "moving.urdf"))
    assert r.returncode == 2 and "non-zero axis" in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_and_planar_joints_are_refused_in_one_line(tmp_path, kind):
    text = SECOND.read_text().replace('type="fixed"', f'type="{kind}"', 1)
    (tmp_path / "x.urdf").write_text(text)
    r = _cli("model", "links", "--links", str(tmp_path / "x.urdf"))
    assert r.returncode == 2 and kind in r.stderr and "fixed-base" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


@pytest.mark.parametrize("which", ["akb", "second"])
def test_the_recursive_dynamics_equal_the_symbolic_derivation(which):
    """The two engines to 1e-12 (relative) at 50 random states: the exact Lagrangian derivation (the audit's ground
    truth) and RNEA / ABA; also the energies, which the recursive model computes by forward kinematics."""
    sym = ex.build_model("links") if which == "akb" else ex.build_model("links", links=SECOND, engine="symbolic")
    rec = ex.build_model("links", engine="recursive") if which == "akb" else ex.build_model(
        "links", links=SECOND, engine="recursive")
    assert rec.engine == "recursive" and sym.engine == "symbolic" and rec.n_joints == sym.n_joints
    chain = chain_of(sym.links)
    for q, qd, _, tau in random_states(chain):
        assert _rel(rec.inertia(q), sym.inertia(q)) < 1e-12
        assert _rel(rec.coriolis(q, qd), sym.coriolis(q, qd)) < 1e-12
        assert _rel(rec.gravload(q), sym.gravload(q)) < 1e-12
        assert _rel(rec.fdyn(q, qd, tau), sym.fdyn(q, qd, tau)) < 1e-12
        assert _rel(rec.kinetic(q, qd), sym.kinetic(q, qd)) < 1e-12
        # the potentials may differ by a constant: compare differences
        q2 = q + 0.1
        assert abs((rec.potential(q2) - rec.potential(q)) - (sym.potential(q2) - sym.potential(q))) < 1e-12 * (
            1.0 + abs(float(sym.potential(q))))


def test_the_recursive_model_passes_the_invariants():
    """Independent of any peer: M symmetric positive definite, M' - 2 C skew-symmetric (by a central difference of
    M along qd), and G the gradient of V."""
    model = ex.build_model("links", links=SECOND, engine="recursive")
    chain = chain_of(model.links)
    h = 1e-6
    for q, qd, _, _ in random_states(chain, 10, seed=4):
        M = model.inertia(q)
        assert np.allclose(M, M.T, rtol=0, atol=1e-14) and np.linalg.eigvalsh(M)[0] > 0
        Md = (model.inertia(q + h * qd) - model.inertia(q - h * qd)) / (2 * h)
        N = Md - 2 * model.coriolis(q, qd)
        assert np.abs(N + N.T).max() < 1e-6 * (1 + np.abs(Md).max())
        grad = np.array([(model.potential(q + h * e) - model.potential(q - h * e)) / (2 * h)
                         for e in np.eye(len(q))])  # fmt: skip
        assert np.abs(grad - model.gravload(q)).max() < 1e-6 * (1 + np.abs(grad).max())


def test_a_cold_start_on_a_new_urdf_needs_no_sympy(tmp_path):
    """The loop's model of a URDF is built without importing sympy (a new process, an empty cache)."""
    code = ("import sys, exo_design as ex\n"
            f"m = ex.build_model('links', links={str(_path('panda'))!r}, tip='panda_hand_tcp', engine='recursive')\n"
            "m.fdyn([0.1] * 7, [0.0] * 7, [0.0] * 7)\n"
            "print('sympy' in sys.modules)\n")  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={"EXO_DESIGN_CACHE": str(tmp_path), "PATH": "/usr/bin:/bin"})  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "False"


@pytest.mark.parametrize("name", ["panda", "talos-arm", "ur5", "z1"])
def test_both_engines_agree_on_the_published_descriptions(name):
    """The exact derivation and the recursive algorithms on the published descriptions (lumped as read), to 1e-12;
    the recursive ones equal Pinocchio (above), so all three agree. (Not the Kinova: its turned frames are written
    as decimals near pi, whose exact fractions make the derivation run for more than ten minutes; the recursive
    model, which needs none of it, agrees with Pinocchio above.)"""
    path, tip = _path(name), PUBLISHED[name][1]
    sym = ex.build_model("links", links=path, tip=tip, engine="symbolic")
    rec = ex.build_model("links", links=path, tip=tip, engine="recursive")
    for q, qd, _, tau in random_states(chain_of(sym.links), 20, seed=2):
        assert _rel(rec.inertia(q), sym.inertia(q)) < 1e-12
        assert _rel(rec.coriolis(q, qd) @ qd + rec.gravload(q), sym.coriolis(q, qd) @ qd + sym.gravload(q)) < 1e-12
        assert _rel(rec.fdyn(q, qd, tau), sym.fdyn(q, qd, tau)) < 1e-12


@pytest.mark.parametrize("n", [2, 3, 5, 10, 14])
def test_generated_chains_agree_with_pinocchio(n, tmp_path):
    """The scaling benchmark's chains: the recursive dynamics of n joints against Pinocchio on the chain's URDF."""
    from exo_design.model.examples import example_chain
    from exo_design.model.urdf import write_urdf

    chain = example_chain(n)
    path = write_urdf(chain, tmp_path / f"chain{n}.urdf")
    again = read_urdf(path)
    assert again.n_joints == n and again.joint_types == chain.joint_types
    _, F = recursive_functions(chain)
    worst = _against_pinocchio(path, chain, F)
    assert max(worst.values()) < TOL, worst


def test_the_figures_of_a_seven_joint_run_show_every_joint_and_its_own_estimate(tmp_path):
    """`plot` of an n-joint run: one tracking and one rate figure per joint, the rate estimate being x2_hat of that
    joint (x_hat = (x1_hat, x2_hat), n entries each), not an index fixed for five joints."""
    from exo_design.report.plotting import fig_rate_estimate, figures, write_figures
    from exo_design.sim.hybrid import simulate
    from exo_design.sim.scenario import load_scenario

    r = simulate(scenario=load_scenario("second-arm", ["horizon=0.5", "fault=[]"]))
    n = r.q.shape[1]
    assert n == 7
    names = set(figures(n))
    assert {f"tracking_q{j}" for j in (6, 7)} <= names and "fig07_tracking_q5" in names and len(names) == 2 * n + 4
    for j in (1, 6):
        line = fig_rate_estimate(r, j).axes[0].lines[1]
        np.testing.assert_array_equal(line.get_ydata(), -r.x_hat[:, n + j - 1])
    paths = write_figures(r, tmp_path, formats=("png",))
    assert len(paths) == 2 * n + 4 and all(p.stat().st_size > 0 for p in paths)


def test_the_kinova_arm_builds_with_the_default_engine_and_agrees_with_pinocchio():
    """Issue 31: a published robot with the default engine (the recursive one for a URDF; the symbolic derivation of
    the Kinova's decimal frame angles did not finish in 150 s). The model build_model gives by default, and the
    numbers `exo-design model links` prints from it, agree with Pinocchio's reduced model: to 1e-10 through the API,
    to the printed digits on the command line."""
    import re

    path, tip = _path("kinova"), PUBLISHED["kinova"][1]
    model = ex.build_model("links", links=path, tip=tip)
    assert model.engine == "recursive"
    chain = chain_of(model.links)
    pm, pd = _reduced(path, chain)
    for q, qd, _, _ in random_states(chain, 20, seed=5):
        qp = pin_configuration(pm, q)
        Mp = pin.crba(pm, pd, qp)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert _rel(model.inertia(q), Mp) < TOL
        assert _rel(model.coriolis(q, qd) @ qd + model.gravload(q), pin.rnea(pm, pd, qp, qd, np.zeros(pm.nv))) < TOL
    q = np.array([0.5, 0.4, -0.9, 0.6, -0.7, 0.5])  # the command's default state, repeated to six joints
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "model", "links", "--links", str(path), "--tip", tip],
                       capture_output=True, text=True, timeout=600)  # a guard against a hang, not a timing assertion
    assert r.returncode == 0, r.stderr
    g_text = re.search(r"G\(q\) \[N m\] = \[([^\]]*)\]", r.stdout, re.S).group(1)
    g = np.array([float(x) for x in g_text.split()])
    assert np.abs(g - pin.computeGeneralizedGravity(pm, pd, pin_configuration(pm, q))).max() < 1e-5  # 6 decimals
