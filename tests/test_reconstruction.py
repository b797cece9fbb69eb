"""The mathematics of Chapter 2: Eq. 2.2, 2.6-2.13, against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import reaching_demos
from hypothesis import given, settings
from hypothesis import strategies as st

from pcaimit import MotionBasis
from pcaimit.derivative import derivative
from pcaimit.reconstruction import linear_correction

DT = 0.02


def bc_error(y: np.ndarray, start, goal, start_vel, goal_vel, dt: float = DT) -> np.ndarray:
    """|boundary condition residuals|: rows start pos, goal pos, start vel, goal vel."""
    v = derivative(y, dt)
    return np.abs(np.stack([y[0] - start, y[-1] - goal, v[0] - start_vel, v[-1] - goal_vel]))


# --------------------------------------------------------------------------- the basis
def test_pca_components_are_orthogonal_unit_rms_and_reproduce_the_data(demos, rng):
    demos = demos + rng.normal(0.0, 0.01, demos.shape)  # full rank: 7 components
    basis = MotionBasis.fit(demos, dt=DT, n_components=7)
    C = basis.components
    for k in range(basis.n_dims):
        gram = C[k] @ C[k].T / basis.n_steps
        np.testing.assert_allclose(gram, np.eye(7), atol=1e-10)
    np.testing.assert_allclose(basis.mean, demos.mean(axis=0), atol=1e-14)
    # 8 demos -> 7 components span the centred data exactly
    centred = demos - basis.mean
    for k in range(basis.n_dims):
        scores = centred[:, :, k] @ C[k].T / basis.n_steps
        np.testing.assert_allclose(scores @ C[k], centred[:, :, k], atol=1e-12)
    ratio = basis.explained_variance_ratio
    assert np.all(np.diff(ratio, axis=1) <= 1e-15)
    np.testing.assert_allclose(ratio.sum(axis=1), 1.0, atol=1e-12)


def test_basis_arrays_are_read_only(demos):
    basis = MotionBasis.fit(demos, dt=DT)
    with pytest.raises(ValueError):
        basis.mean[0, 0] = 1.0
    with pytest.raises(ValueError):
        basis.components[0, 0, 0] = 1.0


# --------------------------------------------------------------------------- boundary conditions
@pytest.mark.parametrize("lam", [0.0, 1e-4, 1e-2, 1.0])
def test_linear_correction_makes_positions_exact_eq_2_12(demos, lam):
    basis = MotionBasis.fit(demos, dt=DT)
    start, goal = np.array([0.1, -0.2, 0.05, 0.3]), np.array([0.5, 0.1, -0.3, 1.0])
    y = basis.generate(start, goal, lam=lam, correction="linear")
    np.testing.assert_allclose(y[0], start, atol=1e-12)
    np.testing.assert_allclose(y[-1], goal, atol=1e-12)


def test_hermite_correction_makes_positions_and_velocities_exact(demos):
    basis = MotionBasis.fit(demos, dt=DT)
    start, goal = np.array([0.1, -0.2, 0.05, 0.3]), np.array([0.5, 0.1, -0.3, 1.0])
    sv, gv = np.array([0.1, 0.0, -0.2, 0.05]), np.array([0.0, 0.3, 0.0, -0.1])
    y = basis.generate(start, goal, sv, gv, lam=1e-2, correction="hermite")
    assert bc_error(y, start, goal, sv, gv).max() < 1e-9
    # the same check catches the linear correction, which leaves velocities off
    y_lin = basis.generate(start, goal, sv, gv, lam=1e-2, correction="linear")
    assert bc_error(y_lin, start, goal, sv, gv)[2:].max() > 1e-3


def test_correction_none_is_eq_2_11_and_misses_the_boundary(demos):
    basis = MotionBasis.fit(demos, dt=DT)
    start, goal = demos[0, 0] + 0.3, demos[0, -1] - 0.3
    y_none = basis.generate(start, goal, lam=1e-2, correction="none")
    assert np.abs(y_none[0] - start).max() > 1e-3
    # Eq. 2.12 applied by hand to Eq. 2.11 gives the "linear" result
    y_lin = basis.generate(start, goal, lam=1e-2, correction="linear")
    np.testing.assert_allclose(linear_correction(y_none, start, goal), y_lin, atol=1e-12)


def test_exact_solve_meets_all_four_boundary_conditions_eq_2_6(demos):
    basis = MotionBasis.fit(demos, dt=DT, n_components=3)
    start, goal = demos[2, 0] + 0.01, demos[2, -1] - 0.02
    sv, gv = np.full(4, 0.05), np.full(4, -0.02)
    y = basis.generate(start, goal, sv, gv, lam=0, correction="none")
    assert bc_error(y, start, goal, sv, gv).max() < 1e-9


def test_exact_solve_reproduces_a_demonstration_in_the_span(rng):
    Y = reaching_demos(rng, n_demos=4)  # 3 non-zero components: every demo is in the span
    basis = MotionBasis.fit(Y, dt=DT, n_components=3)
    v = derivative(Y[1], DT)
    y = basis.generate(Y[1, 0], Y[1, -1], v[0], v[-1], lam=0, correction="none")
    np.testing.assert_allclose(y, Y[1], atol=1e-9)


def test_ridge_matches_the_argmin_of_eq_2_8(demos):
    basis = MotionBasis.fit(demos, dt=DT, n_components=3)
    lam = 0.05
    P = basis.boundary_matrix()  # (n_dims, 4, 4)
    op = basis.operator(lam=lam, correction="none")
    d = np.random.default_rng(3).normal(size=(basis.n_dims, 4))
    for k in range(basis.n_dims):
        # lam is relative: lam_k = lam * trace(P^T P) / m (ridge_regression docstring)
        lam_k = lam * np.trace(P[k].T @ P[k]) / 4
        # min ||d - P w||^2 + lam_k ||w||^2  <=>  least squares on [P; sqrt(lam_k) I]
        A = np.vstack([P[k], np.sqrt(lam_k) * np.eye(4)])
        w_ref = np.linalg.lstsq(A, np.concatenate([d[k], np.zeros(4)]), rcond=None)[0]
        np.testing.assert_allclose(op.gain[k] @ d[k], w_ref, atol=1e-12)


def test_ridge_tends_to_the_exact_solve_as_lam_goes_to_zero(demos):
    basis = MotionBasis.fit(demos, dt=DT, n_components=3)
    start, goal = demos[0, 0] + 0.05, demos[0, -1] + 0.05
    exact = basis.generate(start, goal, lam=0, correction="none")
    errors = [
        np.abs(basis.generate(start, goal, lam=lam, correction="none") - exact).max()
        for lam in (1e-8, 1e-10, 1e-12)
    ]
    # linear convergence in lam (the relative lam is scaled by trace(P^T P) / 4 ~ 60 here)
    assert errors[0] > 50 * errors[1] > 2500 * errors[2]
    assert errors[2] < 1e-6


def test_ridge_prevents_the_over_response_of_fig_2_1():
    # Two dominant modes that vanish at both ends plus slight noise: P is nearly singular
    # (the third component is noise), so the exact solve (Eq. 2.7) uses huge weights to
    # meet the velocity conditions; the ridge solve (Eq. 2.10) stays near the demos.
    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, 201)[:, None]
    base = 10 * s**3 - 15 * s**4 + 6 * s**5
    Y = np.stack(
        [
            base * 0.4
            + rng.normal(0, 0.05) * np.sin(np.pi * s) ** 4
            + rng.normal(0, 0.05) * np.sin(2 * np.pi * s) ** 4
            + rng.normal(0, 0.002, (201, 1)).cumsum(0) * 0.05
            for _ in range(6)
        ]
    )
    basis = MotionBasis.fit(Y, dt=DT, n_components=3)
    start, goal = np.array([0.0]), np.array([0.4])
    sv, gv = np.array([0.05]), np.array([-0.05])
    reference = linear_correction(basis.mean, start, goal)
    deviation = [
        np.abs(basis.generate(start, goal, sv, gv, lam=lam) - reference).max()
        for lam in (0.0, 1e-3, 1e-2, 1e-1)
    ]
    assert deviation[0] > 2.0  # metres: the over-response
    assert deviation[0] > deviation[1] > deviation[2] > deviation[3]
    assert deviation[2] < 0.5 * deviation[0]


def test_generate_batch_equals_repeated_generate(demos, rng):
    basis = MotionBasis.fit(demos, dt=DT)
    starts, goals = rng.normal(size=(5, 4)), rng.normal(size=(5, 4))
    svs, gvs = rng.normal(size=(5, 4)), rng.normal(size=(5, 4))
    for corr in ("linear", "hermite", "none"):
        batch = basis.generate_batch(starts, goals, svs, gvs, lam=1e-2, correction=corr)
        assert batch.shape == (5, 201, 4)
        for i in range(5):
            one = basis.generate(starts[i], goals[i], svs[i], gvs[i], lam=1e-2, correction=corr)
            np.testing.assert_allclose(batch[i], one, atol=1e-13)


def test_fewer_components_and_zero_components_baseline(demos):
    basis = MotionBasis.fit(demos, dt=DT, n_components=3)
    start, goal = demos[0, 0], demos[0, -1]
    base = basis.generate(start, goal, n_components=0)
    np.testing.assert_allclose(base, linear_correction(basis.mean, start, goal), atol=1e-12)
    one = basis.generate(start, goal, n_components=1)
    assert np.abs(one - base).max() > 1e-6


@settings(max_examples=25, deadline=None)
@given(
    n_demos=st.integers(3, 9),
    n_steps=st.integers(6, 60),
    n_dims=st.integers(1, 5),
    seed=st.integers(0, 2**31 - 1),
)
def test_boundary_conditions_hold_for_random_shapes(n_demos, n_steps, n_dims, seed):
    rng = np.random.default_rng(seed)
    Y = reaching_demos(rng, n_demos=n_demos, n_steps=n_steps, n_dims=n_dims)
    basis = MotionBasis.fit(Y, dt=0.05, n_components=min(3, n_demos))
    start, goal = rng.normal(size=n_dims), rng.normal(size=n_dims)
    sv, gv = rng.normal(size=n_dims), rng.normal(size=n_dims)
    y = basis.generate(start, goal, sv, gv, lam=1e-2, correction="hermite")
    assert y.shape == (n_steps, n_dims)
    scale = 1 + np.abs(np.concatenate([start, goal, sv, gv])).max()
    assert bc_error(y, start, goal, sv, gv, dt=0.05).max() < 1e-9 * scale * n_steps


# --------------------------------------------------------------------------- rank deficiency
def test_rank_deficient_basis_works_with_ridge_and_exact_reports_it(rng):
    Y = reaching_demos(rng, n_demos=3)  # only 2 non-zero components per dimension
    basis = MotionBasis.fit(Y, dt=DT, n_components=3)
    assert np.all(basis.components[:, 2] == 0.0)
    assert np.all(basis.explained_variance_ratio[:, 2] == 0.0)
    start, goal = Y[0, 0] + 0.1, Y[0, -1] - 0.1
    y = basis.generate(start, goal, lam=1e-2)
    np.testing.assert_allclose(y[[0, -1]], [start, goal], atol=1e-12)
    from pcaimit import SingularBoundaryError

    with pytest.raises(SingularBoundaryError, match=r"dimension 0 is singular.*lam > 0"):
        basis.generate(start, goal, lam=0)
    with pytest.raises(ArithmeticError):  # the builtin it also is
        basis.generate(start, goal, lam=0.0)


# --------------------------------------------------------------------------- re-planning
@pytest.mark.parametrize("t_c", [0.02, 1.0, 2.5, 3.94])
def test_replan_keeps_the_past_and_reaches_the_new_goal_eq_2_13(demos, t_c):
    basis = MotionBasis.fit(demos, dt=DT)
    start, goal = demos[0, 0], demos[0, -1]
    y = basis.generate(start, goal)
    new_goal = goal + np.array([0.1, -0.05, 0.02, 0.2])
    y2 = basis.replan(y, t_c, new_goal)
    c = round(t_c / DT)
    np.testing.assert_array_equal(y2[: c + 1], y[: c + 1])
    np.testing.assert_allclose(y2[-1], new_goal, atol=1e-12)
    # velocity continuity: the continued segment starts with the velocity y had at t_c
    v_c = derivative(y, DT)[c]
    v_seg = derivative(y2[c:], DT)[0]
    np.testing.assert_allclose(v_seg, v_c, atol=1e-9)
    # and ends at rest at the new goal
    np.testing.assert_allclose(derivative(y2[c:], DT)[-1], 0.0, atol=1e-9)


def test_replan_velocity_jump_is_caught_with_linear_correction(demos):
    basis = MotionBasis.fit(demos, dt=DT)
    y = basis.generate(demos[0, 0], demos[0, -1])
    y2 = basis.replan(y, 1.0, demos[0, -1] + 0.2, correction="linear")
    c = 50
    jump = np.abs(derivative(y2[c:], DT)[0] - derivative(y, DT)[c]).max()
    assert jump > 1e-4  # the thesis's Eq. 2.12 does not fix velocities


def test_replan_to_the_same_goal_stays_close_to_the_original(demos):
    basis = MotionBasis.fit(demos, dt=DT)
    y = basis.generate(demos[0, 0], demos[0, -1], correction="hermite")
    y2 = basis.replan(y, 1.0, demos[0, -1])
    assert np.abs(y2 - y).max() < 0.02


# --------------------------------------------------------------------------- lam="auto"
def test_auto_lam_score_matches_an_independent_leave_one_out(rng):
    Y = reaching_demos(rng, n_demos=6) + rng.normal(0, 0.002, (6, 201, 4))
    basis = MotionBasis.fit(Y, dt=DT, n_components=3)
    sel = basis.select_lam()
    assert sel.lam in sel.lams
    assert 0 <= sel.n_used <= 3
    assert sel.scores.shape == (4, len(sel.lams))
    i, j = 2, 8  # n_used = 2, the 9th candidate lam
    lam = sel.lams[j]
    spread = np.sqrt(np.mean((Y - Y.mean(0)) ** 2, axis=(0, 1)))
    total = 0.0
    for h in range(6):
        fold = MotionBasis.fit(np.delete(Y, h, 0), dt=DT, n_components=3)
        v = derivative(Y[h], DT)
        pred = fold.generate(Y[h, 0], Y[h, -1], v[0], v[-1], lam=lam, n_components=i)
        total += np.mean(np.sqrt(np.mean((pred - Y[h]) ** 2, axis=0)) / spread) / 6
    assert sel.scores[i, j] == pytest.approx(total, rel=1e-9)
    assert sel.scores.min() == sel.scores[sel.n_used, list(sel.lams).index(sel.lam)]
    assert sel.at_edge == (sel.n_used > 0 and sel.lam in (sel.lams[0], sel.lams[-1]))
    # rest-to-rest scoring is a different selection problem with its own scores
    rest = basis.select_lam(zero_velocity=True)
    assert not np.array_equal(rest.scores, sel.scores)
    y = basis.generate(Y[0, 0], Y[0, -1], lam="auto")
    np.testing.assert_allclose(
        y, basis.generate(Y[0, 0], Y[0, -1], lam=sel.lam, n_components=sel.n_used)
    )
