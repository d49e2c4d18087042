"""The "links" form: derivation from link data against an independent recursive Newton-Euler
implementation, a two-link planar arm in closed form, energy, caching, and bad tables."""

from __future__ import annotations

import os
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from conftest import REPO
from scipy.integrate import solve_ivp

import exo_design as ex
from exo_design import ConfigError
from exo_design.model.derive import derive_polys
from exo_design.model.links import load_links

SHIPPED = REPO / "exo_design" / "data" / "links_akb.toml"


# ----------------------------------------------------------------------------------------------
# Recursive Newton-Euler (Craig, chapter 6, modified DH), written independently of the derivation:
# numpy floats, outward velocity/acceleration recursion, inward force/moment recursion.


def _link_transforms(table, q_moving):
    """Per link: rotation R_{i-1,i}, origin of frame i in frame i-1, joint kind, moving index."""
    out = []
    k = 0
    for i, ln in enumerate(table.links):
        moving = (i + 1) not in table.locked
        qi = q_moving[k] if moving else 0.0
        alpha = np.radians(float(ln.alpha_deg))
        theta = np.radians(float(ln.theta_deg)) + (qi if ln.joint == "revolute" else 0.0)
        d = float(ln.d) + (qi if ln.joint == "prismatic" else 0.0)
        ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
        R = np.array([[ct, -st, 0.0], [st * ca, ct * ca, -sa], [st * sa, ct * sa, ca]])
        p = np.array([float(ln.a), -sa * d, ca * d])
        out.append((R, p, ln, k if moving else None))
        k += moving
    return out


def rne(table, q, qd, qdd, gravity=True):
    """Joint torques of M(q) qdd + C(q, qd) qd + G(q) (+ reflected motor inertia)."""
    n = table.n_joints
    z = np.array([0.0, 0.0, 1.0])
    w = np.zeros(3)
    wd = np.zeros(3)
    vd = -np.array([float(g) for g in table.gravity]) if gravity else np.zeros(3)
    frames = []
    for R, p, ln, k in _link_transforms(table, q):
        Rt = R.T
        rate = qd[k] if k is not None else 0.0
        acc = qdd[k] if k is not None else 0.0
        if ln.joint == "revolute":
            w_new = Rt @ w + rate * z
            wd_new = Rt @ wd + np.cross(Rt @ w, rate * z) + acc * z
            vd_new = Rt @ (np.cross(wd, p) + np.cross(w, np.cross(w, p)) + vd)
        else:
            w_new = Rt @ w
            wd_new = Rt @ wd
            vd_new = Rt @ (np.cross(wd, p) + np.cross(w, np.cross(w, p)) + vd) + 2 * np.cross(w_new, rate * z) + acc * z
        w, wd, vd = w_new, wd_new, vd_new
        rc = np.array([float(x) for x in ln.com])
        m = float(ln.mass)
        Ic = ln.inertia_tensor()
        vdc = np.cross(wd, rc) + np.cross(w, np.cross(w, rc)) + vd
        F = m * vdc
        N = Ic @ wd + np.cross(w, Ic @ w)
        frames.append((R, p, rc, F, N, ln, k))
    tau = np.zeros(n)
    f = np.zeros(3)
    nm = np.zeros(3)
    R_next, p_next = np.eye(3), np.zeros(3)
    for R, p, rc, F, N, ln, k in reversed(frames):
        f_new = R_next @ f + F
        nm = N + R_next @ nm + np.cross(rc, F) + np.cross(p_next, R_next @ f)
        f = f_new
        if k is not None:
            tau[k] = nm[2] if ln.joint == "revolute" else f[2]
            tau[k] += float(ln.motor_inertia * ln.gear_ratio**2) * qdd[k]
        R_next, p_next = R, p
    return tau


@pytest.fixture(scope="module")
def links_model():
    return ex.build_model("links")


def test_links_equals_newton_euler(links_model, rng):
    table = links_model.links
    for _ in range(25):
        q = rng.uniform(-np.pi, np.pi, 5)
        qd = rng.uniform(-2, 2, 5)
        zero = np.zeros(5)
        G = rne(table, q, zero, zero)
        M = np.column_stack([rne(table, q, zero, e, gravity=False) for e in np.eye(5)])
        h = rne(table, q, qd, zero, gravity=False)
        np.testing.assert_allclose(links_model.gravload(q), G, atol=1e-10, rtol=0)
        np.testing.assert_allclose(links_model.inertia(q), M, atol=1e-10, rtol=0)
        np.testing.assert_allclose(links_model.coriolis(q, qd) @ qd, h, atol=1e-10, rtol=0)
        qdd = rng.uniform(-3, 3, 5)
        tau = rne(table, q, qd, qdd)
        np.testing.assert_allclose(links_model.fdyn(q, qd, tau), qdd, atol=1e-9, rtol=0)


def test_link_one_mass_and_transverse_inertia_are_inert(tmp_path):
    """The shipped stand-ins for link 1 (mass, Ixx, Iyy) do not enter the model: exactly."""
    text = SHIPPED.read_text()
    other = text.replace("mass = 1.0 ", "mass = 7.5 ", 1).replace("inertia = [0.175, 0.175, 0.35]", "inertia = [0.3, 0.2, 0.35]")
    assert other != text
    f = tmp_path / "other.toml"
    f.write_text(other)
    a, b = derive_polys(load_links()), derive_polys(load_links(f))
    assert a.M == b.M and a.G == b.G and a.V == b.V  # exact: rational polynomials


def test_links_conserves_energy(links_model):
    x0 = np.array([0.3, 0.8, -0.5, 0.7, -0.6, 0.5, -0.3, 0.4, 1.0, -0.8])

    def rhs(t, x):
        return np.concatenate([x[5:], links_model.fdyn(x[:5], x[5:], np.zeros(5))])

    sol = solve_ivp(rhs, (0, 5), x0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=np.linspace(0, 5, 501))
    E = links_model.energy(sol.y[:5].T, sol.y[5:].T)
    T = links_model.kinetic(sol.y[:5].T, sol.y[5:].T)
    assert np.ptp(T) > 0.1 * abs(E[0])
    assert np.abs(E - E[0]).max() / abs(E[0]) < 1e-8


PLANAR = """
gravity = [0.0, -9.81, 0.0]
[[link]]
joint = "revolute"
alpha_deg = 0.0
a = 0.0
d = 0.0
mass = 2.5
com = [0.35, 0.0, 0.0]
inertia = [0.01, 0.09, 0.1]
motor_inertia = 0.0
gear_ratio = 1.0
range_deg = [-180.0, 180.0]
[[link]]
joint = "revolute"
alpha_deg = 0.0
a = 0.7
d = 0.0
mass = 1.5
com = [0.25, 0.0, 0.0]
inertia = [0.004, 0.03, 0.034]
motor_inertia = 0.0
gear_ratio = 1.0
range_deg = [-180.0, 180.0]
"""


def test_two_link_planar_arm_matches_its_textbook_closed_form(tmp_path):
    f = tmp_path / "planar.toml"
    f.write_text(PLANAR)
    model = ex.build_model("links", links=f)
    assert model.n_joints == 2
    R = sp.Rational
    m1, m2, lc1, lc2, l1, I1, I2, g = R("2.5"), R("1.5"), R("0.35"), R("0.25"), R("0.7"), R("0.1"), R("0.034"), R("9.81")
    q1, q2 = model.sym.q
    qd1, qd2 = model.sym.qd
    c2 = sp.cos(q2)
    M = sp.Matrix([
        [m1 * lc1**2 + I1 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I2, m2 * (lc2**2 + l1 * lc2 * c2) + I2],
        [m2 * (lc2**2 + l1 * lc2 * c2) + I2, m2 * lc2**2 + I2],
    ])  # fmt: skip
    hh = -m2 * l1 * lc2 * sp.sin(q2)
    C = sp.Matrix([[hh * qd2, hh * (qd1 + qd2)], [-hh * qd1, 0]])
    G = sp.Matrix([(m1 * lc1 + m2 * l1) * g * sp.cos(q1) + m2 * lc2 * g * sp.cos(q1 + q2), m2 * lc2 * g * sp.cos(q1 + q2)])

    def same(a, b):
        return sp.expand(sp.expand_trig(a - b)) == 0

    for i in range(2):
        assert same(model.sym.G[i], G[i]), i
        for j in range(2):
            assert same(model.sym.M[i, j], M[i, j]), (i, j)
            assert same(model.sym.C[i, j], C[i, j]), (i, j)
    # And the numbers agree with the closed form at a state.
    qv, qdv = np.array([0.3, -1.1]), np.array([0.7, 0.4])
    subs = {q1: qv[0], q2: qv[1], qd1: qdv[0], qd2: qdv[1]}
    np.testing.assert_allclose(model.inertia(qv), np.array(M.subs(subs), dtype=float), atol=1e-13)
    np.testing.assert_allclose(model.coriolis(qv, qdv), np.array(C.subs(subs), dtype=float), atol=1e-13)


def test_links_takes_no_parameter_set_and_other_forms_no_table():
    with pytest.raises(ConfigError, match="link table"):
        ex.build_model("links", ex.load_parameters())
    with pytest.raises(ConfigError, match="only used by the 'links' form"):
        ex.build_model("full", links=SHIPPED)


def test_a_second_start_does_not_derive_again(tmp_path):
    env = dict(os.environ, EXO_DESIGN_CACHE=str(tmp_path))
    code = (
        "import exo_design as ex; from exo_design.model import derive as d; from unittest import mock\n"
        "with mock.patch.object(d, 'derive_polys', side_effect=RuntimeError('derived again')) as p:\n"
        "    m = ex.build_model('links')\n"
        "print(m.compiled.from_cache, repr(float(m.inertia([0.1]*5)[0, 0])))"
    )
    warmup = "import exo_design as ex; m = ex.build_model('links'); print(repr(float(m.inertia([0.1]*5)[0, 0])))"
    first = subprocess.run([sys.executable, "-c", warmup], env=env, capture_output=True, text=True, check=True)
    second = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert second.returncode == 0, second.stderr
    cached, value = second.stdout.split()
    assert cached == "True" and value == first.stdout.strip()


def _row_edit(text, row, old, new):
    """Replace ``old`` by ``new`` inside the row-th [[link]] table (1-based)."""
    parts = text.split("\n[[link]]\n")
    assert old in parts[row], (row, old)
    parts[row] = parts[row].replace(old, new, 1)
    return "\n[[link]]\n".join(parts)


BAD_TABLES = {
    "missing field": (lambda t: _row_edit(t, 2, "d = 0.2435\n", ""), "link[2].d"),
    "unknown field": (lambda t: _row_edit(t, 3, "mass = 4.8", "mass = 4.8\ncolour = 1"), "link[3].colour"),
    "zero mass": (lambda t: _row_edit(t, 4, "mass = 0.82", "mass = 0.0"), "link[4].mass"),
    "negative mass": (lambda t: _row_edit(t, 2, "mass = 17.4", "mass = -17.4"), "link[2].mass"),
    "inertia not PSD": (lambda t: _row_edit(t, 5, "inertia = [0.3e-3, 0.3e-3, 0.4e-3]", "inertia = [0.3e-3, -0.3e-3, 0.4e-3]"),
                        "link[5].inertia"),
    "products not PSD": (lambda t: _row_edit(t, 5, "inertia = [0.3e-3, 0.3e-3, 0.4e-3]",
                                             "inertia = [0.3e-3, 0.3e-3, 0.4e-3, 0.5e-3, 0.0, 0.0]"), "link[5].inertia"),
    "triangle inequality": (lambda t: _row_edit(t, 4, "inertia = [1.8e-3, 1.8e-3, 1.3e-3]", "inertia = [1.8e-3, 0.2e-3, 2.3e-3]"),
                            "link[4].inertia"),
    "triangle, waiver removed": (lambda t: _row_edit(t, 3, "inertia_waiver", "note"), "link[3].inertia"),
    "inertia of 4 numbers": (lambda t: _row_edit(t, 2, "inertia = [0.13, 0.524, 0.539]", "inertia = [0.13, 0.524, 0.539, 0.0]"),
                             "link[2].inertia"),
    "non-numeric com": (lambda t: _row_edit(t, 2, "com = [0.068, 0.006, -0.016]", 'com = [0.068, "x", -0.016]'), "link[2].com"),
    "nan mass": (lambda t: _row_edit(t, 2, "mass = 17.4", "mass = nan"), "link[2].mass"),
    "unknown joint kind": (lambda t: _row_edit(t, 1, 'joint = "revolute"', 'joint = "spherical"'), "link[1].joint"),
    "reversed range": (lambda t: _row_edit(t, 2, "range_deg = [-90.0, 150.0]", "range_deg = [150.0, -90.0]"), "link[2].range_deg"),
    "locked joint that does not exist": (lambda t: t.replace("locked = [6]", "locked = [7]"), "locked"),
    "locked joint not an integer": (lambda t: t.replace("locked = [6]", 'locked = ["6"]'), "locked"),
    "no gravity": (lambda t: t.replace("gravity = [0.0, 0.0, -9.81]", ""), "gravity"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(BAD_TABLES))
def test_bad_link_table_names_row_and_field(tmp_path, case):
    mutate, key = BAD_TABLES[case]
    f = tmp_path / "bad.toml"
    f.write_text(mutate(SHIPPED.read_text()))
    with pytest.raises(ConfigError) as info:
        load_links(f)
    assert info.value.key == key and str(f) in str(info.value), str(info.value)


def test_shipped_table_is_exact_and_reports_its_waiver():
    table = load_links()
    assert table.n_joints == 5 and table.locked == (6,)
    assert table.links[1].d == Fraction(487, 2000)
    findings = table.findings()
    assert len(findings) == 1 and "link 3" in findings[0] and "0.0075" in findings[0]
    # the wearer's mapping is printed with the link data (the audit's "Link data" section)
    (line,) = table.wearer_lines()
    assert line.startswith("wearer: upper arm on link 2") and "hand on link 6" in line


RPR = """
gravity = [0.0, 0.0, -9.81]
[[link]]
joint = "revolute"
alpha_deg = 0.0
a = 0.0
d = 0.3
mass = 3.0
com = [0.02, 0.01, 0.1]
inertia = [0.05, 0.06, 0.04]
motor_inertia = 1e-4
gear_ratio = 50.0
range_deg = [-170.0, 170.0]
[[link]]
joint = "prismatic"
alpha_deg = -90.0
a = 0.1
d = 0.2
theta_deg = 30.0
mass = 2.0
com = [0.0, 0.03, -0.15]
inertia = [0.03, 0.03, 0.01, 0.001, 0.0, 0.002]
motor_inertia = 2e-5
gear_ratio = 20.0
range = [0.0, 0.5]
[[link]]
joint = "revolute"
alpha_deg = 90.0
a = 0.0
d = 0.05
mass = 1.0
com = [0.05, 0.0, 0.02]
inertia = [0.004, 0.005, 0.006]
motor_inertia = 1e-5
gear_ratio = 30.0
range_deg = [-120.0, 120.0]
"""


def test_prismatic_joint_and_offsets_match_newton_euler(tmp_path, rng):
    """A revolute-prismatic-revolute arm with a twist, a joint-angle offset and inertia products."""
    f = tmp_path / "rpr.toml"
    f.write_text(RPR)
    model = ex.build_model("links", links=f)
    table = model.links
    assert model.n_joints == 3 and table.links[1].range == (0.0, 0.5)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 3)
        q[1] = rng.uniform(0.0, 0.5)
        qd, qdd = rng.uniform(-2, 2, (2, 3))
        np.testing.assert_allclose(model.fdyn(q, qd, rne(table, q, qd, qdd)), qdd, atol=1e-9, rtol=0)
        np.testing.assert_allclose(model.gravload(q), rne(table, q, np.zeros(3), np.zeros(3)), atol=1e-10)
    # The prismatic coordinate enters polynomially, never through a sine or cosine.
    q2 = model.sym.q[1]
    assert not any(a.has(q2) for a in model.sym.M.atoms(sp.sin, sp.cos))


# P. Corke's mdl_puma560 (Robotics Toolbox), typed here: standard Denavit-Hartenberg rows (d, a, alpha) of joints
# 1-5, frame i reached from frame i-1 by RotZ(t_i) TransZ(d_i) TransX(a_i) RotX(alpha_i), and its joint limits.
CORKE_DH = [(0.0, 0.0, np.pi / 2), (0.0, 0.4318, 0.0), (0.15005, 0.0203, -np.pi / 2), (0.4318, 0.0, np.pi / 2),
            (0.0, 0.0, -np.pi / 2)]  # fmt: skip
CORKE_QLIM_DEG = [(-160.0, 160.0), (-45.0, 225.0), (-225.0, 45.0), (-110.0, 170.0), (-100.0, 100.0)]


def _corke_directions(t):
    """Corke's upper arm (x2), forearm (z3, along d4) and approach (z5) directions in frame 0."""
    T, frames = np.eye(4), []
    for (d, a, al), ti in zip(CORKE_DH, t, strict=True):
        ct, st, ca, sa = np.cos(ti), np.sin(ti), np.cos(al), np.sin(al)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d],
                          [0, 0, 0, 1]])  # fmt: skip
        frames.append(T)
    return np.concatenate([frames[1][:3, 0], frames[2][:3, 2], frames[4][:3, 2]])


def _akb_directions(q):
    """The shipped table's upper arm (x2, along a2), forearm (z4, along d4) and approach (z6) directions."""
    from conftest import akb_frames

    f = akb_frames(q)
    return np.concatenate([f[1][:3, 0], f[3][:3, 2], f[5][:3, 2]])


def test_the_pumas_limits_in_the_provenance_are_corkes_and_map_to_this_tables_angles(rng):
    """Corke's model and the AKB table describe one arm in two conventions: its links point the same ways exactly
    when q = (t1, -t2, -t3, t4, -t5) (and under no other choice of signs), so Corke's limits on t are the table's on
    q with joints 2, 3 and 5 reversed: the PUMA's joint 2 spans [-225, 45] degrees here, joint 3 [-45, 225]. The
    file keeps Corke's limits, as printed, in its provenance."""
    import itertools

    qs = rng.uniform(-np.pi, np.pi, (20, 5))
    s = np.array([1.0, -1.0, -1.0, 1.0, -1.0])
    assert max(np.abs(_akb_directions(q) - _corke_directions(s * q)).max() for q in qs) < 1e-12
    for other in itertools.product((1.0, -1.0), repeat=5):
        if not np.array_equal(other, s):
            assert max(np.abs(_akb_directions(q) - _corke_directions(np.array(other) * q)).max() for q in qs) > 0.1
    doc = _akb_doc()
    assert [tuple(r) for r in doc["provenance"]["puma_range_deg"][:5]] == CORKE_QLIM_DEG
    mapped = _puma_in_table_angles()
    assert mapped[1] == (-225.0, 45.0) and mapped[2] == (-45.0, 225.0)


def _akb_doc():
    import tomllib
    from importlib import resources

    return tomllib.loads(resources.files("exo_design.data").joinpath("links_akb.toml").read_text())


def _puma_in_table_angles():
    s = (1.0, -1.0, -1.0, 1.0, -1.0)
    return [tuple(sorted((si * lo, si * hi))) for si, (lo, hi) in zip(s, CORKE_QLIM_DEG, strict=True)]


# The AAOS mean ranges (Norkin and White, Table A.1; degrees from the anatomical zero), typed here.
AAOS_DEG = {"shoulder_flexion": 180.0, "shoulder_extension": 60.0, "shoulder_abduction": 180.0,
            "elbow_flexion": 150.0, "elbow_extension": 0.0, "forearm_pronation": 80.0, "forearm_supination": 80.0,
            "wrist_flexion": 80.0, "wrist_extension": 70.0}  # fmt: skip


def test_the_joint_ranges_are_the_exoskeletons_stops_the_wearers_ranges_else_the_pumas():
    """Issue 41 item 1: each end of a joint's range is the AAOS range of the motion its [[wearer_joint]] row names
    (zero + positive motion, zero - negative motion, in degrees of q), and the PUMA's limit (in this table's angles)
    where the row names no motion: joint 1's lower end."""
    doc = _akb_doc()
    puma = _puma_in_table_angles()
    rows = {r["link"]: r for r in doc["wearer_joint"]}
    for j, link in enumerate(doc["link"][:5], start=1):
        r = rows[j]
        zero = np.degrees(r["zero"])
        lo = zero - AAOS_DEG[r["negative"]] if r.get("negative") else puma[j - 1][0]
        hi = zero + AAOS_DEG[r["positive"]] if r.get("positive") else puma[j - 1][1]
        assert link["range_deg"] == pytest.approx([lo, hi], abs=1e-9), j
    assert [tuple(r["range_deg"]) for r in doc["link"][:5]] == [(-160.0, 180.0), (-90.0, 150.0), (-60.0, 90.0),
                                                               (-80.0, 80.0), (-70.0, 80.0)]  # fmt: skip
    assert doc["link"][5]["range_deg"] == [-266.0, 266.0]  # joint 6, locked: the PUMA's
    # the package's own mapping of the ranges agrees with the table where the wearer gives an end
    from exo_design.model.links import load_links
    from exo_design.patient.ranges import wearer_ranges

    table = load_links()
    wr, _ = wearer_ranges(table)
    for (a, b), link in zip(wr, [ln for k, ln in enumerate(table.links, 1) if k not in table.locked], strict=True):
        if np.isfinite(a):
            assert a == pytest.approx(link.range[0], abs=1e-12)
        assert b == pytest.approx(link.range[1], abs=1e-12)
