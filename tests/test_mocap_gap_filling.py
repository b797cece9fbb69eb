"""Gap filling (Section 3.1, step 1): a smooth curve is recovered, long gaps raise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pcaimit.errors import InvalidValueError, MarkerGapError
from pcaimit.mocap import Gap, MarkerSet, fill_gaps, find_gaps

RATE = 100.0


def _curve(n_frames: int = 200) -> MarkerSet:
    """Two markers on smooth curves (a reach-like sweep and a slow circle), in [m]."""
    t = np.arange(n_frames) / RATE
    a = np.stack([0.3 * np.sin(1.3 * t), 0.2 * np.cos(0.9 * t), 0.1 * t**2], axis=1)
    b = np.stack([0.1 * np.cos(2.0 * t), 0.1 * np.sin(2.0 * t), 0.05 * np.ones_like(t)], axis=1)
    return MarkerSet(("A", "B"), np.stack([a, b], axis=1), RATE, Path("curve.c3d"))


def _with_gap(m: MarkerSet, marker: int, start: int, stop: int) -> MarkerSet:
    p = m.positions.copy()
    p[start:stop, marker] = np.nan
    return m.with_positions(p)


def test_find_gaps():
    m = _with_gap(_with_gap(_curve(), 0, 50, 58), 1, 0, 3)
    assert find_gaps(m) == (Gap("A", 50, 58, 200), Gap("B", 0, 3, 200))
    assert find_gaps(m, ["A"])[0].length == 8
    assert find_gaps(m)[1].at_start and not find_gaps(m)[1].at_end


def test_spline_recovers_a_smooth_curve():
    truth = _curve()
    filled = fill_gaps(_with_gap(truth, 0, 50, 60), max_gap=10)
    error = np.abs(filled.positions - truth.positions).max()
    assert error < 1e-6  # 10 frames (0.1 s) of a smooth curve: well below 1 micrometre
    # the tolerance is meaningful: a straight line across the gap misses by far more
    gap = slice(49, 61)
    line = np.linspace(truth.positions[49, 0], truth.positions[60, 0], 12)
    assert np.abs(line - truth.positions[gap, 0]).max() > 100 * 1e-6


def test_seen_samples_are_unchanged():
    noisy = _curve().with_positions(
        _curve().positions + np.random.default_rng(0).normal(0, 5e-4, (200, 2, 3))
    )
    gapped = _with_gap(noisy, 1, 100, 105)
    filled = fill_gaps(gapped)
    seen = gapped.visible
    np.testing.assert_array_equal(filled.positions[seen], gapped.positions[seen])


def test_gap_of_max_gap_is_filled_and_one_more_raises():
    truth = _curve()
    assert not np.isnan(fill_gaps(_with_gap(truth, 0, 80, 87), max_gap=7).positions).any()
    with pytest.raises(MarkerGapError) as info:
        fill_gaps(_with_gap(truth, 0, 80, 88), max_gap=7)
    assert str(info.value) == (
        "curve.c3d: marker 'A' has a 8-frame gap at frames 80-87 (t = 0.80-0.87 s), "
        "longer than max_gap = 7 frames"
    )


def test_names_restricts_filling():
    m = _with_gap(_with_gap(_curve(), 0, 10, 40), 1, 50, 53)
    filled = fill_gaps(m, max_gap=5, names=["B"])  # A's 30-frame gap is not our business
    assert not np.isnan(filled.marker("B")).any()
    assert np.isnan(filled.marker("A")[10:40]).all()


def test_edge_gaps_hold():
    truth = _curve()
    m = _with_gap(_with_gap(truth, 0, 0, 4), 1, 196, 200)
    filled = fill_gaps(m, max_gap=5, edges="hold")
    np.testing.assert_array_equal(filled.marker("A")[:4], np.repeat(truth.positions[4:5, 0], 4, 0))
    np.testing.assert_array_equal(
        filled.marker("B")[196:], np.repeat(truth.positions[195:196, 1], 4, 0)
    )


def test_edge_gaps_trim():
    truth = _curve()
    m = _with_gap(_with_gap(truth, 0, 0, 4), 1, 197, 200)
    filled = fill_gaps(m, max_gap=5, edges="trim")
    assert filled.n_frames == 200 - 4 - 3
    np.testing.assert_array_equal(filled.positions, truth.positions[4:197])


def test_edge_gaps_raise():
    m = _with_gap(_curve(), 1, 197, 200)
    with pytest.raises(
        MarkerGapError, match="'B' is missing at the end of the recording, frames 197-199"
    ):
        fill_gaps(m, edges="raise")


def test_long_edge_gap_raises_whatever_the_policy():
    m = _with_gap(_curve(), 0, 0, 12)
    for edges in ("hold", "trim"):
        with pytest.raises(MarkerGapError, match="12-frame edge gap at frames 0-11"):
            fill_gaps(m, max_gap=10, edges=edges)


def test_marker_never_seen():
    m = _with_gap(_curve(), 1, 0, 200)
    with pytest.raises(MarkerGapError, match="'B' is never seen in the 200 frames"):
        fill_gaps(m, max_gap=500)


@pytest.mark.parametrize("bad", [-1, 2.5, True, "3"])
def test_bad_max_gap(bad):
    with pytest.raises(InvalidValueError, match="max_gap"):
        fill_gaps(_curve(), max_gap=bad)


def test_bad_edge_policy():
    with pytest.raises(InvalidValueError, match="edges"):
        fill_gaps(_curve(), edges="extrapolate")  # type: ignore[arg-type]


@settings(max_examples=40, deadline=None)
@given(
    gaps=st.lists(
        st.tuples(st.integers(0, 1), st.integers(5, 185), st.integers(1, 10)),
        min_size=1,
        max_size=4,
    )
)
def test_property_interior_gaps_recovered(gaps):
    truth = _curve()
    m = truth
    for marker, start, length in gaps:
        m = _with_gap(m, marker, start, start + length)
    longest = max(g.length for g in find_gaps(m))
    if longest > 10:  # overlapping gaps merged into a longer one
        with pytest.raises(MarkerGapError):
            fill_gaps(m, max_gap=10)
        return
    filled = fill_gaps(m, max_gap=10)
    assert not np.isnan(filled.positions).any()
    np.testing.assert_allclose(filled.positions, truth.positions, atol=2e-5)


def test_trim_with_nothing_left_raises():
    m = _with_gap(_with_gap(_curve(20), 0, 0, 10), 1, 10, 20)
    with pytest.raises(MarkerGapError, match="nothing is left after trimming"):
        fill_gaps(m, max_gap=10, edges="trim")
