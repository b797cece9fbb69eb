"""Retargeting a human demonstration to the robot (Section 3.1 and Appendix A).

``retarget(markers, arm)`` runs the steps of Section 3.1 on one recording:

1. marker map and gap filling (:func:`pcaimit.mocap.fill_gaps`, ``config.max_gap``);
2. a smoothing spline on each marker trajectory, "to remove the noise caused by the
   optical motion capture system" (default cut-off 6 Hz, ``config.smoothing``; scipy's
   ``make_smoothing_spline``, the spline of :func:`pcaimit.time_normalisation.smooth`);
3. the scaled model (:mod:`pcaimit.retargeting.scaled_model`): the human arm at the robot's
   segment lengths, anchored at the robot's shoulder;
4. frame by frame, the joint angles minimising Eq. A.1-A.4 within the joint limits
   (:mod:`pcaimit.retargeting.posture_objective`, projected Levenberg-Marquardt with Pinocchio's
   analytic Jacobians), warm-started from the previous frame, the first frame from the
   robot's rest posture;
5. time normalisation (Eq. 3.1) of ``q(t)`` onto the common grid (``config.duration``,
   ``config.n_steps``; the case studies use 4 s and 201 steps) and the augmented
   trajectory ``p(t) = [wrist xyz, q_E]`` of the robot's forward kinematics.

Residuals are reported on the original frames, against the scaled model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.errors import InvalidValueError, RetargetingError
from pcaimit.mocap.gap_filling import fill_gaps
from pcaimit.mocap.marker_map import ARM_POINTS, DEFAULT_MARKER_MAP, ArmMarkers, MarkerMap
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.mocap.reader import read_markers
from pcaimit.retargeting.posture_objective import PostureObjective
from pcaimit.retargeting.retarget_config import RetargetConfig
from pcaimit.retargeting.scaled_model import ScaledModel, scale_to_robot
from pcaimit.robot import Arm
from pcaimit.time_normalisation import normalise_time, smooth

__all__ = [
    "RetargetResiduals",
    "RetargetedDemo",
    "retarget",
    "retarget_folder",
]


def _read_only(a: ArrayLike) -> NDArray[np.float64]:
    arr = np.array(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class RetargetResiduals:
    """Per-frame residuals of the retargeting, on the original frames.

    Position errors are distances between the robot's point and the scaled model's; the
    elbow error is the angle between the robot's and the human's upper arm (Eq. A.3).

    Attributes:
        wrist, thumb, pinky: shape ``(n_frames,)`` in [m].
        elbow: shape ``(n_frames,)`` in [rad].
        cost: ``f`` of Eq. A.1 at the solution, shape ``(n_frames,)``.
        iterations: Levenberg-Marquardt iterations per frame, shape ``(n_frames,)``.
    """

    wrist: NDArray[np.float64]
    thumb: NDArray[np.float64]
    pinky: NDArray[np.float64]
    elbow: NDArray[np.float64]
    cost: NDArray[np.float64]
    iterations: NDArray[np.int64]

    def __post_init__(self) -> None:
        for name in ("wrist", "thumb", "pinky", "elbow", "cost"):
            object.__setattr__(self, name, _read_only(getattr(self, name)))
        its = np.array(self.iterations, dtype=np.int64)
        its.setflags(write=False)
        object.__setattr__(self, "iterations", its)


@dataclass(frozen=True)
class RetargetedDemo:
    """One demonstration retargeted to the robot and put on the common grid.

    Attributes:
        source: the capture file.
        q: joint trajectory on the grid, shape ``(n_steps, 7)`` in [rad], within limits.
        p: augmented trajectory ``[x, y, z, q_E]`` on the grid, shape ``(n_steps, 4)``, in
            [m] (arm base frame) and [rad].
        dt: grid period in [s].
        duration: the recording's completion time ``T_l`` in [s] (Eq. 3.1).
        q_frames: joint angles on the original frames, shape ``(n_frames, 7)`` in [rad].
        rate: frame rate of the recording in [Hz].
        residuals: per-frame residuals on the original frames.
        scale: the scaled model's lengths; :attr:`scale_factors` gives the ratios.
    """

    source: Path
    q: NDArray[np.float64]
    p: NDArray[np.float64]
    dt: float
    duration: float
    q_frames: NDArray[np.float64]
    rate: float
    residuals: RetargetResiduals
    scale: ScaledModel = field(repr=False)

    def __post_init__(self) -> None:
        for name in ("q", "p", "q_frames"):
            object.__setattr__(self, name, _read_only(getattr(self, name)))
        object.__setattr__(self, "source", Path(self.source))

    @property
    def scale_factors(self) -> dict[str, float]:
        """Robot / human length ratios used (upper_arm, forearm, hand_length, hand_width)."""
        return self.scale.factors

    @property
    def t(self) -> NDArray[np.float64]:
        """Time stamps of the grid in [s], shape ``(n_steps,)``."""
        return np.arange(self.q.shape[0], dtype=np.float64) * self.dt


#: Cost of Eq. A.1 [m^2, weighted] above which a non-converged frame is a bad fit, not slow.
BAD_FIT_COST = 1e-2


def _retargeting_advice(cost: float, config: RetargetConfig) -> str:
    """What to try after a frame did not converge (the next step, in words)."""
    if np.isfinite(cost) and cost < BAD_FIT_COST:
        return (
            f"the fit is close (cost below {BAD_FIT_COST:g}) but slow: allow more iterations "
            f"(RetargetConfig.iterations, now {config.iterations}; e.g. "
            f"{4 * config.iterations})"
        )
    return (
        "the robot cannot match these markers: check the marker map (the wrist is the "
        "midpoint of both styloid markers, thumb and pinky sit on the hand beyond the "
        "wrist), the lab axes (the rotation from lab to arm base axes: align on the trunk "
        "markers or pass it), and that the markers belong to a right arm"
    )


def _arm_markers(
    markers: MarkerSet | ArmMarkers, marker_map: MarkerMap, max_gap: int
) -> ArmMarkers:
    """Marker map and gap filling (Section 3.1, step 1)."""
    if isinstance(markers, ArmMarkers):
        if not np.isfinite(markers.stacked()).all():
            raise RetargetingError(
                f"{markers.source}: ArmMarkers hold NaN; pass the MarkerSet so that gaps "
                "are filled, or fill them first"
            )
        return markers
    if not isinstance(markers, MarkerSet):
        raise InvalidValueError(
            f"markers: expected a MarkerSet or ArmMarkers, got {type(markers).__name__}"
        )
    selected = markers.select(marker_map.file_labels(markers))
    return marker_map.resolve(fill_gaps(selected, max_gap=max_gap))


def _smoothed(points: ArmMarkers, smoothing: float | str | None) -> ArmMarkers:
    """Smoothing spline on each marker trajectory (Section 3.1).

    A cut-off ``f_c`` [Hz] sets ``lam = 1 / (dt (2 pi f_c)^4)`` in scipy's penalised
    spline ``sum (y_i - f(t_i))^2 + lam integral f''^2 dt``: its gain on a sinusoid of
    frequency ``f`` is about ``1 / (1 + (f / f_c)^4)``, one half at ``f_c``, whatever the
    frame rate. :func:`pcaimit.time_normalisation.smooth` smooths all 15 coordinates in
    one solve; ``"gcv"`` chooses the parameter per coordinate instead (slow).
    """
    if smoothing is None:
        return points
    if points.n_frames < 5:
        raise RetargetingError(
            f"{points.source}: {points.n_frames} frames; smoothing needs at least 5"
        )
    dt = 1.0 / points.rate
    stacked = points.stacked().reshape(points.n_frames, 15)
    lam = None if smoothing == "gcv" else 1.0 / (dt * (2.0 * np.pi * float(smoothing)) ** 4)
    out = smooth(stacked, dt, lam=lam)
    arrays = dict(
        zip(ARM_POINTS, out.reshape(points.n_frames, 5, 3).transpose(1, 0, 2), strict=True)
    )
    return ArmMarkers(**arrays, rate=points.rate, source=points.source)


def _targets(scaled: ArmMarkers) -> NDArray[np.float64]:
    """Per-frame targets of Eq. A.2-A.3, shape ``(n_frames, 4, 3)``."""
    upper = scaled.elbow - scaled.shoulder
    n = upper / np.linalg.norm(upper, axis=1, keepdims=True)
    return np.stack([scaled.wrist, scaled.thumb, scaled.pinky, n], axis=1)


def _residuals(
    arm: Arm,
    q: NDArray[np.float64],
    targets: NDArray[np.float64],
    cost: NDArray[np.float64],
    iterations: NDArray[np.int64],
) -> RetargetResiduals:
    pts = arm.positions(q)
    if pts.thumb is None or pts.pinky is None:  # PostureObjective has checked the frames
        raise InvalidValueError(f"arm {arm.name!r}: no thumb or pinky point")
    upper = pts.elbow - pts.shoulder
    cos = np.einsum("ij,ij->i", upper, targets[:, 3]) / np.linalg.norm(upper, axis=1)
    return RetargetResiduals(
        wrist=np.linalg.norm(pts.wrist - targets[:, 0], axis=1),
        thumb=np.linalg.norm(pts.thumb - targets[:, 1], axis=1),
        pinky=np.linalg.norm(pts.pinky - targets[:, 2], axis=1),
        elbow=np.arccos(np.clip(cos, -1.0, 1.0)),
        cost=cost,
        iterations=iterations,
    )


def retarget(
    markers: MarkerSet | ArmMarkers,
    arm: Arm,
    *,
    marker_map: MarkerMap = DEFAULT_MARKER_MAP,
    config: RetargetConfig | None = None,
) -> RetargetedDemo:
    """Retarget one recording to the robot (Section 3.1, Eq. A.1-A.4, Eq. 3.1).

    Args:
        markers: a :class:`MarkerSet` (marker map and gap filling applied here) or
            :class:`ArmMarkers` without NaN; positions in [m], lab axes x forward, y left,
            z up (the arm base frame's).
        arm: the robot (needs thumb and pinky points).
        marker_map: labels of the five arm points (ignored for ``ArmMarkers``).
        config: weights, smoothing, grid and solver settings; default
            :class:`RetargetConfig()`.

    Returns:
        :class:`RetargetedDemo`: ``q`` ``(n_steps, 7)`` and ``p`` ``(n_steps, 4)`` on the
        common grid, per-frame residuals, the scale factors and the source file.

    Raises:
        MarkerNotFoundError: a mapped label is missing (the message lists the file's).
        MarkerGapError: an occlusion gap longer than ``config.max_gap`` (file, marker,
            frames).
        DegenerateDataError: a segment of zero length (file, frame, segment).
        RetargetingError: too few frames, or the optimisation of a frame does not
            converge (file and frame).
    """
    config = RetargetConfig() if config is None else config
    points = _smoothed(_arm_markers(markers, marker_map, config.max_gap), config.smoothing)
    if points.n_frames < 2:
        raise RetargetingError(f"{points.source}: {points.n_frames} frame; need at least 2")
    scaled = scale_to_robot(
        points,
        arm,
        scale_hand_width=config.scale_hand_width,
        base_from_lab=config.base_from_lab,
    )
    targets = _targets(scaled.markers)
    solver = PostureObjective(arm, np.array(config.weights), config.elbow_weight)
    n_frames = points.n_frames
    q_frames = np.empty((n_frames, 7))
    cost = np.empty(n_frames)
    iterations = np.empty(n_frames, dtype=np.int64)
    q = np.array(arm.rest_posture)
    for k in range(n_frames):
        sol = solver.solve(
            q,
            targets[k],
            iterations=config.iterations,
            tolerance=config.tolerance,
            cost_tolerance=config.cost_tolerance,
        )
        if not (sol.converged and np.isfinite(sol.cost)):
            raise RetargetingError(
                f"{points.source}: frame {k} (t = {k / points.rate:.2f} s): the minimisation "
                f"of Eq. A.1 did not converge in {config.iterations} iterations "
                f"(cost {sol.cost:.3g}); {_retargeting_advice(sol.cost, config)}"
            )
        q = sol.q
        q_frames[k], cost[k], iterations[k] = q, sol.cost, sol.iterations
    grid = normalise_time(
        [q_frames], 1.0 / points.rate, n_steps=config.n_steps, duration=config.duration
    )  # Eq. 3.1
    # The cubic resampling may overshoot a limit that q touches by rounding only: clip.
    q_grid = np.clip(grid.Y[0], arm.lower, arm.upper)
    return RetargetedDemo(
        source=points.source,
        q=q_grid,
        p=arm.augmented(q_grid),
        dt=grid.dt,
        duration=float(grid.durations[0]),
        q_frames=q_frames,
        rate=points.rate,
        residuals=_residuals(arm, q_frames, targets, cost, iterations),
        scale=scaled,
    )


def retarget_folder(
    folder: str | Path,
    arm: Arm,
    *,
    pattern: str = "*.c3d",
    marker_map: MarkerMap = DEFAULT_MARKER_MAP,
    config: RetargetConfig | None = None,
) -> tuple[RetargetedDemo, ...]:
    """Retarget every capture file of a folder, sorted by file name.

    Args:
        folder: e.g. ``data/demos/table``.
        arm: the robot.
        pattern: glob of the files to read (default ``"*.c3d"``).
        marker_map, config: as for :func:`retarget`.

    Raises:
        RetargetingError: the folder does not exist or holds no matching file; otherwise
            the errors of :func:`read_markers` and :func:`retarget`.
    """
    folder = Path(folder)
    files: Sequence[Path] = sorted(folder.glob(pattern), key=lambda p: p.name)
    if not folder.is_dir() or not files:
        raise RetargetingError(f"{folder}: no files matching {pattern!r}")
    return tuple(
        retarget(read_markers(f), arm, marker_map=marker_map, config=config) for f in files
    )
