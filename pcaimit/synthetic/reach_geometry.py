"""Geometry of a human reach: minimum-jerk time profile and the 2-link elbow position.

Used by :mod:`pcaimit.synthetic` to build the bundled demonstrations. The swivel
angle ``phi`` is the elbow elevation angle ``q_E`` of docs/method.md Section 3.1: zero with the
elbow hanging lowest, measured about the shoulder-wrist axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError

__all__ = ["HUMAN_ARM", "ArmGeometry", "elbow_from_swivel", "minimum_jerk"]

_DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class ArmGeometry:
    """Proportions and rest posture of the synthetic subject's right arm.

    Attributes:
        upper_arm: shoulder-elbow length ``L1`` in [m].
        forearm: elbow-wrist length ``L2`` in [m].
        hand_length: wrist to the metacarpal-head markers along the forearm axis, [m].
        hand_half_width: THUMB and PINKY markers either side of that axis, [m].
        rest_wrist: wrist at rest, shape ``(3,)`` in [m] (shoulder at the origin).
        rest_swivel: swivel angle ``phi`` at rest in [rad].
    """

    upper_arm: float = 0.30
    forearm: float = 0.27
    hand_length: float = 0.07
    hand_half_width: float = 0.03
    rest_wrist: tuple[float, float, float] = (0.08, -0.02, -0.55)
    rest_swivel: float = 0.0

    def __post_init__(self) -> None:
        for name in ("upper_arm", "forearm", "hand_length", "hand_half_width"):
            if not getattr(self, name) > 0.0:
                raise InvalidValueError(f"ArmGeometry.{name}: expected > 0 m")
        if not np.linalg.norm(self.rest_wrist) < self.upper_arm + self.forearm:
            raise InvalidValueError("ArmGeometry.rest_wrist: out of reach of the arm")


#: The synthetic subject of the bundled demonstrations (upper arm 0.30 m, forearm 0.27 m).
HUMAN_ARM = ArmGeometry()


def minimum_jerk(tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """Minimum-jerk profile ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` for ``tau`` in [0, 1]."""
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def elbow_from_swivel(
    shoulder: NDArray[np.float64],
    wrist: NDArray[np.float64],
    swivel: NDArray[np.float64],
    upper_arm: float,
    forearm: float,
) -> NDArray[np.float64]:
    """Elbow position from shoulder, wrist and swivel angle (2-link geometry).

    ``e = s + a n + r (cos(phi) u + sin(phi) v)`` with ``n = (w - s)/D``, ``u`` the
    downward vertical projected onto the plane normal to ``n``, ``v = n x u``,
    ``a = (L1^2 - L2^2 + D^2) / (2 D)``, ``r = sqrt(L1^2 - a^2)``; ``phi = 0`` puts the
    elbow lowest (the elevation angle ``q_E`` of docs/method.md Section 3.1 equals ``phi``).

    Args:
        shoulder, wrist: shape ``(n, 3)`` in [m].
        swivel: ``phi``, shape ``(n,)`` in [rad].
        upper_arm, forearm: ``L1``, ``L2`` in [m].

    Returns:
        elbow, shape ``(n, 3)`` in [m].

    Raises:
        InvalidValueError: wrist out of reach, or the arm axis (nearly) vertical, where
            the swivel angle is undefined.
    """
    d = wrist - shoulder
    dist = np.linalg.norm(d, axis=1)
    if (dist >= upper_arm + forearm).any() or (dist <= abs(upper_arm - forearm)).any():
        raise InvalidValueError("elbow_from_swivel: wrist out of the arm's reach")
    n = d / dist[:, None]
    u = _DOWN - (n @ _DOWN)[:, None] * n
    if (np.linalg.norm(u, axis=1) < 0.05).any():
        raise InvalidValueError("elbow_from_swivel: arm axis vertical, swivel undefined")
    u = _unit(u)
    v = np.cross(n, u)
    a = (upper_arm**2 - forearm**2 + dist**2) / (2.0 * dist)
    r = np.sqrt(upper_arm**2 - a**2)
    radial = np.cos(swivel)[:, None] * u + np.sin(swivel)[:, None] * v
    return shoulder + a[:, None] * n + r[:, None] * radial
