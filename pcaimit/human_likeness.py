"""Human-likeness of reaching motions: smoothness measures of the wrist speed profile.

METHOD.md, "Quality beyond the thesis": a reach is human-like when its wrist speed
``v(t) = |d p_xyz / dt|`` is smooth and bell-shaped like the demonstrations'. All measures
take augmented trajectories ``p`` of shape ``(n_steps, 4)`` (``[x, y, z, q_E]``, only the
``xyz`` columns in [m] are used) sampled every ``dt`` [s]; velocities come from the
package's one derivative helper (:mod:`pcaimit.derivative`).

| measure | definition | minimum jerk | smoother is |
|---|---|---|---|
| :func:`sparc` | arc length of the normalised speed spectrum | about -1.4 | closer to 0 |
| :func:`speed_peaks` | local maxima of ``v / max v`` above 0.1 | 1 | fewer |
| :func:`peak_mean_speed` | ``max v / mean v`` | 1.875 | closer to 1.875 |
| :func:`log_dimensionless_jerk` | ``ln(int |p'''|^2 dt T^5 / L^2)`` | ``ln 720`` | smaller |
| :func:`rms_to_nearest` | RMS wrist distance to the closest demonstration | - | smaller |

:func:`human_likeness` computes all of them for a stack of trajectories and
:func:`summarise` their medians (the numbers logged per generation).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.derivative import derivative
from pcaimit.errors import ShapeError
from pcaimit.time_normalisation import resample
from pcaimit.validation import check_positive

if TYPE_CHECKING:  # the evolution imports this module
    from pcaimit.evolution.population import Population

__all__ = [
    "HumanLikeness",
    "HumanLikenessSummary",
    "generation_summary",
    "human_likeness",
    "log_dimensionless_jerk",
    "peak_mean_speed",
    "rms_to_nearest",
    "sparc",
    "speed_peaks",
    "summarise",
    "wrist_speed",
]


def _stack(p: ArrayLike) -> NDArray[np.float64]:
    """``p`` as ``(n, n_steps, n_dims >= 3)``; a single trajectory becomes ``n = 1``."""
    arr = np.asarray(p, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1] < 4 or arr.shape[2] < 3:
        raise ShapeError(
            f"p: expected (n_steps >= 4, >= 3) or (n, n_steps >= 4, >= 3), got {np.shape(p)}"
        )
    return arr


def wrist_speed(p: ArrayLike, dt: float) -> NDArray[np.float64]:
    """Wrist speed ``|d p_xyz/dt|`` by :func:`pcaimit.derivative.derivative`.

    Args:
        p: augmented trajectories, shape ``(n_steps, 4)`` or ``(n, n_steps, 4)``, [m].
        dt: sampling period in [s].

    Returns:
        shape ``(n_steps,)`` or ``(n, n_steps)``, in [m/s].
    """
    dt = check_positive(dt, "dt")
    arr = _stack(p)
    v = np.linalg.norm(derivative(arr[..., :3], dt), axis=-1)
    return v[0] if np.ndim(p) == 2 else v


def sparc(
    v: ArrayLike, dt: float, *, pad_level: int = 4, f_max: float = 10.0, threshold: float = 0.05
) -> float:
    """Spectral arc length of a speed profile (SPARC; Balasubramanian et al. 2012, 2015).

    ``V(f) = |FFT(v)| / max|FFT(v)|`` on ``[0, f_c]``, zero-padded to
    ``2^(ceil(log2 n) + pad_level)`` points; ``f_c`` is the last frequency below ``f_max``
    where ``V`` is still at least ``threshold`` (and the band starts at the first such
    frequency). Then::

        SPARC = - int_0^{f_c} sqrt( (1 / f_c)^2 + (dV/df)^2 ) df

    Args:
        v: speed samples, shape ``(n_steps,)``, in [m/s] (any unit: SPARC is dimensionless).
        dt: sampling period in [s].
        pad_level: zero padding (4 in the reference implementation).
        f_max: upper cut-off in [Hz] (10 Hz: human movements have no power above).
        threshold: amplitude threshold of the adaptive cut-off (0.05).

    Returns:
        SPARC (negative; closer to 0 is smoother; minimum jerk about -1.4).
    """
    x = np.asarray(v, dtype=np.float64)
    fs = 1.0 / check_positive(dt, "dt")
    n_fft = int(2 ** (np.ceil(np.log2(x.size)) + pad_level))
    f = np.arange(n_fft) * fs / n_fft
    spectrum = np.abs(np.fft.fft(x, n_fft))
    spectrum = spectrum / spectrum.max()
    band = f <= f_max
    f, spectrum = f[band], spectrum[band]
    above = np.flatnonzero(spectrum >= threshold)
    f, spectrum = f[above[0] : above[-1] + 1], spectrum[above[0] : above[-1] + 1]
    if f.size < 2:
        return 0.0
    df = np.diff(f) / (f[-1] - f[0])
    return -float(np.sum(np.sqrt(df**2 + np.diff(spectrum) ** 2)))


def speed_peaks(v: ArrayLike, *, height: float = 0.1) -> int:
    """Number of local maxima of ``v / max v`` above ``height`` (1 for a single bell).

    The rule of :func:`scipy.signal.find_peaks` with ``height``: a sample above both
    neighbours is a peak, a plateau (equal samples) rising from one side and falling on
    the other counts once, and a maximum at the first or last sample (or a plateau that
    reaches either end) does not count. Computed here with numpy on the run-length
    compressed signal: scipy.signal alone takes 0.5-1.3 s to import, more than every
    trajectory of a run takes to count.

    Args:
        v: speed profile, shape ``(n_steps,)``, any unit (non-negative).
        height: threshold relative to the maximum.
    """
    x = np.asarray(v, dtype=np.float64).ravel()
    top = x.max() if x.size else 0.0
    if not top > 0:
        return 0
    x = x / top
    # one sample per run of equal values: plateaus become single samples
    keep = np.ones(x.size, dtype=bool)
    keep[1:] = x[1:] != x[:-1]
    r = x[keep]
    if r.size < 3:
        return 0
    mid = r[1:-1]
    peak = (mid > r[:-2]) & (mid > r[2:]) & (mid >= height)
    return int(np.count_nonzero(peak))


def peak_mean_speed(v: ArrayLike) -> float:
    """``max v / mean v`` (1.875 for minimum jerk, 1 for constant speed).

    The mean is the time average by the trapezoidal rule, ``int v dt / T``.
    """
    x = np.asarray(v, dtype=np.float64)
    mean = float(np.sum(0.5 * (x[1:] + x[:-1]))) / (x.size - 1)
    return float(x.max() / mean)


def log_dimensionless_jerk(p: ArrayLike, dt: float) -> float:
    """``ln( int |d^3 p_xyz/dt^3|^2 dt * T^5 / L^2 )`` (METHOD.md).

    Args:
        p: one augmented trajectory, shape ``(n_steps, 4)``, [m].
        dt: sampling period in [s].

    Returns:
        dimensionless; ``ln 720 = 6.58`` for a minimum-jerk straight reach, larger is jerkier.
        ``T`` is the duration, ``L`` the path length of the wrist.
    """
    dt = check_positive(dt, "dt")
    xyz = _stack(p)[0, :, :3]
    jerk = derivative(derivative(derivative(xyz, dt), dt), dt)
    j2 = np.einsum("ij,ij->i", jerk, jerk)
    integral = float(np.sum(0.5 * (j2[1:] + j2[:-1])) * dt)  # trapezoidal rule
    T = (xyz.shape[0] - 1) * dt
    L = float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum())
    return float(np.log(integral * T**5 / L**2))


def rms_to_nearest(p: ArrayLike, demonstrations: ArrayLike) -> float:
    """RMS wrist distance to the closest demonstration after time normalisation (Eq. 3.1).

    Both are resampled onto the same number of samples over their duration (the
    demonstrations' grid), then ``sqrt(mean_t |p_xyz(t) - d_xyz(t)|^2)`` is minimised over
    the demonstrations.

    Args:
        p: one trajectory, shape ``(n_steps, >= 3)``, [m].
        demonstrations: shape ``(n_demos, n_steps_d, >= 3)``, [m].

    Returns:
        distance in [m].
    """
    D = _stack(demonstrations)[..., :3]
    x = resample(_stack(p)[0, :, :3], D.shape[1])
    return float(np.sqrt(np.mean(np.sum((D - x) ** 2, axis=-1), axis=-1)).min())


@dataclass(frozen=True)
class HumanLikeness:
    """The measures of one stack of trajectories, one entry per trajectory.

    Attributes:
        sparc: SPARC, shape ``(n,)``.
        speed_peaks: speed peaks above 10 %, shape ``(n,)``.
        peak_mean_speed: peak / mean speed, shape ``(n,)``.
        log_jerk: log dimensionless jerk, shape ``(n,)``.
        peak_speed: maximum wrist speed in [m/s], shape ``(n,)``.
        rms_to_demo: RMS distance to the nearest demonstration in [m], shape ``(n,)``
            (NaN when no demonstrations were given).
    """

    sparc: NDArray[np.float64]
    speed_peaks: NDArray[np.float64]
    peak_mean_speed: NDArray[np.float64]
    log_jerk: NDArray[np.float64]
    peak_speed: NDArray[np.float64]
    rms_to_demo: NDArray[np.float64]

    def summary(self) -> HumanLikenessSummary:
        """Medians over the trajectories (:func:`summarise`)."""
        return summarise(self)


@dataclass(frozen=True)
class HumanLikenessSummary:
    """Medians over a set of trajectories (the names logged per generation).

    Attributes:
        n: trajectories summarised.
        sparc_median, speed_peaks_median, peak_mean_speed_median, log_jerk_median,
        peak_speed_median [m/s], rms_to_demo_median [m]: medians of
        :class:`HumanLikeness`'s fields (NaN for an empty set).
    """

    n: int
    sparc_median: float
    speed_peaks_median: float
    peak_mean_speed_median: float
    log_jerk_median: float
    peak_speed_median: float
    rms_to_demo_median: float

    def to_dict(self) -> dict[str, float]:
        """Plain dict (MLflow metrics, ``report.json``)."""
        return {k: float(v) for k, v in asdict(self).items()}


def human_likeness(
    p: ArrayLike, dt: float, *, demonstrations: ArrayLike | None = None
) -> HumanLikeness:
    """All measures for each trajectory of a stack.

    Args:
        p: augmented trajectories, shape ``(n_steps, 4)`` or ``(n, n_steps, 4)``, [m]/[rad].
        dt: sampling period in [s].
        demonstrations: for :func:`rms_to_nearest`, shape ``(n_demos, n_steps, 4)``.

    Returns:
        :class:`HumanLikeness` with arrays of shape ``(n,)``.
    """
    P = _stack(p)
    v = np.atleast_2d(wrist_speed(P, dt))
    rms = (
        [rms_to_nearest(x, demonstrations) for x in P]
        if demonstrations is not None
        else [float("nan")] * len(P)
    )
    return HumanLikeness(
        sparc=np.array([sparc(s, dt) for s in v]),
        speed_peaks=np.array([speed_peaks(s) for s in v], dtype=np.float64),
        peak_mean_speed=np.array([peak_mean_speed(s) for s in v]),
        log_jerk=np.array([log_dimensionless_jerk(x, dt) for x in P]),
        peak_speed=v.max(axis=1),
        rms_to_demo=np.array(rms, dtype=np.float64),
    )


def summarise(measures: HumanLikeness) -> HumanLikenessSummary:
    """Medians of :class:`HumanLikeness` (NaN-aware; NaN for an empty set)."""

    def med(x: NDArray[np.float64]) -> float:
        return float(np.nanmedian(x)) if np.any(np.isfinite(x)) else float("nan")

    return HumanLikenessSummary(
        n=int(measures.sparc.size),
        sparc_median=med(measures.sparc),
        speed_peaks_median=med(measures.speed_peaks),
        peak_mean_speed_median=med(measures.peak_mean_speed),
        log_jerk_median=med(measures.log_jerk),
        peak_speed_median=med(measures.peak_speed),
        rms_to_demo_median=med(measures.rms_to_demo),
    )


def generation_summary(
    population: Population,
    generation: int,
    dt: float,
    *,
    demonstrations: ArrayLike | None = None,
) -> HumanLikenessSummary:
    """Medians over the offspring that generation ``generation`` put into the database.

    For MLflow (``sparc_median``, ``log_jerk_median``, ``speed_peaks_median``,
    ``peak_mean_speed_median`` at step ``generation``) and ``report.json``; call it from
    ``on_generation(report, population)`` with ``report.generation``. An idle generation
    gives ``n == 0`` and NaN medians.

    Args:
        population: the database after the generation.
        generation: the generation whose kept offspring are measured.
        dt: sampling period in [s].
        demonstrations: ``(n_demos, n_steps, 4)`` for the RMS distance, optional.
    """
    new = [s.p for s in population.slots if s is not None and s.generation == generation]
    if not new:
        nan = float("nan")
        return HumanLikenessSummary(0, nan, nan, nan, nan, nan, nan)
    return human_likeness(np.stack(new), dt, demonstrations=demonstrations).summary()
