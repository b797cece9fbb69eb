"""Degenerate and malformed input gets a PcaimitError that says what and where."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import reaching_demos

import pcaimit
from pcaimit import (
    DegenerateDataError,
    InvalidValueError,
    MotionBasis,
    PcaimitError,
    ShapeError,
    TimeOutOfRangeError,
    TooFewDemonstrationsError,
)

DT = 0.02


@pytest.fixture
def basis(demos):
    return MotionBasis.fit(demos, dt=DT)


def test_public_names_resolve_and_all_is_sorted():
    assert pcaimit.__all__ == sorted(pcaimit.__all__)
    for name in pcaimit.__all__:
        assert getattr(pcaimit, name) is not None
    for name in pcaimit.errors.__all__:
        cls = getattr(pcaimit.errors, name)
        assert issubclass(cls, Warning) or issubclass(cls, PcaimitError)


def test_fewer_demonstrations_than_components(rng):
    Y = reaching_demos(rng, n_demos=2)
    with pytest.raises(TooFewDemonstrationsError, match=r"2 demonstrations cannot give 3"):
        MotionBasis.fit(Y, dt=DT, n_components=3)
    with pytest.raises(TooFewDemonstrationsError, match="at least 2 demonstrations"):
        MotionBasis.fit(Y[:1], dt=DT, n_components=1)


def test_constant_dimension_is_named(rng):
    Y = reaching_demos(rng, n_demos=5)
    Y[:, :, 2] = 0.7
    with pytest.raises(DegenerateDataError, match="dimension 2 is the same in every"):
        MotionBasis.fit(Y, dt=DT)


def test_nan_and_inf_are_located(rng):
    Y = reaching_demos(rng, n_demos=5)
    Y[3, 17, 1] = np.nan
    with pytest.raises(
        InvalidValueError, match=r"Y: 1 non-finite value\(s\), first at index \(3, 17, 1\)"
    ):
        MotionBasis.fit(Y, dt=DT)
    Y[3, 17, 1] = np.inf
    with pytest.raises(ValueError):  # also the builtin
        MotionBasis.fit(Y, dt=DT)


@pytest.mark.parametrize("size", [1, 3, 4, 16, 17])  # value by value up to 16, then numpy
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_value_is_found_at_every_place(size, bad):
    from pcaimit.validation import check_array

    for dtype in (np.float64, np.float32):
        ok = np.arange(size, dtype=dtype)
        assert check_array(ok, "x", (size,)) is not None
        for i in range(size):
            x = ok.copy()
            x[i] = bad
            with pytest.raises(
                InvalidValueError, match=rf"x: 1 non-finite value\(s\), first at index \({i},\)"
            ):
                check_array(x, "x", (size,))


def test_wrong_shapes(rng, basis):
    with pytest.raises(ShapeError, match=r"expected shape \(n_demos, n_steps, n_dims\)"):
        MotionBasis.fit(np.zeros((5, 20)), dt=DT)
    with pytest.raises(ShapeError, match=r"goal: expected shape \(4,\), got \(3,\)"):
        basis.generate(np.zeros(4), np.zeros(3))
    with pytest.raises(ShapeError, match=r"starts: .*axis 1 \(n_dims\) has size 2, expected 4"):
        basis.generate_batch(np.zeros((3, 2)), np.zeros((3, 4)))
    with pytest.raises(ShapeError, match=r"y: expected shape \(201, 4\)"):
        basis.replan(np.zeros((200, 4)), 1.0, np.zeros(4))
    with pytest.raises(ShapeError, match="at least 4 time steps"):
        MotionBasis.fit(rng.normal(size=(5, 3, 2)), dt=DT, n_components=2)


def test_bad_lam_and_options(basis):
    with pytest.raises(
        InvalidValueError, match=r"lam: expected a finite number >= 0 or 'auto', got -0.1"
    ):
        basis.generate(np.zeros(4), np.ones(4), lam=-0.1)
    with pytest.raises(InvalidValueError, match="lam: expected"):
        basis.generate(np.zeros(4), np.ones(4), lam=float("nan"))
    with pytest.raises(InvalidValueError, match="lam: expected a number >= 0 or 'auto', got 'big'"):
        basis.generate(np.zeros(4), np.ones(4), lam="big")
    with pytest.raises(
        InvalidValueError, match="correction: expected one of hermite, linear, none"
    ):
        basis.generate(np.zeros(4), np.ones(4), correction="cubic")
    with pytest.raises(TypeError):  # lam and correction are keyword-only
        basis.generate(np.zeros(4), np.ones(4), None, None, 1e-2)  # type: ignore[misc]
    with pytest.raises(InvalidValueError, match="start_vel: contains NaN"):
        basis.generate(np.zeros(4), np.ones(4), start_vel=[0, np.nan, 0, 0])
    with pytest.raises(InvalidValueError, match=r"n_components: expected 0..3"):
        basis.generate(np.zeros(4), np.ones(4), n_components=4)


@pytest.mark.parametrize("t_c", [0.0, -1.0, 3.98, 4.0, 10.0, float("nan")])
def test_t_c_outside_the_motion(basis, t_c):
    y = basis.generate(np.zeros(4), np.ones(4))
    with pytest.raises(
        TimeOutOfRangeError,
        match=r"t_c: .* outside the motion's re-planning range \[0.02, 3.94\] s",
    ):
        basis.replan(y, t_c, np.ones(4))


def test_auto_lam_needs_training_data(basis):
    bare = MotionBasis(basis.mean, basis.components, basis.explained_variance_ratio, DT)
    with pytest.raises(TooFewDemonstrationsError, match="lam='auto' needs the demonstrations"):
        bare.generate(np.zeros(4), np.ones(4), lam="auto")


def test_never_a_raw_linalg_error(rng):
    Y = reaching_demos(rng, n_demos=3)
    basis = MotionBasis.fit(Y, dt=DT, n_components=3)
    with pytest.raises(PcaimitError):
        basis.generate(np.zeros(4), np.ones(4), lam=0)
    try:
        basis.generate(np.zeros(4), np.ones(4), lam=0)
    except np.linalg.LinAlgError:  # pragma: no cover - the failure this test guards against
        pytest.fail("raw LinAlgError escaped")
    except PcaimitError:
        pass


def test_nan_around_t_c_is_named(basis):
    y = basis.generate(np.zeros(4), np.ones(4))
    y[51, 2] = np.nan  # the sample after t_c = 1.0 s enters the velocity at t_c
    with pytest.raises(InvalidValueError, match=r"y'\(t_c\): contains NaN or inf"):
        basis.replan(y, 1.0, np.ones(4))
    y[51, 2] = 0.0
    y[50, 0] = np.inf
    with pytest.raises(InvalidValueError, match=r"y\(t_c\): contains NaN or inf"):
        basis.replan(y, 1.0, np.ones(4))
