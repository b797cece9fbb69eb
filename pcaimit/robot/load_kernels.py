"""Load the compiled kernels of an arm before they are first needed.

numba imports and loads each kernel from its on-disk cache (or compiles it, the first time
on a machine) on the kernel's first call: 1-2.5 s on a 2-core machine, a minute when it
compiles. :func:`load_kernels` pays that up front, e.g. in a thread while a command waits
for a server, so that the first IK of a run does not.
"""

from __future__ import annotations

import contextlib

import numpy as np

from pcaimit.errors import PcaimitError
from pcaimit.robot.arm import Arm
from pcaimit.robot.augmented_jacobian import inverse_augmented_jacobian
from pcaimit.robot.compiled_kernels import backend

__all__ = ["load_kernels"]


def load_kernels(arm: Arm) -> bool:
    """Run the IK (a trajectory and a single target), the inverse augmented Jacobian and
    the torque cost gradient once on five samples of ``arm``'s rest posture, so that their
    compiled kernels are loaded.

    Returns:
        ``True`` if the compiled kernels are in use
        (:func:`pcaimit.robot.compiled_kernels.backend`), ``False`` (nothing loaded) if the
        numpy path is.
    """
    if backend() != "numba":
        return False
    q = np.tile(arm.rest_posture, (5, 1))
    p = arm.augmented(q)
    if arm.reachable(p).all():
        with contextlib.suppress(PcaimitError):  # a straight rest posture: IK still loaded
            inverse_augmented_jacobian(arm, arm.ik(p, arm.rest_posture))
    arm.reachable(p[0])
    arm.torque_cost_gradient(q, 0.01)
    return True
