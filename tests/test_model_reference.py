"""The MODEL_NOTES reference values for the forms "paper" (section 3) and "full" (section 5)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import Q_TEST, QD_TEST

import exo_design as ex
from exo_design import ModelError, UnknownFormError

ABS = 1e-4


def test_paper_at_zero(paper):
    M = paper.inertia(np.zeros(5))
    expected = {(0, 0): 3.928, (0, 1): -0.11063, (0, 2): -0.13443, (1, 1): 6.7735, (1, 2): 0.3245,
                (2, 2): 1.1625, (2, 4): 0.00189, (3, 3): 0.20164, (4, 4): 0.17964}  # fmt: skip
    for (i, j), v in expected.items():
        assert M[i, j] == pytest.approx(v, abs=ABS), (i, j)
    # Entries not listed are zero (section 3), by the structure of the form.
    listed = {(i, j) for i, j in expected} | {(j, i) for i, j in expected}
    for i in range(5):
        for j in range(5):
            if (i, j) not in listed:
                assert M[i, j] == 0.0, (i, j)  # exact: a structural zero of the model
    np.testing.assert_allclose(paper.gravload(np.zeros(5)), [0, -36.951, 0.249, 0, 0], atol=ABS)


def test_paper_at_the_test_point(paper):
    M = paper.inertia(Q_TEST)
    for (i, j), v in {(0, 0): 3.46628, (0, 1): 0.17446, (1, 1): 6.19709, (1, 2): 0.03629}.items():
        assert M[i, j] == pytest.approx(v, abs=ABS), (i, j)
    G = paper.gravload(Q_TEST)
    assert G[1] == pytest.approx(-29.58787, abs=ABS)
    assert G[2] == pytest.approx(4.27839, abs=ABS)
    assert G[4] == pytest.approx(0.01352, abs=ABS)
    h = paper.coriolis(Q_TEST, QD_TEST) @ QD_TEST
    np.testing.assert_allclose(h, [0.09968, 0.03454, -0.02378, 0.00005, -0.00007], atol=ABS)


def test_full_at_the_test_point(full):
    M = full.inertia(Q_TEST)
    expected = {(0, 0): 3.46574, (0, 1): 0.17488, (0, 3): 0.00115, (1, 1): 6.19614, (2, 2): 1.16192, (2, 4): 0.00136}
    for (i, j), v in expected.items():
        assert M[i, j] == pytest.approx(v, abs=ABS), (i, j)
    h = full.coriolis(Q_TEST, QD_TEST) @ QD_TEST
    np.testing.assert_allclose(h, [0.0996, 0.03482, -0.02355, -0.0001, 0.00004], atol=ABS)
    np.testing.assert_allclose(full.gravload(Q_TEST), [0, -29.57789, 4.28837, 0.00492, 0.02448], atol=ABS)


def test_full_reduces_to_paper_plus_three_entries_with_frozen_wrist(full, paper, rng):
    """MODEL_NOTES 5: at q4 = q5 = 0, "full" is "paper" plus M14 = I23 C23, M15 = -I17 C23 and
    M25 = I10 + I21 + I11 S3; G agrees too."""
    p = full.params
    for _ in range(20):
        q = np.zeros(5)
        q[:3] = rng.uniform(-np.pi, np.pi, 3)
        Mf, Mp = full.inertia(q), paper.inertia(q)
        c23, s3 = np.cos(q[1] + q[2]), np.sin(q[2])
        extra = np.zeros((5, 5))
        extra[0, 3] = extra[3, 0] = p["I23"] * c23
        extra[0, 4] = extra[4, 0] = -p["I17"] * c23
        extra[1, 4] = extra[4, 1] = p["I10"] + p["I21"] + p["I11"] * s3
        np.testing.assert_allclose(Mf, Mp + extra, atol=1e-14)
        np.testing.assert_allclose(full.gravload(q), paper.gravload(q), atol=1e-13)


def test_printed_reads_the_lost_bracket_literally(printed):
    """MODEL_NOTES 4, typo 2: read literally, M11(0) = 6.549 instead of 3.928."""
    assert printed.inertia(np.zeros(5))[0, 0] == pytest.approx(6.549, abs=ABS)
    assert printed.params.which == "printed"


def test_unknown_form_lists_the_valid_ones():
    with pytest.raises(UnknownFormError) as info:
        ex.build_model("puma")
    for name in ("full", "paper", "printed"):
        assert name in str(info.value)


def test_energy_needs_a_potential(paper, full):
    assert full.has_potential and not paper.has_potential
    with pytest.raises(ModelError, match="not a gradient"):
        paper.energy(Q_TEST, QD_TEST)
    # The kinetic energy exists for every form and is qd^T M qd / 2.
    M = paper.inertia(Q_TEST)
    assert paper.kinetic(Q_TEST, QD_TEST) == pytest.approx(0.5 * QD_TEST @ M @ QD_TEST, rel=1e-14)
    assert full.energy(Q_TEST, QD_TEST) == pytest.approx(
        full.kinetic(Q_TEST, QD_TEST) + full.potential(Q_TEST), rel=1e-14
    )


def test_with_params_rebinds_the_constants(full):
    heavier = full.with_params(full.params.replace(g1=-40.0))
    assert heavier.compiled is full.compiled
    dg = heavier.gravload(Q_TEST) - full.gravload(Q_TEST)
    np.testing.assert_allclose(dg, [0, (-40.0 + 37.2) * np.cos(Q_TEST[1]), 0, 0, 0], atol=1e-13)
    with pytest.raises(ex.ConfigError, match="ParameterSet"):
        full.with_params({"g1": 1.0})  # type: ignore[arg-type]


def test_bad_state_shapes_are_named(full):
    with pytest.raises(ex.ConfigError, match=r"qd.*\(\.\.\., 5\)"):
        full.coriolis(Q_TEST, np.zeros(3))
    with pytest.raises(ex.ConfigError, match="q"):
        full.inertia(1.0)
