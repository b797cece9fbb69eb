"""The scaled model of Section 3.1: the human arm brought to the robot's proportions.

Thesis Section 3.1 (Figure 3.2): "a scaled model that has the same dimensions as the
humanoid robot is designed"; Appendix A then retargets the scaled model, not the raw
markers. Here, per frame ``k`` and with the robot's shoulder ``s_R`` as the anchor:

    e'_k = s_R  + L_u^R * (e_k - s_k) / |e_k - s_k|          (upper arm)
    w'_k = e'_k + L_f^R * (w_k - e_k) / |w_k - e_k|          (forearm)
    m'_k = w'_k + (L_h^R / L_h^H) (m_k - w_k)                (hand length)
    h'_k =        (B_h^R / B_h^H) h_k                        (hand width)
    thumb'_k = m'_k + h'_k,   pinky'_k = m'_k - h'_k

with ``m = (thumb + pinky) / 2`` the middle of the two hand markers and
``h = (thumb - pinky) / 2`` half the vector across the palm. The direction of every human
segment is kept in every frame; the upper-arm and forearm lengths become exactly the
robot's, the hand is scaled by the ratio of the robust (median over frames) hand length
``L_h`` (wrist to ``m``) and, with ``scale_hand_width=True``, the hand width ``B_h``
(thumb to pinky) by its own ratio. With ``scale_hand_width=False`` both hand vectors use
the hand-length ratio (one similarity transform of the hand).

The lab frame of the capture has the axes of the arm base frame (x forward, y left,
z up, as for the bundled demonstrations) unless a rotation ``base_from_lab`` is given
(:func:`base_from_lab_axes` builds one from the subject's forward direction); the segment
vectors are rotated by it, and the origin moves to the robot's shoulder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.errors import DegenerateDataError, InvalidValueError
from pcaimit.mocap.marker_map import ARM_POINTS, ArmMarkers
from pcaimit.robot import Arm
from pcaimit.validation import check_array

__all__ = [
    "ScaledModel",
    "SegmentLengths",
    "base_from_lab_axes",
    "check_rotation",
    "scale_to_robot",
    "segment_lengths",
]

#: Shorter segments than this [m] (in one frame, or as the median) are unusable.
_MIN_LENGTH = 1e-3


def check_rotation(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """``value`` as a rotation matrix ``(3, 3)`` (orthonormal to 1e-6, determinant +1).

    Raises:
        ShapeError: not ``(3, 3)``.
        InvalidValueError: not a proper rotation.
    """
    R = check_array(value, name, (3, 3))
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0.0:
        raise InvalidValueError(
            f"{name}: expected a rotation matrix (R R^T = I, det +1), got {R.tolist()}"
        )
    return R


def base_from_lab_axes(forward: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> NDArray[np.float64]:
    """Rotation from lab axes to arm base axes (x forward, y left, z up).

    Args:
        forward: the subject's forward direction in lab coordinates, shape ``(3,)``
            (e.g. sternum minus the T1 vertebra); only its part normal to ``up`` counts.
        up: the lab's vertical, shape ``(3,)``.

    Returns:
        ``R`` of shape ``(3, 3)`` with ``x_base = R @ x_lab``.

    Raises:
        InvalidValueError: ``forward`` (nearly) parallel to ``up``, or a zero vector.
    """
    z = check_array(up, "up", (3,))
    f = check_array(forward, "forward", (3,))
    if np.linalg.norm(z) == 0.0:
        raise InvalidValueError("up: expected a non-zero vector")
    z = z / np.linalg.norm(z)
    x = f - z * (z @ f)
    if np.linalg.norm(x) < 1e-9 * max(1.0, float(np.linalg.norm(f))):
        raise InvalidValueError(f"forward: {f.tolist()} has no horizontal part (up {z.tolist()})")
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


@dataclass(frozen=True)
class SegmentLengths:
    """Lengths of the arm segments, in [m].

    Attributes:
        upper_arm: shoulder to elbow.
        forearm: elbow to wrist.
        hand_length: wrist to the middle of the thumb and pinky points.
        hand_width: thumb point to pinky point.
    """

    upper_arm: float
    forearm: float
    hand_length: float
    hand_width: float

    def __post_init__(self) -> None:
        for name in ("upper_arm", "forearm", "hand_length", "hand_width"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value <= 0.0:
                raise InvalidValueError(
                    f"SegmentLengths.{name}: expected a positive length in m, got {value!r}"
                )
            object.__setattr__(self, name, value)

    @classmethod
    def of_arm(cls, arm: Arm) -> SegmentLengths:
        """The robot's lengths, from its named points at the rest posture.

        Raises:
            InvalidValueError: the arm has no thumb or pinky point.
        """
        pts = arm.positions(arm.rest_posture)
        if pts.thumb is None or pts.pinky is None:
            raise InvalidValueError(
                f"arm {arm.name!r}: retargeting needs thumb and pinky points (Eq. A.2); the "
                f"arm has {list(arm.point_names)}"
            )
        middle = 0.5 * (pts.thumb + pts.pinky)
        return cls(
            upper_arm=float(np.linalg.norm(pts.elbow - pts.shoulder)),
            forearm=float(np.linalg.norm(pts.wrist - pts.elbow)),
            hand_length=float(np.linalg.norm(middle - pts.wrist)),
            hand_width=float(np.linalg.norm(pts.thumb - pts.pinky)),
        )


def _norms(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(np.sqrt(np.einsum("ij,ij->i", v, v)), dtype=np.float64)


def segment_lengths(markers: ArmMarkers) -> SegmentLengths:
    """Robust (median over frames) human segment lengths of a recording.

    Args:
        markers: the five arm points, each ``(n_frames, 3)`` in [m], without NaN.

    Returns:
        :class:`SegmentLengths` in [m].

    Raises:
        DegenerateDataError: a median length is (nearly) zero or not finite; names the
            file and the segment.
    """
    middle = 0.5 * (markers.thumb + markers.pinky)
    values = {
        "upper_arm": _norms(markers.elbow - markers.shoulder),
        "forearm": _norms(markers.wrist - markers.elbow),
        "hand_length": _norms(middle - markers.wrist),
        "hand_width": _norms(markers.thumb - markers.pinky),
    }
    out: dict[str, float] = {}
    for name, lengths in values.items():
        median = float(np.median(lengths))
        if not np.isfinite(median) or median < _MIN_LENGTH:
            raise DegenerateDataError(
                f"{markers.source}: the {name.replace('_', ' ')} has median length "
                f"{median!r} m over {lengths.size} frames; expected at least "
                f"{_MIN_LENGTH} m (are two markers on the same point?)"
            )
        out[name] = median
    return SegmentLengths(**out)


@dataclass(frozen=True)
class ScaledModel:
    """The human recording at the robot's proportions (Section 3.1, Figure 3.2).

    Attributes:
        markers: the scaled five points in the arm base frame, each ``(n_frames, 3)``
            in [m]; ``shoulder`` is the robot's shoulder in every frame.
        human: robust human segment lengths in [m].
        robot: the robot's segment lengths in [m].
        scale_hand_width: whether the hand width had its own ratio.
    """

    markers: ArmMarkers
    human: SegmentLengths
    robot: SegmentLengths
    scale_hand_width: bool

    @property
    def factors(self) -> dict[str, float]:
        """Scale factors robot / human (dimensionless) of each segment, as used."""
        names = ("upper_arm", "forearm", "hand_length", "hand_width")
        out = {n: getattr(self.robot, n) / getattr(self.human, n) for n in names}
        if not self.scale_hand_width:
            out["hand_width"] = out["hand_length"]
        return out


def _unit(v: NDArray[np.float64], markers: ArmMarkers, segment: str) -> NDArray[np.float64]:
    lengths = _norms(v)
    bad = ~(lengths >= _MIN_LENGTH)
    if bad.any():
        k = int(np.argmax(bad))
        raise DegenerateDataError(
            f"{markers.source}: frame {k}: the {segment} has length {lengths[k]!r} m; its "
            f"direction is undefined (expected at least {_MIN_LENGTH} m)"
        )
    return v / lengths[:, None]


def scale_to_robot(
    markers: ArmMarkers,
    arm: Arm,
    *,
    scale_hand_width: bool = True,
    base_from_lab: ArrayLike | None = None,
) -> ScaledModel:
    """Build the scaled model of a recording (module docstring for the formulas).

    Args:
        markers: the five arm points, each ``(n_frames, 3)`` in [m], without NaN, lab
            axes = arm base axes.
        arm: the robot (its rest posture gives the segment lengths and shoulder).
        scale_hand_width: scale the hand width by its own ratio (default) instead of the
            hand-length ratio.
        base_from_lab: rotation ``(3, 3)`` from lab to arm base axes; default identity.

    Returns:
        :class:`ScaledModel`.

    Raises:
        DegenerateDataError: a segment has zero length (median or in one frame; names
            the file, frame and segment).
        InvalidValueError: NaN in the markers or an arm without thumb/pinky points.
    """
    stacked = markers.stacked()
    if not np.isfinite(stacked).all():
        k, j = (int(i) for i in np.argwhere(~np.isfinite(stacked))[0][:2])
        raise InvalidValueError(
            f"{markers.source}: frame {k}: the {ARM_POINTS[j]} point is NaN; fill the gaps first"
        )
    if base_from_lab is not None:
        R = check_rotation(base_from_lab, "base_from_lab")
        rotated = markers.stacked() @ R.T
        markers = ArmMarkers(
            **{p: rotated[:, i] for i, p in enumerate(ARM_POINTS)},
            rate=markers.rate,
            source=markers.source,
        )
    robot = SegmentLengths.of_arm(arm)
    human = segment_lengths(markers)
    shoulder = arm.positions(arm.rest_posture).shoulder
    upper = _unit(markers.elbow - markers.shoulder, markers, "upper arm")
    fore = _unit(markers.wrist - markers.elbow, markers, "forearm")
    elbow = shoulder + robot.upper_arm * upper
    wrist = elbow + robot.forearm * fore
    length_ratio = robot.hand_length / human.hand_length
    width_ratio = robot.hand_width / human.hand_width if scale_hand_width else length_ratio
    middle = wrist + length_ratio * (0.5 * (markers.thumb + markers.pinky) - markers.wrist)
    half = width_ratio * 0.5 * (markers.thumb - markers.pinky)
    scaled = ArmMarkers(
        shoulder=np.broadcast_to(shoulder, wrist.shape).copy(),
        elbow=elbow,
        wrist=wrist,
        thumb=middle + half,
        pinky=middle - half,
        rate=markers.rate,
        source=markers.source,
    )
    return ScaledModel(markers=scaled, human=human, robot=robot, scale_hand_width=scale_hand_width)
