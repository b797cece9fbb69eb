"""The message of :class:`~pcaimit.errors.UnreachableTargetError`: which frame, and why.

Example::

    ik: frame 2 (p = [0.0500, 0.0000, -0.0500, 0.0000]) is unreachable: too close
    (shoulder-wrist distance 0.0707 m < 0.1913 m); 1 of 3 target(s) unreachable
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pcaimit.robot.inverse_kinematics import TOO_CLOSE, TOO_FAR, IKSolution

__all__ = ["unreachable_message"]


def unreachable_message(
    p: NDArray[np.float64],
    sol: IKSolution,
    joint_names: Sequence[str],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    reach: tuple[float, float],
) -> str:
    """Describe the first unreachable target of an IK solve.

    Args:
        p: the targets as given to ``Arm.ik``, shape ``(..., 4)`` in [m] and [rad].
        sol: the solve, whose arrays hold ``p.shape[:-1]`` elements.
        joint_names: the 7 joint names.
        lower, upper: joint limits in [rad], shape ``(7,)``.
        reach: ``(R_min, R_max)`` in [m].

    Returns:
        the message: frame index (``frame i`` for a trajectory ``(n_steps, 4)``, a tuple
        for more axes, ``the target`` for one target), the target, the reason (too far,
        too close, or the joint limit of a named joint with the angle it would need) and
        the number of unreachable targets.
    """
    bad = ~sol.ok.reshape(p.shape[:-1])
    index = tuple(int(i) for i in np.argwhere(bad)[0]) if p.ndim > 1 else ()
    flat = int(np.ravel_multi_index(index, p.shape[:-1])) if index else 0
    if p.ndim == 1:
        where = "the target"
    elif p.ndim == 2:
        where = f"frame {index[0]}"
    else:
        where = f"frame {index}"
    target = p[index] if index else p
    code = int(sol.code.ravel()[flat])
    value = float(sol.value.ravel()[flat])
    r_min, r_max = reach
    if code == TOO_FAR:
        reason = f"too far (shoulder-wrist distance {value:.4f} m > reach {r_max:.4f} m)"
    elif code == TOO_CLOSE:
        reason = f"too close (shoulder-wrist distance {value:.4f} m < {r_min:.4f} m)"
    else:
        j = int(sol.joint.ravel()[flat])
        reason = (
            f"joint limit of {joint_names[j]!r} (needs {value:.4f} rad, range "
            f"[{lower[j]:.4f}, {upper[j]:.4f}] rad)"
        )
    coords = ", ".join(f"{x:.4f}" for x in target)
    return (
        f"ik: {where} (p = [{coords}]) is unreachable: {reason}; "
        f"{int(bad.sum())} of {bad.size} target(s) unreachable"
    )
