"""The gaussian prior: closed-form posterior, exactness, via points, calibration, errors.

Each check is paired with an input that must make it fail, so that it can fail.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import reaching_demos

from pcaimit.derivative import derivative
from pcaimit.errors import (
    InvalidValueError,
    PcaimitError,
    ShapeError,
    SingularBoundaryError,
    TimeOutOfRangeError,
)
from pcaimit.reconstruction import MotionBasis
from pcaimit.reconstruction.gaussian_prior import GaussianPrior, PriorHyperparameters
from pcaimit.reconstruction.trajectory_distribution import (
    ConstraintPattern,
    constraint_matrix,
)

DT = 0.02


@pytest.fixture
def basis(demos: np.ndarray) -> MotionBasis:
    return MotionBasis.fit(demos, DT, prior="gaussian")


def closed_form(prior: GaussianPrior, C: np.ndarray, c: np.ndarray, noise: np.ndarray):
    """Textbook Gaussian conditioning with the dense covariance."""
    S = prior.covariance()
    mu = prior.mean.reshape(-1)
    gram = C @ S @ C.T + np.diag(noise)
    gain = np.linalg.solve(gram, C @ S).T
    return mu + gain @ (c - C @ mu), S - gain @ C @ S


# ------------------------------------------------------------------ closed form
@pytest.mark.parametrize("tol", [0.0, 0.01])
def test_posterior_matches_the_closed_form(demos, tol):
    basis = MotionBasis.fit(demos, DT, prior="gaussian")
    prior = basis.gaussian
    assert prior is not None
    start, goal = demos[0, 0] + 0.02, demos[0, -1] - 0.01
    via = [(1.3, demos[1, 65] + 0.01, np.full(4, 0.05))]
    dist = basis.condition(start, goal, via=via, tol=tol)
    pattern = ConstraintPattern(via=((1.3, True),), tol=tol)
    C, noise = constraint_matrix(pattern, basis.n_steps, basis.n_dims, DT)
    mean, cov = closed_form(prior, C, dist.values, noise)
    scale = np.abs(prior.covariance()).max()
    np.testing.assert_allclose(dist.mean.reshape(-1), mean, atol=1e-9)
    np.testing.assert_allclose(dist.cov(), cov, atol=1e-9 * scale)
    np.testing.assert_allclose(dist.std.reshape(-1) ** 2, np.diag(cov), atol=1e-9 * scale)
    # can fail: the closed form without the residual kernel is a different posterior
    bare = GaussianPrior.from_arrays(
        prior.mean,
        prior.factor,
        PriorHyperparameters(short_ratio=0.0, weights=(1e-9,)),
        v_bar=prior.v_bar,
    )
    wrong, _ = closed_form(bare, C, dist.values, noise + 1e-12)
    assert np.abs(dist.mean.reshape(-1) - wrong).max() > 1e-4


def test_samples_follow_the_posterior(basis, demos):
    dist = basis.condition(demos[0, 0], demos[0, -1])
    samples = dist.sample(4000, np.random.default_rng(1))
    assert samples.shape == (4000, basis.n_steps, basis.n_dims)
    se = dist.std / np.sqrt(4000)  # standard error of the sample mean
    assert np.all(np.abs(samples.mean(axis=0) - dist.mean) <= 5 * se + 1e-12)
    np.testing.assert_allclose(samples.std(axis=0)[1:-1], dist.std[1:-1], rtol=0.1)
    # exactly conditioned endpoints hold in every sample (Matheron's rule)
    np.testing.assert_allclose(samples[:, 0], np.broadcast_to(demos[0, 0], (4000, 4)), atol=1e-9)
    # can fail: the prior samples (no conditioning) do not share that mean
    assert np.abs(samples.mean(axis=0) - basis.gaussian.mean).max() > 10 * se.max()


def test_calibrated_on_gaussian_data_of_known_covariance(rng):
    """Draws from a known prior, conditioned on their own endpoints: 95.4 % within 2 sigma."""
    n_steps, n_dims = 60, 2
    U = rng.normal(0.0, 0.01, (n_steps * n_dims, 3))
    mean = np.zeros((n_steps, n_dims))
    hyper = PriorHyperparameters.single(0.3, 0.5)
    prior = GaussianPrior.from_arrays(mean, U, hyper, v_bar=1e-4)
    basis = MotionBasis(
        mean, np.zeros((n_dims, 1, n_steps)), np.zeros((n_dims, 1)), DT, gaussian=prior
    )
    L = np.linalg.cholesky(prior.covariance() + 1e-12 * np.eye(n_steps * n_dims))
    draws = (L @ rng.standard_normal((n_steps * n_dims, 400))).T.reshape(400, n_steps, n_dims)
    inside, inside_narrow = [], []
    for y in draws:
        dist = basis.condition(y[0], y[-1])
        z = np.abs(y[1:-1] - dist.mean[1:-1]) / dist.std[1:-1]
        inside.append(np.mean(z <= 2.0))
        inside_narrow.append(np.mean(z <= 1.0))  # a too-narrow band, to show it can fail
    assert abs(np.mean(inside) - 0.9545) < 0.02
    assert abs(np.mean(inside_narrow) - 0.9545) > 0.2


# ------------------------------------------------------------------ exactness
def test_conditions_are_met_exactly_and_std_vanishes_there(basis, demos):
    start, goal = demos[3, 0] + 0.05, demos[3, -1] - 0.03
    sv, gv = np.full(4, 0.04), np.full(4, -0.02)
    via_t, via_p, via_v = 1.37, demos[2, 68] + 0.02, np.full(4, 0.1)  # between two samples
    dist = basis.condition(start, goal, sv, gv, via=[(via_t, via_p, via_v), (3.0, goal)])
    y, v = dist.mean, derivative(dist.mean, DT)
    i0, w = int(via_t // DT), via_t / DT - int(via_t // DT)
    errors = [
        np.abs(y[0] - start).max(),
        np.abs(y[-1] - goal).max(),
        np.abs(v[0] - sv).max(),
        np.abs(v[-1] - gv).max(),
        np.abs((1 - w) * y[i0] + w * y[i0 + 1] - via_p).max(),
        np.abs((1 - w) * v[i0] + w * v[i0 + 1] - via_v).max(),
        np.abs(y[150] - goal).max(),
    ]
    assert max(errors) <= 1e-9
    assert dist.std[[0, -1, 150]].max() < 1e-7 * dist.std.max()
    assert dist.std[[1, -2, 148]].min() > 1e-3 * dist.std.max()  # ~0 only where conditioned
    # can fail: a tolerance lets the mean miss the same conditions by much more than 1e-9
    loose = basis.condition(start, goal, sv, gv, via=[(via_t, via_p, via_v)], tol=1e-3)
    assert np.abs(loose.mean[0] - start).max() > 1e-6


def test_generate_is_the_posterior_mean_at_rest(basis, demos):
    start, goal = demos[0, 0], demos[0, -1] + 0.05
    y = basis.generate(start, goal)
    ref = basis.condition(start, goal, np.zeros(4), np.zeros(4)).mean
    np.testing.assert_allclose(y, ref, atol=1e-12)
    np.testing.assert_allclose(derivative(y, DT)[[0, -1]], 0.0, atol=1e-9)
    free = basis.condition(start, goal).mean  # None = free: the velocities differ
    assert np.abs(derivative(free, DT)[[0, -1]]).max() > 1e-4
    batch = basis.generate_batch(np.stack([start, start]), np.stack([goal, goal + 0.01]))
    np.testing.assert_allclose(batch[0], y, atol=1e-12)
    np.testing.assert_allclose(batch[1], basis.generate(start, goal + 0.01), atol=1e-12)


def test_replan_keeps_position_and_velocity_continuous(basis, demos):
    y = basis.generate(demos[0, 0], demos[0, -1])
    new_goal = demos[0, -1] + 0.1
    out = basis.replan(y, 1.0, new_goal)
    c = 50
    np.testing.assert_array_equal(out[: c + 1], y[: c + 1])
    np.testing.assert_allclose(derivative(out, DT)[c], derivative(y, DT)[c], atol=1e-9)
    np.testing.assert_allclose(out[-1], new_goal, atol=1e-9)


# ------------------------------------------------------------------ fit
def test_hyperparameters_are_chosen_recorded_and_overridable(demos):
    basis = MotionBasis.fit(demos, DT, prior="gaussian")
    assert basis.prior == "gaussian"
    assert basis.gaussian.hyper.criterion == "loo-weighted"
    assert basis.prior_selection is not None
    assert basis.prior_selection.scores.shape == (6, 5, 4, 4)
    best = MotionBasis.fit(demos, DT, prior="gaussian", criterion="loo-best")
    assert len(best.gaussian.hyper.lengths) == 1
    mine = PriorHyperparameters.single(0.25, 0.4)
    user = MotionBasis.fit(demos, DT, prior="gaussian", hyper=mine)
    assert user.gaussian.hyper == mine and user.prior_selection is None
    assert MotionBasis.fit(demos, DT).gaussian is None  # ridge stays the default


@pytest.mark.parametrize(("n_demos", "n_dims"), [(2, 2), (3, 3), (5, 4), (4, 6)])
def test_any_number_of_demonstrations_and_dimensions(rng, n_demos, n_dims):
    Y = reaching_demos(rng, n_demos=n_demos, n_steps=51, n_dims=n_dims)
    basis = MotionBasis.fit(Y, DT, prior="gaussian")
    crit = basis.gaussian.hyper.criterion
    assert crit == ("fixed" if n_demos == 2 else "loo-weighted")
    dist = basis.condition(Y[0, 0] + 0.01, Y[0, -1])
    assert dist.mean.shape == dist.std.shape == (51, n_dims)
    assert np.abs(dist.mean[0] - Y[0, 0] - 0.01).max() < 1e-9


# ------------------------------------------------------------------ conformal term
def test_conformal_term_is_the_similarity_of_the_mean_about_the_goal(rng):
    """With the conformal term dominant, a moved start gives the mean rotated and scaled
    about the goal: ``z(s) = g + (1 + delta / a) (m(s) - g)`` in complex numbers."""
    Y = reaching_demos(rng, n_demos=5, n_steps=81, n_dims=2)
    Y[:, -1] = Y[0, -1]  # one goal, as in LASA
    mine = PriorHyperparameters(weights=(1e-3,), scale_weight=1e6, rotation_weight=1e6)
    basis = MotionBasis.fit(Y, DT, prior="gaussian", hyper=mine)
    m = basis.gaussian.mean
    start = m[0] + np.array([0.02, -0.015])
    y = basis.condition(start, m[-1]).mean
    mz, g = m[:, 0] + 1j * m[:, 1], complex(*m[-1])
    z = g + (complex(*start) - g) / (mz[0] - g) * (mz - g)
    expected = np.column_stack([z.real, z.imag])
    np.testing.assert_allclose(y, expected, atol=1e-7)
    # can fail: without the conformal term, or with its scaling alone, the moved start is
    # carried differently
    for hyper in (
        PriorHyperparameters(weights=(1e-3,)),
        PriorHyperparameters(weights=(1e-3,), scale_weight=1e6),
    ):
        other = MotionBasis.fit(Y, DT, prior="gaussian", hyper=hyper).condition(start, m[-1])
        assert np.abs(other.mean - expected).max() > 1e-3


def test_conformal_factors_span_scaling_and_plane_rotations(rng):
    Y = reaching_demos(rng, n_demos=4, n_steps=41, n_dims=3)
    hyper = PriorHyperparameters(scale_weight=2.0, rotation_weight=0.5)
    prior = GaussianPrior.from_demonstrations(Y, hyper)
    assert prior.factor.shape == (41 * 3, 4 + 1 + 3)  # 4 centred demos, scaling, 3 planes
    phi = prior.mean - prior.mean[-1]
    rot = np.zeros((3, 3))
    rot[0, 2], rot[2, 0] = -1.0, 1.0  # the (x, z) plane
    Phi_s, Phi_r = prior.factor[:, 4:5], prior.factor[:, 5:]

    def outside(Phi, col):
        resid = col - Phi @ np.linalg.lstsq(Phi, col, rcond=None)[0]
        return np.linalg.norm(resid) / np.linalg.norm(col)

    assert outside(Phi_s, phi.reshape(-1)) < 1e-9
    assert outside(Phi_r, (phi @ rot.T).reshape(-1)) < 1e-9
    # each block scaled to w * n_steps * n_dims * v_bar, v_bar of the sample covariance
    X = (Y - Y.mean(axis=0)).reshape(4, -1)
    v_bar = np.sum(X**2) / (3 * X.shape[1])
    assert prior.v_bar == pytest.approx(v_bar, rel=1e-12)
    assert np.sum(Phi_s**2) == pytest.approx(2.0 * X.shape[1] * v_bar, rel=1e-12)
    assert np.sum(Phi_r**2) == pytest.approx(0.5 * X.shape[1] * v_bar, rel=1e-12)
    # can fail: the scaling is not a rotation, the mean itself is not about the goal
    assert outside(Phi_r, phi.reshape(-1)) > 0.1
    assert outside(np.hstack([Phi_s, Phi_r]), prior.mean.reshape(-1)) > 1e-3
    # off by default
    assert GaussianPrior.from_demonstrations(Y, PriorHyperparameters()).factor.shape[1] == 4


def test_conformal_weights_are_chosen_by_leave_one_out(rng):
    """Demonstrations that are similarities of one shape about the goal: large weights."""
    s = np.linspace(0.0, 1.0, 101)
    shape = np.column_stack([1 - s, np.sin(np.pi * s) * 0.3])  # ends at the origin
    Y = []
    for _ in range(7):
        a, r = rng.uniform(-0.4, 0.4), rng.uniform(0.7, 1.3)
        R = r * np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        Y.append(shape @ R.T)
    Y = np.stack(Y) + rng.normal(0.0, 1e-4, (7, 101, 2))
    basis = MotionBasis.fit(Y, DT, prior="gaussian")
    sel = basis.prior_selection
    assert sel is not None and sel.scores.shape == (6, 5, len(sel.scale), len(sel.rotation))
    hyper = basis.gaussian.hyper
    assert hyper.scale_weight > 1.0 and hyper.rotation_weight > 1.0
    assert hyper.as_dict()["scale_weight"] == hyper.scale_weight
    assert hyper.as_dict()["rotation_weight"] == hyper.rotation_weight
    # can fail: the scores without the term, or without its rotations, are worse
    assert sel.scores[:, :, 0, 0].min() > 2 * sel.scores.min()
    assert sel.scores[:, :, :, 0].min() > 2 * sel.scores.min()


# ------------------------------------------------------------------ errors
def test_errors_name_the_offending_condition(basis, demos):
    s, g = demos[0, 0], demos[0, -1]
    with pytest.raises(InvalidValueError, match=r"via\[1\]: conflicting exact position .* 1 s"):
        basis.condition(s, g, via=[(1.0, s), (1.0, g)])
    with pytest.raises(InvalidValueError, match="via\\[0\\]: repeated exact position"):
        basis.condition(s, g, via=[(0.0, s)])
    basis.condition(s, g, via=[(1.0, s), (1.0, g)], tol=0.01)  # fine with a tolerance
    with pytest.raises(TimeOutOfRangeError, match=r"via\[0\]: time 4.5 s is outside .*\[0, 4\]"):
        basis.condition(s, g, via=[(4.5, s)])
    with pytest.raises(TimeOutOfRangeError, match="outside"):
        basis.condition(s, g, via=[(-0.1, s)])
    with pytest.raises(InvalidValueError, match=r"via\[0\]: time is nan"):
        basis.condition(s, g, via=[(float("nan"), s)])
    with pytest.raises(InvalidValueError, match=r"via\[0\] position: contains NaN"):
        basis.condition(s, g, via=[(1.0, [0.0, np.nan, 0.0, 0.0])])
    with pytest.raises(InvalidValueError, match="goal: contains NaN"):
        basis.condition(s, [np.nan, 0, 0, 0])
    with pytest.raises(ShapeError, match=r"start: expected shape \(4,\), got \(3,\)"):
        basis.condition(s[:3], g)
    with pytest.raises(InvalidValueError, match="tol: expected a finite number >= 0"):
        basis.condition(s, g, tol=-1.0)
    with pytest.raises(InvalidValueError, match="lam: a gaussian basis"):
        basis.generate(s, g, lam=1e-2)
    with pytest.raises(InvalidValueError, match="fit it with prior='gaussian'"):
        MotionBasis.fit(demos, DT).condition(s, g)
    with pytest.raises(InvalidValueError, match="prior: expected 'ridge' or 'gaussian'"):
        MotionBasis.fit(demos, DT, prior="bayes")  # type: ignore[arg-type]
    # the start velocity is a combination of the positions at samples 0, 1, 2: dependent
    with pytest.raises(SingularBoundaryError, match="degenerate"):
        basis.condition(s, g, np.zeros(4), via=[(DT, s), (2 * DT, s)])
    basis.condition(s, g, np.zeros(4), via=[(DT, s), (3 * DT, s)])  # independent: fine
    assert issubclass(SingularBoundaryError, PcaimitError)
    with pytest.raises(InvalidValueError, match="scale_weight: expected a number >= 0, got -1"):
        PriorHyperparameters(scale_weight=-1.0)
    with pytest.raises(InvalidValueError, match="rotation_weight: expected a number >= 0, got nan"):
        PriorHyperparameters(rotation_weight=float("nan"))
