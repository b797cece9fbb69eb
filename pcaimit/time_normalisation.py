"""Time normalisation of demonstrations (Eq. 3.1) and the smoothing spline of Section 3.1.

Demonstrations have different completion times ``T_l``. Eq. 3.1 stretches each one to the
mean completion time ``T_bar``::

    p_mod,l(T_bar / T_l * t) = p_demo,l(t),   0 <= t <= T_l

and the case studies then rearrange all of them onto one grid (4 s, 201 samples). Both
steps are uniform rescalings of time, so a demonstration is resampled at the same
*fractions* ``s = t / T_l`` of its own duration; the grid's duration is ``T_bar`` unless
the caller asks for another one.

Resampling uses a cubic spline through the samples (C2, no overshoot beyond what the data
themselves carry at 50-100 Hz). Smoothing uses scipy's penalised smoothing spline with the
smoothing parameter chosen by generalised cross-validation unless given.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.errors import ShapeError, TooFewDemonstrationsError
from pcaimit.validation import check_array, check_positive

__all__ = ["TimeNormalised", "normalise_time", "periods", "resample", "smooth"]


@dataclass(frozen=True)
class TimeNormalised:
    """Demonstrations on one common time grid.

    Attributes:
        Y: shape ``(n_demos, n_steps, n_dims)``, in the units of the input.
        dt: grid period in [s].
        durations: the original completion times ``T_l`` in [s], shape ``(n_demos,)``.
        mean_duration: ``T_bar`` in [s] (Eq. 3.1).
    """

    Y: NDArray[np.float64]
    dt: float
    durations: NDArray[np.float64]
    mean_duration: float

    @property
    def t(self) -> NDArray[np.float64]:
        """Time stamps of the grid in [s], shape ``(n_steps,)``."""
        return np.arange(self.Y.shape[1], dtype=np.float64) * self.dt


def resample(y: ArrayLike, n_steps: int) -> NDArray[np.float64]:
    """Resample one trajectory onto ``n_steps`` samples spanning the same duration.

    Args:
        y: shape ``(n_frames, n_dims)`` with ``n_frames >= 2``, uniformly sampled.
        n_steps: number of output samples (>= 2); first and last samples are kept.

    Returns:
        shape ``(n_steps, n_dims)``. Onto its own number of samples, a copy of ``y``: the
        spline through the samples, evaluated at them, gives the same bits (each sample
        is the start of its interval, where the cubic is its constant term), and skipping
        it saves 1 ms per call (the per-generation RMS to the demonstrations).
    """
    arr = check_array(y, "y", (None, None))
    if arr.shape[0] < 2:
        raise ShapeError(f"y: need at least 2 samples to resample, got {arr.shape[0]}")
    if n_steps < 2:
        raise ShapeError(f"n_steps: need at least 2, got {n_steps}")
    if arr.shape[0] == n_steps:
        return np.array(arr, dtype=np.float64)
    s_in = np.linspace(0.0, 1.0, arr.shape[0])
    s_out = np.linspace(0.0, 1.0, n_steps)
    if arr.shape[0] == 2:
        return np.stack([np.interp(s_out, s_in, col) for col in arr.T], axis=1)
    from scipy.interpolate import CubicSpline  # imported here: scipy.interpolate takes ~1 s

    out = CubicSpline(s_in, arr, axis=0, bc_type="not-a-knot")(s_out)
    out[0], out[-1] = arr[0], arr[-1]
    return np.asarray(out, dtype=np.float64)


def periods(dt: float | Sequence[float], n: int) -> NDArray[np.float64]:
    """The sampling period of each of ``n`` demonstrations, shape ``(n,)`` in [s].

    Args:
        dt: one period for all, or a sequence of exactly ``n``.

    Raises:
        ShapeError: a sequence of another length than ``n`` (or not 1-D).
        InvalidValueError: a period that is not finite and positive (names ``dt[i]``).
    """
    try:
        arr = np.asarray(dt, dtype=np.float64)
    except (TypeError, ValueError):
        raise ShapeError(f"dt: expected a number or one per demonstration, got {dt!r}") from None
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != n):
        raise ShapeError(
            f"dt: {arr.shape[0] if arr.ndim == 1 else arr.shape} periods for {n} "
            "demonstrations; give one for all or one per demonstration"
        )
    dts = np.broadcast_to(arr, (n,)).copy()
    for i, d in enumerate(dts):
        check_positive(d, f"dt[{i}]" if arr.ndim == 1 else "dt")
    return dts


def normalise_time(
    trajectories: Sequence[ArrayLike],
    dt: float | Sequence[float],
    *,
    n_steps: int | None = None,
    duration: float | None = None,
) -> TimeNormalised:
    """Stretch demonstrations to a common duration and resample them onto one grid (Eq. 3.1).

    Args:
        trajectories: ``n_demos`` arrays of shape ``(n_frames_l, n_dims)``; the lengths may
            differ, ``n_dims`` may not.
        dt: sampling period of the demonstrations in [s], one for all or one per demo.
        n_steps: samples of the common grid; default: ``round(T_bar / mean(dt)) + 1``.
        duration: duration of the common grid in [s]; default ``T_bar``, the mean
            completion time (Eq. 3.1). The case studies use 4 s.

    Returns:
        :class:`TimeNormalised` with ``Y`` of shape ``(n_demos, n_steps, n_dims)``.
    """
    if len(trajectories) == 0:
        raise TooFewDemonstrationsError("trajectories: need at least one demonstration")
    arrays = [
        check_array(y, f"trajectories[{i}]", (None, None)) for i, y in enumerate(trajectories)
    ]
    n_dims = arrays[0].shape[1]
    for i, arr in enumerate(arrays):
        if arr.shape[1] != n_dims:
            raise ShapeError(
                f"trajectories[{i}]: has {arr.shape[1]} dimensions, trajectories[0] has {n_dims}"
            )
        if arr.shape[0] < 2:
            raise ShapeError(f"trajectories[{i}]: need at least 2 frames, got {arr.shape[0]}")
    dts = periods(dt, len(arrays))
    durations = np.array([(a.shape[0] - 1) * d for a, d in zip(arrays, dts, strict=True)])
    mean_duration = float(durations.mean())
    grid_duration = mean_duration if duration is None else check_positive(duration, "duration")
    if n_steps is None:
        n_steps = round(mean_duration / float(dts.mean())) + 1
    if n_steps < 3:
        raise ShapeError(f"n_steps: need at least 3 grid samples, got {n_steps}")
    Y = np.stack([resample(a, n_steps) for a in arrays])
    return TimeNormalised(
        Y=Y,
        dt=grid_duration / (n_steps - 1),
        durations=durations,
        mean_duration=mean_duration,
    )


def smooth(y: ArrayLike, dt: float, *, lam: float | None = None) -> NDArray[np.float64]:
    """Smoothing spline through uniformly sampled data, evaluated at the same samples.

    Minimises ``sum (y_i - f(t_i))^2 + lam * integral f''(t)^2 dt`` per column (scipy's
    ``make_smoothing_spline``); ``lam=None`` chooses it per column by generalised
    cross-validation, a given ``lam`` smooths all columns in one solve.

    Args:
        y: shape ``(n_frames, n_dims)``, ``n_frames >= 5``.
        dt: sampling period in [s].
        lam: smoothing parameter in [unit^2 s^3 / unit^2] (see scipy), or None for GCV.

    Returns:
        shape ``(n_frames, n_dims)``.
    """
    arr = check_array(y, "y", (None, None))
    check_positive(dt, "dt")
    if arr.shape[0] < 5:
        raise ShapeError(f"y: smoothing needs at least 5 frames, got {arr.shape[0]}")
    from scipy.interpolate import make_smoothing_spline

    t = np.arange(arr.shape[0]) * dt
    if lam is not None:  # one spline solve for all columns (15x faster for 15 markers)
        return np.asarray(make_smoothing_spline(t, arr, lam=lam, axis=0)(t), dtype=np.float64)
    out = np.empty_like(arr)
    for k in range(arr.shape[1]):
        col = arr[:, k]
        if np.ptp(col) == 0.0:
            out[:, k] = col
            continue
        out[:, k] = make_smoothing_spline(t, col, lam=lam)(t)
    return out
