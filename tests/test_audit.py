"""The audit: it finds, by itself, every item of MODEL_NOTES section 4, nothing structural in "full",
and recomputes the constants so that "full" equals "links" exactly."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import exo_design as ex
from exo_design.audit import run_audit


@pytest.fixture(scope="module")
def report():
    return run_audit()


def _find(report, form, entry=None, kind=None, aspect=None):
    out = [f for f in report.findings if f.form == form and (entry is None or f.entry == entry)
           and (kind is None or f.kind == kind) and (aspect is None or aspect in f.aspects)]  # fmt: skip
    return out


def _one(report, form, entry, **kw):
    hits = _find(report, form, entry, **kw)
    assert hits, f"no finding for {form} {entry} {kw}"
    return hits[0]


def test_item_01_m11_uses_i19_where_i1_belongs(report):
    f = _one(report, "printed", "M11", aspect="wrong constant")
    assert "uses I19" in f.detail and "uses I1" in f.detail
    assert _one(report, "constants", "I1", kind="unused constant")


def test_item_02_m11_lost_bracket(report):
    f = _one(report, "printed", "M11", aspect="pure number")
    for name in ("I8", "I9", "I10", "I11", "I12"):
        assert f"{name} x1/2" in f.detail
    assert "at q = 0: form 6.549" in f.detail


def test_item_03_m22_lost_bracket_and_wrong_angle(report):
    f = _one(report, "printed", "M22", kind="wrong angle")
    assert f.printed == "I9*(cos(q2))" and f.derived == "I9*(2*cos(q3))"
    assert "I10 x1/2" in f.detail and "I11 x1/2" in f.detail


def test_item_04_im3_missing_from_table_1(report):
    assert _one(report, "constants", "Im3", kind="constant not in Table 1")


@pytest.mark.parametrize("name, verdict", [
    ("I11", "sign and decimal error"), ("I12", "sign error"), ("I13", "sign error"), ("I14", "sign error"),
    ("I15", "decimal error"), ("I16", "sign error"), ("I17", "value of I21 copied"),
])  # fmt: skip
def test_item_05_table_1_errors(report, name, verdict):
    f = _one(report, "constants", name, kind="Table constant")
    assert f.detail.startswith(verdict) and f.decided


@pytest.mark.parametrize("name", ["I19", "I20"])
def test_item_05_table_1_duplicates(report, name):
    assert _one(report, "constants", name, kind="listed twice")


def test_item_06_c1(report):
    f = _one(report, "printed", "h1[qd1*qd2]")
    assert {"wrong angle", "spurious term"} <= set(f.aspects)
    for name in ("I4", "I10", "I5"):  # I4 S23 C2, -I10 2 S23, I5 (1 - 2 S23)
        assert f"{name}: form" in f.detail


def test_item_07_c4_at_c13_times_qd1(report):
    f = _one(report, "printed", "h1[qd2*qd3]", kind="misplaced term")
    assert f.derived == "they belong in h1[qd1*qd3]"
    assert "I9" in f.detail  # -I9 cos(q2) sin(2 q2) differs from the derivation's term


def test_item_08_c7_doubled_i9(report):
    f = _one(report, "printed", "h2[qd2*qd3]", kind="lost factor")
    assert f.printed == "I9 x2"


def test_item_09_c8_belongs_at_c31_and_c5_does_not(report):
    f = _one(report, "printed", "h2[qd3^2]", kind="misplaced term")
    assert f.derived == "they belong in h3[qd1^2]"
    g = _one(report, "printed", "h3[qd1^2]", aspect="spurious term")  # the printed c5 at C31
    assert "uses I14, I16, I17" in g.printed


def test_item_10_c9_belongs_at_c51(report):
    f = _one(report, "printed", "h3[qd2^2]", kind="misplaced term")
    assert f.derived == "they belong in h5[qd1^2]"
    assert "pure number" in f.aspects  # its first term lacks its constant
    assert "I10 x2" in f.detail and "I26 absent" in f.detail  # -2 I10 for -I10; I26 missing


def test_item_11_c10_c11_name_clash(report):
    f = _one(report, "printed", "h4[qd1*qd2]", kind="wrong constant")
    assert "AKB's I19 (I25 in this package)" in f.detail and "AKB's I20 (I26 in this package)" in f.detail
    g = _one(report, "printed", "h4[qd1*qd3]", kind="wrong constant")
    assert g.printed == "uses I19, I20"


def test_item_12_qd4_qd5_velocity_terms_dropped(report):
    f = _one(report, "printed", "C (qd4, qd5 columns)", kind="missing velocity terms")
    assert "h5[qd1*qd4]" in f.derived and "h1[qd1*qd5]" in f.derived
    assert not _find(report, "paper", kind="missing velocity terms")  # the corrected form has them


def test_item_13_gravity_not_a_gradient(report):
    for form in ("printed", "paper"):
        f = _one(report, form, "gradient", kind="G not a gradient")
        assert "(2, 5)" in f.printed


def test_item_14_not_skew(report):
    for form in ("printed", "paper"):
        assert _one(report, form, "skew", kind="Mdot - 2C not skew-symmetric")
    assert not _find(report, "full", "skew") and not _find(report, "links", "skew")


def test_item_15_table_2(report):
    g5 = _one(report, "constants", "g5", kind="Table constant")
    assert g5.decided and "corrected value agrees better" in g5.detail
    g2 = _one(report, "constants", "g2", kind="Table constant")
    assert not g2.decided and g2.detail.startswith("undecided")


def test_nothing_structural_in_full_and_the_corrected_form(report):
    assert not [c for c in report.comparisons["full"] if c.structural]
    assert not report.comparisons["full"]
    assert not [c for c in report.comparisons["paper"] if c.structural]
    assert not _find(report, "full") and not _find(report, "links")


def test_per_form_properties(report):
    by = {c.form: c for c in report.checks}
    for form in ("links", "full"):
        c = by[form]
        assert c.symmetric.holds and c.positive_definite.holds and c.skew.holds and c.gradient.holds
        # exact: the identity is proved in the rational ring, so the recorded deviation is 0 exactly
        assert c.velocity_torque.holds and c.velocity_torque.deviation == 0.0
    assert by["paper"].positive_definite.deviation == pytest.approx(0.1796, abs=1e-4)
    assert by["paper"].velocity_torque.deviation < 0.01  # AKB's simplification, small
    assert by["printed"].velocity_torque.deviation > 1.0  # the typos, large


def test_constants_recomputed_match_the_notes(report):
    """MODEL_NOTES 6: I13 = 0.6903, I8 = 0.3721, I20 = 0.3337, I14 = -0.1341, g1 = -37.23, g2 = -8.454,
    g5 = -0.02825; 30 of 34 AKB constants within 1 %, the exceptions I2 (+8.6 %), I3 (+16 %), Im3 (+4 %)."""
    v = report.constants.values
    for name, ref in {"I13": 0.6903, "I8": 0.3721, "I20": 0.3337, "I14": -0.1341, "g1": -37.23, "g2": -8.454,
                      "g5": -0.02825}.items():  # fmt: skip
        assert v[name] == pytest.approx(ref, abs=5e-4 * max(1, abs(ref))), name
    rows = {r.name: r for r in report.constants.rows}
    off = {n for n, r in rows.items() if abs(r.recomputed - r.corrected) > 0.0125 * abs(r.recomputed)}
    assert off == {"I2", "I3", "Im3"}
    assert (v["I2"] / 1.43 - 1) == pytest.approx(0.086, abs=0.003)
    assert (v["I3"] / 1.38 - 1) == pytest.approx(0.16, abs=0.005)
    assert report.constants.residual_full < 1e-12 and not report.constants.undetermined


def test_links_equals_full_with_the_recomputed_constants(report, rng):
    links = ex.build_model("links")
    full = ex.build_model("full")
    full_rec = full.with_params(full.params.replace(**report.constants.values))
    q = rng.uniform(-np.pi, np.pi, (200, 5))
    qd = rng.uniform(-2, 2, (200, 5))
    np.testing.assert_allclose(full_rec.inertia(q), links.inertia(q), atol=1e-9, rtol=0)
    np.testing.assert_allclose(full_rec.gravload(q), links.gravload(q), atol=1e-9, rtol=0)
    h_f = np.einsum("nij,nj->ni", full_rec.coriolis(q, qd), qd)
    h_l = np.einsum("nij,nj->ni", links.coriolis(q, qd), qd)
    np.testing.assert_allclose(h_f, h_l, atol=1e-9, rtol=0)


def test_audit_cli_writes_json_and_markdown(tmp_path):
    js, md = tmp_path / "a.json", tmp_path / "a.md"
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "audit", "--json", str(js), "--markdown", str(md)],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 0, r.stderr
    data = json.loads(js.read_text())
    assert data["schema"] == "exo_design.audit/1" and len(data["findings"]) >= 30
    text = md.read_text()
    assert "## Findings" in text and "## Constants recomputed from the link data" in text


def test_audit_cli_bad_table_exits_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("gravity = [0, 0]\n")
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "audit", "--links", str(bad)],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and "Traceback" not in r.stderr and str(bad) in r.stderr
