"""Human-likeness measures on closed-form speed profiles, and each one failing on a bad one."""

from __future__ import annotations

import numpy as np
import pytest

from pcaimit.errors import ShapeError
from pcaimit.human_likeness import (
    human_likeness,
    log_dimensionless_jerk,
    peak_mean_speed,
    rms_to_nearest,
    sparc,
    speed_peaks,
    summarise,
    wrist_speed,
)

DT = 0.02
N = 201


def minimum_jerk(length: float = 0.3, n: int = N) -> np.ndarray:
    """Straight minimum-jerk reach of ``length`` m along (3, 4, 0)/5 with q_E fixed."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    p = np.zeros((n, 4))
    p[:, :3] = length * mj * np.array([0.6, 0.8, 0.0])
    p[:, 3] = -0.4
    return p


def oscillating(amplitude: float = 0.003, hz: float = 2.0) -> np.ndarray:
    """The minimum-jerk reach with an oscillation along the path (like the jerky offspring)."""
    p = minimum_jerk()
    t = np.arange(N) * DT
    wobble = amplitude * np.sin(2 * np.pi * hz * t) * np.sin(np.pi * t / t[-1])
    p[:, :3] += wobble[:, None] * np.array([0.6, 0.8, 0.0])
    return p


def test_wrist_speed_of_minimum_jerk_matches_its_formula() -> None:
    s = np.linspace(0.0, 1.0, N)
    T = (N - 1) * DT
    exact = 0.3 / T * 30 * s**2 * (1 - s) ** 2
    np.testing.assert_allclose(wrist_speed(minimum_jerk(), DT), exact, atol=2e-4)
    assert wrist_speed(np.stack([minimum_jerk()] * 3), DT).shape == (3, N)


def test_minimum_jerk_closed_forms() -> None:
    p = minimum_jerk()
    v = wrist_speed(p, DT)
    assert peak_mean_speed(v) == pytest.approx(30 / 16, rel=1e-3)  # 1.875
    assert speed_peaks(v) == 1
    assert sparc(v, DT) == pytest.approx(-1.41, abs=0.03)
    # int (L/T^3 (60 - 360 s + 360 s^2))^2 dt = 720 L^2 / T^5
    assert log_dimensionless_jerk(p, DT) == pytest.approx(np.log(720.0), abs=0.1)


def test_log_jerk_is_dimensionless() -> None:
    """Same shape, other length and duration: same value."""
    p = minimum_jerk(0.3)
    q = minimum_jerk(0.05)
    assert log_dimensionless_jerk(q, 0.5 * DT) == pytest.approx(log_dimensionless_jerk(p, DT))


def test_each_measure_fails_on_an_oscillating_profile() -> None:
    smooth, bad = minimum_jerk(), oscillating()
    vs, vb = wrist_speed(smooth, DT), wrist_speed(bad, DT)
    assert sparc(vb, DT) < sparc(vs, DT) - 0.3
    assert speed_peaks(vb) > 3
    assert peak_mean_speed(vb) > 1.1 * peak_mean_speed(vs)
    assert log_dimensionless_jerk(bad, DT) > log_dimensionless_jerk(smooth, DT) + 3.0


def test_peaks_and_jerk_fail_on_noise() -> None:
    """Sensor-like white noise; SPARC's adaptive cut-off is built to ignore it."""
    rng = np.random.default_rng(0)
    p = minimum_jerk()
    p[:, :3] += rng.normal(0, 5e-4, (N, 3))
    v = wrist_speed(p, DT)
    assert speed_peaks(v) > 5
    assert log_dimensionless_jerk(p, DT) > log_dimensionless_jerk(minimum_jerk(), DT) + 5.0


def test_two_bells_have_two_peaks_and_a_worse_sparc() -> None:
    half = minimum_jerk(0.15, N // 2 + 1)
    p = np.concatenate([half, half[1:] + half[-1] * np.array([1, 1, 1, 0])])
    v = wrist_speed(p, DT)
    assert speed_peaks(v) == 2
    assert sparc(v, DT) < sparc(wrist_speed(minimum_jerk(), DT), DT) - 0.3


def test_rms_to_nearest_picks_the_closest_demo_after_time_normalisation() -> None:
    p = minimum_jerk()
    demos = np.stack([p + np.array([0.05, 0, 0, 0]), p + np.array([0.0, 0.02, 0, 0])])
    assert rms_to_nearest(p, demos) == pytest.approx(0.02)
    # a half-rate copy of the same motion is at distance 0 once time-normalised
    assert rms_to_nearest(p[::2], p[None]) == pytest.approx(0.0, abs=1e-4)
    assert rms_to_nearest(oscillating(), p[None]) > 1e-3


def test_summary_is_the_median_and_names_the_logged_metrics() -> None:
    P = np.stack([minimum_jerk(), oscillating(), oscillating(0.006)])
    m = human_likeness(P, DT, demonstrations=minimum_jerk()[None])
    s = summarise(m)
    assert s.n == 3
    assert s.sparc_median == pytest.approx(np.median(m.sparc))
    assert s.speed_peaks_median == np.median(m.speed_peaks)
    assert s.rms_to_demo_median == pytest.approx(np.median(m.rms_to_demo))
    assert {
        "sparc_median",
        "log_jerk_median",
        "speed_peaks_median",
        "peak_mean_speed_median",
    } <= set(s.to_dict())
    assert np.isnan(human_likeness(P, DT).summary().rms_to_demo_median)


def test_wrong_shape_is_named() -> None:
    with pytest.raises(ShapeError, match=r"p: expected"):
        wrist_speed(np.zeros((10,)), DT)


def test_generation_summary_measures_only_that_generations_offspring() -> None:
    from pcaimit.evolution import Population, Primitive
    from pcaimit.human_likeness import generation_summary

    def prim(p: np.ndarray, generation: int) -> Primitive:
        return Primitive(p, np.zeros((N, 7)), 1.0, "offspring", generation, "cs")

    pop = Population((), (prim(minimum_jerk(), 1), prim(oscillating(), 2), None), 2)
    assert generation_summary(pop, 1, DT).speed_peaks_median == 1
    assert generation_summary(pop, 2, DT).speed_peaks_median > 3
    assert generation_summary(pop, 3, DT).n == 0


def test_figure_has_torque_and_four_measures() -> None:
    from pcaimit.human_likeness_figure import human_likeness_figure

    s = human_likeness(np.stack([minimum_jerk(), oscillating()]), DT).summary()
    fig = human_likeness_figure(
        {"table": [3.0, 2.0, 1.0]},
        {"table": [s, s]},
        demonstrations={"table": s},
        online={"table": s},
    )
    assert len(fig.axes) == 5


def test_speed_peaks_follows_find_peaks_rule_on_random_and_plateau_signals() -> None:
    """The numpy count agrees with :func:`scipy.signal.find_peaks` (height) on noisy,
    quantised (plateaus, flat ends) and constant signals; it fails if plateaus counted per
    sample or an end maximum counted."""
    from scipy.signal import find_peaks

    rng = np.random.default_rng(7)
    signals = [rng.random(n) for n in (1, 2, 3, 5, 50, 201)]
    signals += [np.round(rng.random(201) * 4) / 4 for _ in range(20)]  # many plateaus
    signals += [np.r_[1.0, 1.0, 0.5, 0.8, 0.8, 0.8, 0.2, 1.0], np.zeros(9), np.ones(9)]
    signals += [np.r_[0.0, 0.05, 0.0, 1.0, 0.0], np.r_[0.0, 2.0, 2.0, 2.0, 0.0]]
    for v in signals:
        top = v.max()
        expected = 0 if not top > 0 else find_peaks(v / top, height=0.1)[0].size
        assert speed_peaks(v) == expected, v
    assert speed_peaks(np.r_[0.0, 1.0, 1.0, 0.0]) == 1
    assert speed_peaks(np.r_[1.0, 1.0, 0.0, 0.5, 0.0]) == 1  # the flat start is no peak
