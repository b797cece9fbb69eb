"""The evidence of :class:`~pcaimit.errors.UnreachableTargetError`: which frames, and why.

Example message (the first failing frame, and how many fail)::

    ik: frame 2 (p = [0.0500, 0.0000, -0.0500, 0.0000]) is unreachable: too close
    (shoulder-wrist distance 0.0707 m < 0.1913 m); 1 of 3 target(s) unreachable
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import UnreachableTargetError
from pcaimit.robot.inverse_kinematics import NOT_CONVERGED, TOO_CLOSE, TOO_FAR, IKSolution

__all__ = ["unreachable_error"]


def unreachable_error(
    p: NDArray[np.float64],
    sol: IKSolution,
    joint_names: Sequence[str],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    reach: tuple[float, float],
) -> UnreachableTargetError:
    """The error for the unreachable targets of an IK solve (at least one).

    Args:
        p: the targets as given to ``Arm.ik``, shape ``(..., 4)`` in [m] and [rad].
        sol: the solve, whose arrays hold ``p.shape[:-1]`` elements.
        joint_names: the 7 joint names.
        lower, upper: joint limits in [rad], shape ``(7,)``.
        reach: ``(R_min, R_max)`` in [m].

    Returns:
        the error with every failing frame (``frame i`` for a trajectory
        ``(n_steps, 4)``, an index tuple for more axes, ``()`` for one target), its target
        and its reason (too far, too close, or the joint limit of a named joint with the
        angle it would need).
    """
    bad = ~sol.ok.reshape(p.shape[:-1])
    flat = np.flatnonzero(bad)
    frames: list[int | tuple[int, ...]]
    if p.ndim == 1:
        frames = [()]
    elif p.ndim == 2:
        frames = [int(i) for i in flat]
    else:
        frames = [tuple(int(i) for i in ix) for ix in np.argwhere(bad)]
    codes = sol.code.ravel()[flat].tolist()
    values = sol.value.ravel()[flat].tolist()
    joints = sol.joint.ravel()[flat].tolist()
    r_min, r_max = reach
    reasons = []
    for code, value, j in zip(codes, values, joints, strict=True):
        if code == TOO_FAR:
            reasons.append(f"too far (shoulder-wrist distance {value:.4f} m > reach {r_max:.4f} m)")
        elif code == TOO_CLOSE:
            reasons.append(f"too close (shoulder-wrist distance {value:.4f} m < {r_min:.4f} m)")
        elif code == NOT_CONVERGED:
            reasons.append(
                f"the numeric IK did not converge (residual {value:.3g}): probably outside "
                "the reach within the joint limits"
            )
        else:
            reasons.append(
                f"joint limit of {joint_names[j]!r} (needs {value:.4f} rad, range "
                f"[{lower[j]:.4f}, {upper[j]:.4f}] rad)"
            )
    targets = p.reshape(-1, p.shape[-1])[flat]
    return UnreachableTargetError(frames, reasons, targets=targets, n_targets=bad.size)
