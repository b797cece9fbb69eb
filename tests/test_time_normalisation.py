"""Eq. 3.1 time normalisation, the smoothing spline and the one derivative helper."""

from __future__ import annotations

import numpy as np
import pytest

from pcaimit import MotionBasis, ShapeError, TooFewDemonstrationsError
from pcaimit.derivative import derivative, end_velocity, start_velocity, velocity_at
from pcaimit.time_normalisation import normalise_time, resample, smooth


def shape_at(s: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(np.pi * s) + s, s**2 - 0.5 * s], axis=1)


def test_eq_3_1_maps_time_stretched_copies_onto_one_curve():
    # the same motion performed in 1.5 s, 2.0 s and 2.5 s at 50 Hz
    demos = [shape_at(np.linspace(0, 1, round(T / 0.02) + 1)) for T in (1.5, 2.0, 2.5)]
    out = normalise_time(demos, 0.02, n_steps=101)
    assert out.Y.shape == (3, 101, 2)
    assert out.mean_duration == pytest.approx(2.0)
    assert out.dt == pytest.approx(2.0 / 100)
    np.testing.assert_allclose(out.durations, [1.5, 2.0, 2.5])
    np.testing.assert_allclose(out.Y[0], out.Y[2], atol=1e-5)
    np.testing.assert_allclose(out.Y[1], shape_at(np.linspace(0, 1, 101)), atol=1e-6)
    # endpoints are kept exactly
    for y, d in zip(out.Y, demos, strict=True):
        np.testing.assert_array_equal(y[[0, -1]], d[[0, -1]])


def test_normalise_time_to_the_case_study_grid():
    demos = [shape_at(np.linspace(0, 1, n)) for n in (96, 101, 106)]  # 1.9-2.1 s at 50 Hz
    out = normalise_time(demos, 0.02, n_steps=201, duration=4.0)
    assert out.Y.shape == (3, 201, 2)
    assert out.dt == pytest.approx(0.02)
    np.testing.assert_allclose(out.t[-1], 4.0)


def test_fit_accepts_demonstrations_of_different_lengths(rng):
    demos = []
    for n in (90, 100, 110, 95, 105):
        s = np.linspace(0, 1, n)
        demos.append(shape_at(s) + rng.normal(0, 0.05, 2) * np.sin(np.pi * s)[:, None])
    basis = MotionBasis.fit(demos, dt=0.02, n_components=3, n_steps=201, duration=4.0)
    assert basis.n_steps == 201 and basis.dt == pytest.approx(0.02)
    y = basis.generate([0, 0], [1, 0.5])
    np.testing.assert_allclose(y[[0, -1]], [[0, 0], [1, 0.5]], atol=1e-12)
    with pytest.raises(ShapeError, match=r"trajectories\[1\]: has 3 dimensions"):
        MotionBasis.fit([np.zeros((10, 2)), np.zeros((10, 3))], dt=0.02)
    with pytest.raises(TooFewDemonstrationsError):
        normalise_time([], 0.02)


def test_resample_is_exact_for_cubics_and_keeps_endpoints():
    s_in = np.linspace(0, 1, 37)
    y = np.stack([s_in**3 - s_in, 2 * s_in**2], axis=1)
    s_out = np.linspace(0, 1, 200)
    np.testing.assert_allclose(
        resample(y, 200), np.stack([s_out**3 - s_out, 2 * s_out**2], axis=1), atol=1e-12
    )


def test_resample_onto_its_own_grid_is_the_splines_value_bit_for_bit(rng):
    """The shortcut for ``n_steps == len(y)`` returns what the spline gives at its own
    samples (the end samples kept, as for any grid), bit for bit, and a copy."""
    from scipy.interpolate import CubicSpline

    for n in (3, 4, 50, 201, 1000):
        y = rng.normal(size=(n, 3)) * rng.uniform(0.01, 100.0)
        s = np.linspace(0.0, 1.0, n)
        spline = CubicSpline(s, y, axis=0, bc_type="not-a-knot")(s)
        spline[[0, -1]] = y[[0, -1]]
        out = resample(y, n)
        np.testing.assert_array_equal(out, spline)
        assert out is not y and not np.shares_memory(out, y)


def test_smoothing_spline_removes_marker_noise(rng):
    t = np.arange(200) * 0.01
    truth = np.stack([np.sin(2 * t), 0.3 * t**2], axis=1)
    noisy = truth + rng.normal(0, 0.002, truth.shape)
    smoothed = smooth(noisy, 0.01)
    raw_err = np.sqrt(np.mean((noisy - truth) ** 2))
    smooth_err = np.sqrt(np.mean((smoothed - truth) ** 2))
    assert smooth_err < 0.5 * raw_err
    basis_raw = MotionBasis.fit([noisy, noisy * 1.1, noisy * 0.9], dt=0.01, n_components=2)
    basis_s = MotionBasis.fit(
        [noisy, noisy * 1.1, noisy * 0.9], dt=0.01, n_components=2, smoothing="gcv"
    )
    v_true = derivative(truth, 0.01)
    assert (
        np.abs(derivative(basis_s.mean, basis_s.dt) - v_true).max()
        < np.abs(derivative(basis_raw.mean, basis_raw.dt) - v_true).max()
    )


def test_derivative_helper_is_exact_for_quadratics_and_consistent():
    t = np.arange(11) * 0.1
    y = np.stack([3 * t**2 - t, -(t**2) + 2], axis=1)
    v = derivative(y, 0.1)
    np.testing.assert_allclose(v, np.stack([6 * t - 1, -2 * t], axis=1), atol=1e-12)
    np.testing.assert_allclose(start_velocity(y, 0.1), v[0], atol=1e-13)
    np.testing.assert_allclose(end_velocity(y, 0.1), v[-1], atol=1e-13)
    for i in range(11):
        np.testing.assert_allclose(velocity_at(y, i, 0.1), v[i], atol=1e-13)
