"""Invariants of the dynamics: symmetry, positive definiteness, skew-symmetry of Mdot - 2C,
C qd against the Lagrangian velocity torque, G against dV/dq, fdyn residuals, batches, energy."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from conftest import Q_TEST, QD_TEST
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

angle = st.floats(-np.pi, np.pi, allow_nan=False)
rate = st.floats(-3.0, 3.0, allow_nan=False)
joints = st.tuples(angle, angle, angle, angle, angle).map(np.array)
rates = st.tuples(rate, rate, rate, rate, rate).map(np.array)


def _fd_mdot(model, q, qd, h=1e-5):
    """dM/dt along qd by central differences (independent of the symbolic derivative)."""
    return (model.inertia(q + h * qd) - model.inertia(q - h * qd)) / (2 * h)


def _fd_grad(fun, q, h=1e-6):
    g = np.zeros(5)
    for k in range(5):
        e = np.zeros(5)
        e[k] = h
        g[k] = (fun(q + e) - fun(q - e)) / (2 * h)
    return g


@pytest.mark.parametrize("form", ["full", "paper", "printed"])
def test_inertia_is_symbolically_symmetric(form, request):
    M = request.getfixturevalue(form).sym.M
    assert M == M.T


@given(q=joints)
def test_full_inertia_symmetric_positive_definite_on_the_torus(full, q):
    M = full.inertia(q)
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M)[0] > 0.17


@given(q2=angle, q3=angle, rest=st.tuples(angle, angle, angle))
def test_paper_inertia_bounds_on_the_torus(paper, q2, q3, rest):
    """MODEL_NOTES 3: smallest eigenvalue 0.1796 (M55); arm block between 1.083 and 7.755."""
    q = np.array([rest[0], q2, q3, rest[1], rest[2]])
    M = paper.inertia(q)
    assert np.array_equal(M, M.T)
    ev = np.linalg.eigvalsh(M)
    assert ev[0] >= 0.1796 - 1e-4
    arm = np.linalg.eigvalsh(M[:3, :3])
    assert arm[0] >= 1.083 - 1e-3 and arm[-1] <= 7.755 + 1e-3
    # q1, q4 and q5 do not enter the frozen-wrist form.
    np.testing.assert_array_equal(M, paper.inertia(np.array([0.0, q2, q3, 0.0, 0.0])))


def test_paper_inertia_extremes_on_a_grid(paper):
    """The bounds above are attained: a fine (q2, q3) grid reaches them to 1e-3."""
    g = np.linspace(-np.pi, np.pi, 181)
    q = np.zeros((181, 181, 5))
    q[..., 1], q[..., 2] = np.meshgrid(g, g, indexing="ij")
    M = paper.inertia(q)
    assert np.linalg.eigvalsh(M)[..., 0].min() == pytest.approx(0.1796, abs=1e-4)
    arm = np.linalg.eigvalsh(M[..., :3, :3])
    assert arm[..., 0].min() == pytest.approx(1.083, abs=1e-3)
    assert arm[..., -1].max() == pytest.approx(7.755, abs=1e-3)


def test_full_mdot_minus_2c_is_skew_symbolically(full):
    sym = full.sym
    N = sym.Mdot - 2 * sym.C
    S = N + N.T
    for i in range(5):
        for j in range(i, 5):
            assert sp.expand(S[i, j]) == 0, (i, j)


def test_paper_mdot_minus_2c_is_not_skew_symbolically(paper):
    sym = paper.sym
    N = sym.Mdot - 2 * sym.C
    S = N + N.T
    nonzero = [(i, j) for i in range(5) for j in range(i, 5) if sp.expand(S[i, j]) != 0]
    assert nonzero, "the paper's C factorisation should not be the Christoffel form"


@given(q=joints, qd=rates)
def test_full_mdot_minus_2c_is_skew_numerically(full, q, qd):
    N = _fd_mdot(full, q, qd) - 2 * full.coriolis(q, qd)
    assert np.abs(N + N.T).max() < 1e-7


def test_paper_mdot_minus_2c_is_not_skew_numerically(paper):
    N = _fd_mdot(paper, Q_TEST, QD_TEST) - 2 * paper.coriolis(Q_TEST, QD_TEST)
    assert np.abs(N + N.T).max() > 1e-2


@given(q=joints, qd=rates)
def test_full_velocity_torque_is_lagrangian(full, q, qd):
    """C qd = Mdot qd - d/dq (qd^T M qd / 2), both sides by finite differences of M only."""
    lhs = full.coriolis(q, qd) @ qd
    rhs = _fd_mdot(full, q, qd) @ qd - _fd_grad(lambda x: 0.5 * qd @ full.inertia(x) @ qd, q)
    np.testing.assert_allclose(lhs, rhs, atol=2e-7)


@given(q=joints)
def test_full_gravity_is_the_gradient_of_its_potential(full, q):
    np.testing.assert_allclose(full.gravload(q), _fd_grad(full.potential, q), atol=2e-7)


def test_paper_gravity_is_not_a_gradient(paper):
    """dG5/dq2 = g5 C23 but dG2/dq5 = 0 (MODEL_NOTES 4, item 13)."""
    h = 1e-6
    e2, e5 = np.eye(5)[1] * h, np.eye(5)[4] * h
    d5_2 = (paper.gravload(Q_TEST + e2)[4] - paper.gravload(Q_TEST - e2)[4]) / (2 * h)
    d2_5 = (paper.gravload(Q_TEST + e5)[1] - paper.gravload(Q_TEST - e5)[1]) / (2 * h)
    assert d2_5 == 0.0  # exact: G2 of the paper form does not contain q5 at all
    assert d5_2 == pytest.approx(paper.params["g5"] * np.cos(Q_TEST[1] + Q_TEST[2]), rel=1e-6)


@pytest.mark.parametrize("form", ["full", "paper", "printed"])
def test_fdyn_solves_the_equation_of_motion_in_batches(form, request, rng):
    model = request.getfixturevalue(form)
    q = rng.uniform(-np.pi, np.pi, (4, 50, 5))
    qd = rng.uniform(-2, 2, (4, 50, 5))
    tau = rng.uniform(-20, 20, (4, 50, 5))
    qdd = model.fdyn(q, qd, tau)
    assert qdd.shape == (4, 50, 5)
    M, C, G = model.inertia(q), model.coriolis(q, qd), model.gravload(q)
    assert M.shape == (4, 50, 5, 5) and C.shape == (4, 50, 5, 5) and G.shape == (4, 50, 5)
    res = np.einsum("...ij,...j->...i", M, qdd) + np.einsum("...ij,...j->...i", C, qd) + G - tau
    assert np.abs(res).max() < 1e-10
    # The batch equals the state-by-state evaluation (the same expressions; to 1e-14 relative, not
    # bit for bit, since the single and the mapped function may be compiled on different paths).
    close = {"rtol": 1e-14, "atol": 1e-13}
    for idx in [(0, 0), (3, 49), (2, 17)]:
        np.testing.assert_allclose(model.fdyn(q[idx], qd[idx], tau[idx]), qdd[idx], **close)
        np.testing.assert_allclose(model.coriolis(q[idx], qd[idx]), C[idx], **close)
        np.testing.assert_allclose(model.inertia(q[idx]), M[idx], **close)


def test_batch_arguments_broadcast(full, rng):
    q = rng.uniform(-np.pi, np.pi, (7, 5))
    out = full.fdyn(q, QD_TEST, np.zeros(5))
    assert out.shape == (7, 5)
    np.testing.assert_allclose(out[3], full.fdyn(q[3], QD_TEST, np.zeros(5)), rtol=1e-14, atol=1e-13)
    assert full.kinetic(q, QD_TEST).shape == (7,)
    assert full.energy(q[None], QD_TEST).shape == (1, 7)


def _unforced(model, x0, t_end, gravity_scale=1.0):
    def rhs(t, x):
        q, qd = x[:5], x[5:]
        # gravity_scale != 1 adds (1 - s) G back in: the motion of a wrong G, for the control test.
        tau = (1.0 - gravity_scale) * model.gravload(q)
        return np.concatenate([qd, model.fdyn(q, qd, tau)])

    return solve_ivp(rhs, (0.0, t_end), x0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=False,
                     t_eval=np.linspace(0.0, t_end, 501))  # fmt: skip


def test_energy_is_conserved_by_the_unforced_full_model(full):
    """No torque, no friction, gravity on: E = T + V stays constant to 1e-8 relative over 5 s."""
    x0 = np.array([0.3, 0.8, -0.5, 0.7, -0.6, 0.5, -0.3, 0.4, 1.0, -0.8])
    sol = _unforced(full, x0, 5.0)
    assert sol.success
    q, qd = sol.y[:5].T, sol.y[5:].T
    E = full.energy(q, qd)
    T = full.kinetic(q, qd)
    assert np.ptp(T) > 0.1 * abs(E[0])  # the arm really swings: energy moves between T and V
    assert np.abs(E - E[0]).max() / abs(E[0]) < 1e-8


def test_energy_check_catches_a_wrong_gravity(full):
    """Control for the test above: a 1 % error in G breaks conservation by far more than 1e-8."""
    x0 = np.array([0.3, 0.8, -0.5, 0.7, -0.6, 0.5, -0.3, 0.4, 1.0, -0.8])
    sol = _unforced(full, x0, 5.0, gravity_scale=1.01)
    E = full.energy(sol.y[:5].T, sol.y[5:].T)
    assert np.abs(E - E[0]).max() / abs(E[0]) > 1e-4
