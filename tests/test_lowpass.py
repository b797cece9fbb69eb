"""The low-pass smoother of principal components (issue 15) and its use in Eq. 3.2."""

from __future__ import annotations

import numpy as np
import pytest

from pcaimit.errors import InvalidValueError
from pcaimit.reconstruction.lowpass import lowpass_operator

DT = 0.02
N = 201


def gain(S: np.ndarray, hz: float) -> float:
    """Amplitude ratio of a sine through ``S``, measured in the middle of the grid."""
    t = np.arange(N) * DT
    y = np.sin(2 * np.pi * hz * t)
    mid = slice(60, 141)
    return float(np.std((S @ y)[mid]) / np.std(y[mid]))


def test_half_gain_at_the_cutoff_and_monotone():
    S = lowpass_operator(N, DT, 1.0)
    assert gain(S, 1.0) == pytest.approx(0.5, abs=0.03)
    gains = [gain(S, f) for f in (0.25, 0.5, 1.0, 2.0, 4.0)]
    assert gains == sorted(gains, reverse=True)
    assert gains[0] > 0.98 and gains[-1] < 0.02


def test_polynomials_up_to_degree_2_pass_unchanged():
    S = lowpass_operator(N, DT, 0.5)
    s = np.linspace(0, 1, N)
    for y in (np.ones(N), s, 3 * s**2 - s):
        np.testing.assert_allclose(S @ y, y, atol=1e-9)
    # a cubic does not: the check can fail
    assert np.abs(S @ s**3 - s**3).max() > 1e-4
    np.testing.assert_allclose(S, S.T)


def test_invalid_cutoff_is_named():
    with pytest.raises(InvalidValueError, match="lowpass_operator: expected"):
        lowpass_operator(N, DT, 30.0)  # above Nyquist (25 Hz)


def test_cluster_export_low_passes_the_members_deviations_not_the_mean():
    from pcaimit.database.clusters import build_clusters
    from pcaimit.workspace import Workspace

    rng = np.random.default_rng(0)
    s = np.linspace(0, 1, N)[:, None]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    start = np.array([0.1, -0.2, -0.4, -0.3])
    goals = np.array([0.3, -0.15, -0.25, -0.3]) + rng.uniform(-0.04, 0.04, (6, 4))
    Y = np.array([start + (g - start) * mj for g in goals]) + rng.normal(0, 1e-3, (6, N, 4))
    ws = Workspace("one", (0.2, -0.25, -0.35), (0.4, -0.05, -0.15))
    raw = build_clusters(Y, ws, DT)
    smooth = build_clusters(Y, ws, DT, component_cutoff=1.0)
    assert len(raw) == len(smooth) > 0
    for a, b in zip(raw, smooth, strict=True):
        np.testing.assert_allclose(b.basis.mean, a.basis.mean, atol=1e-12)

        def roughness(c):
            return np.abs(np.diff(c.basis.components, 3, axis=-1)).mean()

        assert roughness(b) < 0.1 * roughness(a)
