"""The gaussian basis's fast paths give the general posterior; the std where it is ~0.

- ``condition`` with end conditions only (one mat-vec with the offset folded into the gain)
  against the general path, which builds the value vector and adds the offset;
- ``generate_batch`` at rest (the velocity columns left out) and with velocities, in
  blocks of :data:`~pcaimit.reconstruction.gaussian_conditioning.BATCH_BLOCK` targets,
  against one ``generate`` per target;
- the posterior std at exactly conditioned samples (Joseph form) against the dense
  closed form.

Each check is paired with an input that must make it fail.
"""

from __future__ import annotations

import numpy as np
import pytest

from pcaimit.errors import InvalidValueError, ShapeError
from pcaimit.reconstruction import MotionBasis
from pcaimit.reconstruction.gaussian_conditioning import BATCH_BLOCK
from pcaimit.reconstruction.trajectory_distribution import ConstraintPattern, constraint_matrix

DT = 0.02


@pytest.fixture
def basis(demos: np.ndarray) -> MotionBasis:
    return MotionBasis.fit(demos, DT, prior="gaussian")


@pytest.mark.parametrize(
    "given",
    [(True, True, False, False), (True, False, False, False), (True, True, True, True)],
)
def test_end_conditions_fast_path_equals_the_general_path(basis, demos, given):
    values = [demos[0, 0] + 0.01, demos[0, -1] - 0.02, np.full(4, 0.03), np.full(4, -0.01)]
    args = [v if g else None for v, g in zip(values, given, strict=True)]
    fast = basis.condition(*args)
    general = basis.condition(*args, via=[])  # a list: the general path
    scale = np.abs(general.mean).max()
    np.testing.assert_allclose(fast.mean, general.mean, rtol=0, atol=1e-14 * scale)
    np.testing.assert_array_equal(fast.values, general.values)
    assert fast.gains is general.gains  # one cached gain per pattern
    # lists work like arrays
    listed = basis.condition(*[None if a is None else list(a) for a in args])
    np.testing.assert_array_equal(listed.mean, fast.mean)
    # can fail: another value moves the mean
    moved = basis.condition(args[0] + 0.01, *args[1:])
    assert np.abs(moved.mean - fast.mean).max() > 1e-3


def test_end_conditions_fast_path_raises_the_general_errors(basis, demos):
    start, goal = demos[0, 0], demos[0, -1]
    with pytest.raises(InvalidValueError, match="start"):
        basis.condition(np.full(4, np.nan), goal)
    with pytest.raises(InvalidValueError, match="goal_vel"):
        basis.condition(start, goal, goal_vel=[0.0, np.inf, 0.0, 0.0])
    with pytest.raises(ShapeError, match="goal"):
        basis.condition(start, goal[:3])
    with pytest.raises(ShapeError, match="start"):
        basis.condition(start[None], goal)
    with pytest.raises(ShapeError, match="start"):
        basis.condition("abcd", goal)


@pytest.mark.parametrize("with_vel", [False, True])
def test_generate_batch_in_blocks_equals_generate(basis, demos, rng, with_vel):
    n = BATCH_BLOCK + 37  # two blocks, the second partial
    starts = demos[0, 0] + rng.normal(0, 0.01, (n, 4))
    goals = demos[0, -1] + rng.normal(0, 0.05, (n, 4))
    svs = rng.normal(0, 0.05, (n, 4)) if with_vel else None
    gvs = rng.normal(0, 0.05, (n, 4)) if with_vel else None
    out = np.full((n, basis.n_steps, 4), np.nan)
    batch = basis.generate_batch(starts, goals, svs, gvs, out=out)
    assert batch is out
    fresh = basis.generate_batch(starts, goals, svs, gvs)
    np.testing.assert_array_equal(fresh, out)
    for i in (0, BATCH_BLOCK - 1, BATCH_BLOCK, n - 1):
        sv = None if svs is None else svs[i]
        gv = None if gvs is None else gvs[i]
        np.testing.assert_allclose(out[i], basis.generate(starts[i], goals[i], sv, gv), atol=1e-12)
    # can fail: at rest and with velocities are different motions
    if with_vel:
        rest = basis.generate_batch(starts, goals)
        assert np.abs(rest - out).max() > 1e-4


def test_std_is_zero_at_exact_samples_and_matches_the_dense_form(basis, demos):
    start, goal = demos[1, 0], demos[1, -1]
    via = [(1.0, demos[2, 50], np.full(4, 0.02)), (3.0, demos[2, 150])]  # on samples 50, 150
    dist = basis.condition(start, goal, np.zeros(4), np.zeros(4), via=via)
    prior = basis.gaussian
    assert prior is not None
    S = prior.covariance()
    pattern = ConstraintPattern(start_vel=True, goal_vel=True, via=((1.0, True), (3.0, False)))
    C, _ = constraint_matrix(pattern, basis.n_steps, basis.n_dims, DT)
    gain = np.linalg.solve(C @ S @ C.T, C @ S).T
    A = np.eye(S.shape[0]) - gain @ C
    dense_var = np.einsum("ij,jk,ik->i", A, S, A).reshape(basis.n_steps, 4)  # Joseph form
    std = dist.std
    top = std.max()
    # exact samples: zero to rounding of the mean (1e-9 of the spread would be a failure)
    assert std[[0, 50, 150, -1]].max() <= 1e-10 * top
    np.testing.assert_allclose(std**2, dense_var, rtol=0, atol=1e-9 * top**2)
    # can fail: with a tolerance the conditioned samples keep a std
    loose = basis.condition(start, goal, np.zeros(4), np.zeros(4), via=via, tol=1e-4)
    assert loose.std[[0, 50, 150, -1]].min() > 1e-6


@pytest.mark.parametrize("n_dims", [2, 3])
def test_no_condition_is_the_prior_and_one_end_is_exact(rng, n_dims):
    Y = np.cumsum(rng.normal(0.0, 0.01, (5, 101, n_dims)), axis=1)
    basis = MotionBasis.fit(Y, DT, prior="gaussian")
    prior = basis.gaussian
    assert prior is not None
    free = basis.condition()
    assert free.values.shape == (0,)
    np.testing.assert_array_equal(free.mean, prior.mean)
    var = np.diag(prior.covariance()).reshape(101, n_dims)
    np.testing.assert_allclose(free.std**2, var, rtol=1e-12, atol=0)
    start = Y[0, 0] + 0.01
    one = basis.condition(start)
    np.testing.assert_allclose(one.mean[0], start, atol=1e-12)
    np.testing.assert_allclose(one.mean, basis.condition(start, via=[]).mean, atol=1e-15)
    # can fail: conditioning the start moves the mean away from the prior's
    assert np.abs(one.mean - prior.mean).max() > 1e-3
