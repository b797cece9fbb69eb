"""Compiled (numba) objective of one offspring (Eq. 3.5): coefficients to torque cost and gradient.

:meth:`pcaimit.evolution.offspring_problem.OffspringProblem.cost_and_gradient` evaluates,
for normalised coefficients ``z`` (``gamma = gamma0 + sigma z``, Eq. 3.6)::

    p = p_base + B gamma                           Eq. 3.2 with the Hermite fitting
    q = IK(p)                                      closed-form IK from the rest posture
    f, df/dQ = torque cost (Eq. 3.4), its adjoint  pcaimit.robot.torque_cost_kernel
    df/dp = df/dQ . dq/dp                          inverse augmented Jacobian
    df/dz = (df/dp . B) sigma

With the compiled kernels in use, :func:`offspring_cost_gradient` runs these steps in one
call instead of three compiled calls with their Python checks and three ``numpy.einsum``
calls (some 260 us of the 820 us an evaluation took, measured on the shelf case's
offspring). It calls the same compiled functions as the separate steps
(:func:`pcaimit.robot.ik_kernels.geometric_ik`,
:func:`~pcaimit.robot.ik_kernels.inverse_augmented_jacobian_kernel`,
:func:`pcaimit.robot.torque_cost_kernel.cost_gradient`), and takes the three sums in the
order ``numpy.einsum`` takes them, so the results are the same bit for bit and the
evolution's databases do not change:

- ``B gamma`` sums over the components with the two accumulators of numpy's vectorised
  contiguous dot product (:func:`einsum_dot`: even and odd terms apart, blocks of eight
  terms from the last pair to the first, the two sums added at the end);
- ``df/dQ . dq/dp`` and ``df/dp . B`` sum over strided operands, where einsum adds the terms
  one after the other from zero.

A numpy built with another vector width could sum ``B gamma`` in another order; then the two
paths agree to rounding and the tests that compare them bit for bit are skipped with that
reason. The kernel's own order does not depend on numpy.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pcaimit.robot.augmented_jacobian import SINGULAR_RATIO
from pcaimit.robot.ik_kernels import geometric_ik, inverse_augmented_jacobian_kernel
from pcaimit.robot.torque_cost_kernel import cost_gradient, time_derivative

__all__ = [
    "FEASIBLE",
    "IRREGULAR",
    "NOT_FINITE",
    "UNREACHABLE",
    "einsum_dot",
    "offspring_cost_gradient",
    "pairwise_sum",
    "peak_mean_wrist_speed",
]

#: :func:`offspring_cost_gradient` computed the cost and its gradient.
FEASIBLE = 0
#: Some frame of ``p`` is out of reach or limits, or ``dp/dq`` is singular at some frame.
UNREACHABLE = 1
#: The compiled Jacobian does not cover the trajectory (near a vertical shoulder-wrist
#: line): the caller takes the separate steps.
IRREGULAR = 2
#: NaN or inf in ``p`` or ``q``: the caller takes the separate steps, which name the error.
NOT_FINITE = 3


@njit(cache=True, nogil=True, error_model="numpy")
def einsum_dot(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """``sum a_i b_i`` of two contiguous ``(n,)`` vectors in the order of numpy's einsum.

    numpy (x86-64 and ARM builds, two float64 lanes) keeps two accumulators, one for the
    even and one for the odd terms; blocks of eight terms are added from the last pair to
    the first, the rest pair by pair; the two sums are added at the end, and the result is
    added to the (zero) output.
    """
    n = a.shape[0]
    even = 0.0
    odd = 0.0
    i = 0
    while n - i >= 8:
        x0 = a[i + 6] * b[i + 6] + even
        x1 = a[i + 7] * b[i + 7] + odd
        x0 = a[i + 4] * b[i + 4] + x0
        x1 = a[i + 5] * b[i + 5] + x1
        x0 = a[i + 2] * b[i + 2] + x0
        x1 = a[i + 3] * b[i + 3] + x1
        even = a[i] * b[i] + x0
        odd = a[i + 1] * b[i + 1] + x1
        i += 8
    while i < n:
        even = a[i] * b[i] + even
        if i + 1 < n:
            odd = a[i + 1] * b[i + 1] + odd
        i += 2
    return (even + odd) + 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def offspring_cost_gradient(
    z: NDArray[np.float64],
    gamma0: NDArray[np.float64],
    sigma: NDArray[np.float64],
    B: NDArray[np.float64],
    p_base: NDArray[np.float64],
    dt: float,
    weights: NDArray[np.float64],
    ref: NDArray[np.float64],
    ik: tuple[Any, ...],
    jacobian: tuple[Any, ...],
    dynamics: tuple[Any, ...],
) -> tuple[int, float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Eq. 3.4 of ``p(z)`` and ``df/dz`` (the module docstring), in one call.

    Args:
        z: normalised coefficients, ``(n_dims * m,)``.
        gamma0, sigma: ridge coefficients and bound half-widths, ``(n_dims, m)``.
        B: ``dp/dgamma``, C-contiguous ``(n_dims, n_steps, m)``.
        p_base: ``p`` at ``gamma = 0``, ``(n_steps, n_dims)`` in [m] and [rad].
        dt: sampling period in [s].
        weights: the trapezoidal weights ``(n_steps,)`` in [s]
            (:func:`pcaimit.robot.torque_cost.quadrature_weights`).
        ref, ik, jacobian, dynamics: the reference posture ``(1, 7)`` and the arm's
            constants of the IK, the inverse augmented Jacobian and the torque cost
            (:meth:`pcaimit.robot.Arm.compiled_objective_arguments`).

    Returns:
        ``(status, f, df/dz (n_dims * m,), p (n_steps, n_dims), q (n_steps, 7))``; ``f`` in
        [N^2 m^2 s] and ``df/dz`` only with ``status`` :data:`FEASIBLE` (else 0), ``q`` only
        from :data:`UNREACHABLE` on (else empty).
    """
    n_dims, n_steps, m = B.shape
    gradient = np.zeros(n_dims * m)
    gamma = np.empty((n_dims, m))
    for k in range(n_dims):
        for i in range(m):
            gamma[k, i] = gamma0[k, i] + sigma[k, i] * z[k * m + i]
    p = np.empty((n_steps, n_dims))
    finite = True
    for t in range(n_steps):
        for k in range(n_dims):
            p[t, k] = p_base[t, k] + einsum_dot(B[k, t], gamma[k])
            finite = finite and np.isfinite(p[t, k])
    if not finite:
        return NOT_FINITE, 0.0, gradient, p, np.empty((0, 7))
    q, code, _, _ = geometric_ik(p, ref, 1, n_steps, True, False, *ik)
    for t in range(n_steps):
        if code[t] != 0:
            return UNREACHABLE, 0.0, gradient, p, q
    for value in q.ravel():
        if not np.isfinite(value):
            return NOT_FINITE, 0.0, gradient, p, q
    jinv, ratio, regular = inverse_augmented_jacobian_kernel(q, *jacobian)
    if not regular:
        return IRREGULAR, 0.0, gradient, p, q
    for t in range(n_steps):
        if not (np.isfinite(ratio[t]) and ratio[t] >= SINGULAR_RATIO):  # _check_singular
            return UNREACHABLE, 0.0, gradient, p, q
    f, df_dq, _ = cost_gradient(q, dt, weights, *dynamics)
    n_joints = df_dq.shape[1]
    df_dp = np.empty((n_steps, n_dims))
    for t in range(n_steps):
        for k in range(n_dims):
            acc = 0.0
            for j in range(n_joints):
                acc += df_dq[t, j] * jinv[t, j, k]
            df_dp[t, k] = acc
    for k in range(n_dims):
        for i in range(m):
            acc = 0.0
            for t in range(n_steps):
                acc += df_dp[t, k] * B[k, t, i]
            gradient[k * m + i] = acc * sigma[k, i]
    return FEASIBLE, f, gradient, p, q


@njit(cache=True, nogil=True, error_model="numpy")
def _block_sum(a: NDArray[np.float64], start: int, n: int) -> float:
    """:func:`pairwise_sum` of at most 128 terms."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[start + i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = 8
    while i < n - n % 8:
        j = start + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@njit(cache=True, nogil=True, error_model="numpy")
def pairwise_sum(a: NDArray[np.float64], start: int, n: int) -> float:
    """``sum a[start:start + n]`` in the order of numpy's ``sum`` of a contiguous vector:
    fewer than 8 terms one after the other; up to 128 with eight accumulators, combined
    pairwise, then the rest; more split at half (rounded down to a multiple of 8), the two
    halves summed so and added.

    The splitting runs on an explicit stack: numba's cache cannot hold a recursive function
    (a cached recursive kernel crashed the process that loaded it).
    """
    if n <= 128:
        return _block_sum(a, start, n)
    depth = 3 * 64  # each split halves n: far more than any n needs
    starts = np.empty(depth, dtype=np.int64)
    sizes = np.empty(depth, dtype=np.int64)
    combine = np.empty(depth, dtype=np.bool_)
    values = np.empty(depth)
    n_values = 0
    starts[0], sizes[0], combine[0] = start, n, False
    top = 1
    while top > 0:
        top -= 1
        s, k, join = starts[top], sizes[top], combine[top]
        if join:  # both halves are summed: left + right
            n_values -= 1
            values[n_values - 1] = values[n_values - 1] + values[n_values]
        elif k <= 128:
            values[n_values] = _block_sum(a, s, k)
            n_values += 1
        else:
            half = k // 2
            half -= half % 8
            starts[top], sizes[top], combine[top] = s, k, True
            starts[top + 1], sizes[top + 1], combine[top + 1] = s + half, k - half, False
            starts[top + 2], sizes[top + 2], combine[top + 2] = s, half, False
            top += 3
    return values[0]


@njit(cache=True, nogil=True, error_model="numpy")
def peak_mean_wrist_speed(p: NDArray[np.float64], dt: float) -> float:
    """``peak_mean_speed(wrist_speed(p, dt))`` of :mod:`pcaimit.human_likeness`, the same
    operations bit for bit: the offspring's human-likeness guard
    (``EvolutionConfig.peak_mean_tolerance``), checked at every improving evaluation.

    Args:
        p: one augmented trajectory, ``(n_steps >= 3, >= 3)``, [m] in the first three columns.
        dt: sampling period in [s].

    Returns:
        peak over trapezoidal mean of the wrist speed (dimensionless).
    """
    n = p.shape[0]
    d = time_derivative(np.ascontiguousarray(p[:, :3]), dt)
    speed = np.empty(n)
    for t in range(n):
        speed[t] = np.sqrt((d[t, 0] * d[t, 0] + d[t, 1] * d[t, 1]) + d[t, 2] * d[t, 2])
    halves = np.empty(n - 1)
    for t in range(n - 1):
        halves[t] = 0.5 * (speed[t + 1] + speed[t])
    mean = (0.0 + pairwise_sum(halves, 0, n - 1)) / (n - 1)
    return speed.max() / mean
