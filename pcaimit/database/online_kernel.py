"""Compiled (numba) online generation with the ridge prior: target to joint trajectory in one call.

:meth:`pcaimit.database.MotionDatabase.generate` with ``prior="ridge"`` (the default) does
the same four steps as the general calls, in one compiled function instead of some thirty
numpy calls of a few microseconds each:

1. the elbow elevation angle of the cluster's rule
   (:class:`pcaimit.workspace.condition_sets.DistanceWeightedQE`: the inverse-distance
   weighted circular mean of the final ``q_E`` of the cluster's primitives, or the angle of
   a primitive that ends at the target);
2. whether the arm reaches the target ``[x, y, z, q_E]`` with it (the first test of
   :func:`pcaimit.database.clusters.snap_q_E`; if not, the caller snaps ``q_E`` to the
   grid in Python, the rare case, and calls again with the snapped value);
3. ``p(t)`` by Eq. 2.10-2.12, which is affine in the boundary rows ``b = [x0, xf, v0, vf]``
   (:class:`pcaimit.reconstruction.operators.GenerationOperator`)::

       p = mean + (b - b_mean) @ A        (b flattened (4 n_dims,), A (4 n_dims, n_steps n_dims))

4. the closed-form IK of the trajectory from the rest posture
   (:func:`pcaimit.robot.ik_kernels.geometric_ik`, the kernel ``Arm.ik`` uses).

The sums are taken in index order, where numpy's ``@`` hands them to BLAS: the results agree
with the general calls to rounding (tests: 1e-12 m on ``p``, 1e-9 rad on ``q``; on the bundled
databases they are the same bit for bit). Measured on a loaded 2-core machine: 0.35 ms per
target against 0.57 ms for the same steps as separate calls with only the IK compiled
(``benchmarks/bench_online.py``, one process); 0.29-0.37 against 0.51-0.65 ms for the
release before, in alternating runs. The IK of the 201 frames is about 0.14-0.17 ms of it.

This module imports numba; :mod:`pcaimit.database.motion_database` imports it only when the
compiled kernels are in use (:meth:`pcaimit.robot.Arm.compiled_ik_arguments`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pcaimit.robot.ik_kernels import geometric_ik

__all__ = ["ridge_motion"]


@njit(cache=True, nogil=True, error_model="numpy")
def _rule_q_E(
    xyz: tuple[float, float, float],
    rule_xyz: NDArray[np.float64],
    rule_angles: NDArray[np.float64],
    rule_sin: NDArray[np.float64],
    rule_cos: NDArray[np.float64],
) -> float:
    """``DistanceWeightedQE(targets)(xyz)`` (the same formula, sums in index order)."""
    best = 0
    nearest = math.inf
    ws = 0.0
    wc = 0.0
    for i in range(rule_xyz.shape[0]):
        a = rule_xyz[i, 0] - xyz[0]
        b = rule_xyz[i, 1] - xyz[1]
        c = rule_xyz[i, 2] - xyz[2]
        d = math.sqrt(a * a + b * b + c * c)
        if d < nearest:
            nearest, best = d, i
        w = 1.0 / d
        ws += w * rule_sin[i]
        wc += w * rule_cos[i]
    if nearest < 1e-9:
        return float(rule_angles[best])
    return math.atan2(ws, wc)


@njit(cache=True, nogil=True, error_model="numpy")
def ridge_motion(
    xyz: tuple[float, float, float],
    start: tuple[float, float, float, float],
    q_goal: float,
    rule_xyz: NDArray[np.float64],
    rule_angles: NDArray[np.float64],
    rule_sin: NDArray[np.float64],
    rule_cos: NDArray[np.float64],
    b_mean: NDArray[np.float64],
    block: NDArray[np.float64],
    mean_flat: NDArray[np.float64],
    dt: float,
    ref: NDArray[np.float64],
    ik: Any,
) -> tuple[
    float,
    bool,
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.int64],
    bool,
]:
    """One online motion of a ridge cluster (module docstring).

    Args:
        xyz: the target ``(x, y, z)`` in [m], finite.
        start: the start row ``(x, y, z, q_E)`` in [m] and [rad], finite.
        q_goal: the elbow elevation angle at the target in [rad], or NaN for the cluster's
            rule, checked for reachability (step 2).
        rule_xyz, rule_angles, rule_sin, rule_cos: the cluster's primitives' final
            positions ``(n, 3)`` in [m], their ``q_E`` ``(n,)`` in [rad] with its sine and
            cosine.
        b_mean: the operator's ``raw_b_mean``, shape ``(4, 4)``.
        block: the operator's ``raw_block``, shape ``(16, 4 n_steps)``.
        mean_flat: the basis's mean trajectory, flattened ``(4 n_steps,)``.
        dt: sampling period in [s].
        ref: the IK's reference posture, shape ``(1, 7)`` in [rad].
        ik: the constants of :func:`pcaimit.robot.ik_kernels.geometric_ik` after
            ``per_frame``, as a tuple.

    Returns:
        ``(q_goal, done, t, p, q, code, feasible)``: the angle used; ``done`` False when
        the rule's angle does not reach the target (then the arrays are empty and the
        caller snaps ``q_goal``); else the time stamps ``t`` ``(n_steps,)`` in [s], ``p``
        ``(n_steps, 4)``, ``q`` ``(n_steps, 7)`` in [rad], the IK status per frame
        ``code`` ``(n_steps,)`` (0 where reachable) and whether every frame is reachable.
    """
    if math.isnan(q_goal):
        q_goal = _rule_q_E(xyz, rule_xyz, rule_angles, rule_sin, rule_cos)
        target = np.empty((1, 4))
        target[0, 0], target[0, 1], target[0, 2], target[0, 3] = xyz[0], xyz[1], xyz[2], q_goal
        _, first, _, _ = geometric_ik(target, ref, 1, 1, True, False, *ik)
        if first[0] != 0:
            empty = np.empty(0)
            return q_goal, False, empty, np.empty((0, 4)), np.empty((0, 7)), first[:0], False
    # boundary rows [start, goal, 0, 0] minus the mean's, flattened row by row
    n_dims = b_mean.shape[1]
    rows = np.empty(4 * n_dims)
    for j in range(n_dims):
        rows[j] = start[j] - b_mean[0, j]
        goal = xyz[j] if j < 3 else q_goal
        rows[n_dims + j] = goal - b_mean[1, j]
        rows[2 * n_dims + j] = 0.0 - b_mean[2, j]
        rows[3 * n_dims + j] = 0.0 - b_mean[3, j]
    size = block.shape[1]
    acc = np.zeros(size)
    for i in range(4 * n_dims):
        r = rows[i]
        for j in range(size):
            acc[j] += r * block[i, j]
    p = np.empty((size // n_dims, n_dims))
    flat = p.reshape(-1)
    for j in range(size):
        flat[j] = mean_flat[j] + acc[j]
    n_steps = p.shape[0]
    q, code, _, _ = geometric_ik(p, ref, 1, n_steps, True, False, *ik)
    t = np.empty(n_steps)
    feasible = True
    for i in range(n_steps):
        t[i] = i * dt  # as np.arange(n_steps, dtype=float) * dt
        feasible = feasible and code[i] == 0
    return q_goal, True, t, p, q, code, feasible
