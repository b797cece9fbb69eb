"""Compiled (numba) kernels of the closed-form IK and the inverse augmented Jacobian.

Scalar, frame-by-frame versions of :meth:`pcaimit.robot.inverse_kinematics.GeometricIK.solve`
and :func:`pcaimit.robot.augmented_jacobian.inverse_augmented_jacobian`: the same formulas,
the same tolerances, the same branch rules, in the same order of floating-point operations
where that is cheap (tests check agreement with the numpy path and with Pinocchio's forward
kinematics to 1e-10). On a 201-step trajectory the numpy path makes some 150 small array
operations, so it is bound by their call overhead; here each frame is a few hundred
floating-point operations.

The kernels use numpy's error model (``error_model="numpy"``): a division by zero gives inf
or NaN instead of raising, so numba drops its zero check before every division (every
divisor here is guarded or a non-zero length of the arm). The numbers are bit-identical and
the IK of a 201-step trajectory 20 % faster (175 -> 140 us on a 2-core machine).

This module imports numba (compiled on first use and cached on disk, ``cache=True``); the
rest of pcaimit reaches it through :mod:`pcaimit.robot.compiled_kernels`, which decides
whether to use it at all.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["compose_joint_pose", "geometric_ik", "inverse_augmented_jacobian_kernel"]

_TWO_PI = 2.0 * math.pi
# mirrors of the numpy path's constants (passed in from there would cost a call each)
_OK, _TOO_FAR, _TOO_CLOSE, _JOINT_LIMIT = 0, 1, 2, 3


@njit(cache=True, error_model="numpy")
def compose_joint_pose(
    ra: NDArray[np.float64],
    ta: NDArray[np.float64],
    ri: NDArray[np.float64],
    axis: NDArray[np.float64],
    origin: NDArray[np.float64],
    angle: float,
) -> None:
    """``G_acc <- G_acc G_i``: the chain pose ``(ra, ta)`` (rotation ``(3, 3)``, translation
    ``(3,)``, updated in place) followed by a rotation by ``angle`` [rad] about the unit
    ``axis`` through ``origin`` [m] (:meth:`pcaimit.robot.kinematics.ChainGeometry.pose`);
    ``ri`` ``(3, 3)`` is scratch space and holds the joint's rotation afterwards."""
    ax, ay, az = axis[0], axis[1], axis[2]
    s, c = math.sin(angle), math.cos(angle)
    v = 1.0 - c
    ri[0, 0] = 1.0 + v * (-(az * az) - ay * ay)
    ri[0, 1] = s * -az + v * (ay * ax)
    ri[0, 2] = s * ay + v * (az * ax)
    ri[1, 0] = s * az + v * (ax * ay)
    ri[1, 1] = 1.0 + v * (-(az * az) - ax * ax)
    ri[1, 2] = s * -ax + v * (az * ay)
    ri[2, 0] = s * -ay + v * (ax * az)
    ri[2, 1] = s * ax + v * (ay * az)
    ri[2, 2] = 1.0 + v * (-(ay * ay) - ax * ax)
    o = origin
    d0 = o[0] - (ri[0, 0] * o[0] + ri[0, 1] * o[1] + ri[0, 2] * o[2])
    d1 = o[1] - (ri[1, 0] * o[0] + ri[1, 1] * o[1] + ri[1, 2] * o[2])
    d2 = o[2] - (ri[2, 0] * o[0] + ri[2, 1] * o[1] + ri[2, 2] * o[2])
    for r in range(3):
        ta[r] += ra[r, 0] * d0 + ra[r, 1] * d1 + ra[r, 2] * d2
    for r in range(3):
        x0, x1, x2 = ra[r, 0], ra[r, 1], ra[r, 2]
        for m in range(3):
            ra[r, m] = x0 * ri[0, m] + x1 * ri[1, m] + x2 * ri[2, m]


@njit(cache=True, error_model="numpy")
def _wrap(q: float, lo: float, hi: float, tol: float) -> tuple[float, bool, float]:
    """Scalar ``_wrap_into``: ``(clipped, ok, representative)``."""
    w = q + _TWO_PI if q < lo - tol else q
    w = w - _TWO_PI if w > hi + tol else w
    ok = (w >= lo - tol) and (w <= hi + tol)
    clipped = min(max(w, lo), hi)
    if not ok:
        if abs(w - clipped) > abs(q - min(max(q, lo), hi)):
            w = q
    return clipped, ok, w


@njit(cache=True, error_model="numpy")
def _angle_about(
    k0: float,
    k1: float,
    k2: float,
    x0: float,
    x1: float,
    x2: float,
    y0: float,
    y1: float,
    y2: float,
    check: bool,
    fallback: float,
) -> tuple[float, float, float]:
    """Paden-Kahan subproblem 1 (``paden_kahan.angle_about_axis``).

    Returns:
        ``(t, cos t, sin t)``; the cosine and sine from the atan2 arguments (normalised)
        rather than by two more trigonometric calls.
    """
    ax = k0 * x0 + k1 * x1 + k2 * x2
    xp0, xp1, xp2 = x0 - k0 * ax, x1 - k1 * ax, x2 - k2 * ax
    ay = k0 * y0 + k1 * y1 + k2 * y2
    yp0, yp1, yp2 = y0 - k0 * ay, y1 - k1 * ay, y2 - k2 * ay
    c0 = k1 * xp2 - k2 * xp1
    c1 = k2 * xp0 - k0 * xp2
    c2 = k0 * xp1 - k1 * xp0
    sin_t = c0 * yp0 + c1 * yp1 + c2 * yp2
    cos_t = xp0 * yp0 + xp1 * yp1 + xp2 * yp2
    if check:
        tol = 1e-24  # paden_kahan.DEGENERATE_NORM ** 2
        if (xp0 * xp0 + xp1 * xp1 + xp2 * xp2 < tol) or (yp0 * yp0 + yp1 * yp1 + yp2 * yp2 < tol):
            return fallback, math.cos(fallback), math.sin(fallback)
    norm = math.sqrt(sin_t * sin_t + cos_t * cos_t)
    if norm == 0.0:
        return 0.0, 1.0, 0.0  # atan2(0, 0)
    return math.atan2(sin_t, cos_t), cos_t / norm, sin_t / norm


@njit(cache=True, error_model="numpy")
def _rotate(
    k: NDArray[np.float64], cos_t: float, sin_t: float, v0: float, v1: float, v2: float
) -> tuple[float, float, float]:
    """Rodrigues ``Rot(k, t) v`` (``paden_kahan.rotate``)."""
    kv0 = k[1] * v2 - k[2] * v1
    kv1 = k[2] * v0 - k[0] * v2
    kv2 = k[0] * v1 - k[1] * v0
    along = (1.0 - cos_t) * (k[0] * v0 + k[1] * v1 + k[2] * v2)
    return (
        v0 * cos_t + kv0 * sin_t + k[0] * along,
        v1 * cos_t + kv1 * sin_t + k[1] * along,
        v2 * cos_t + kv2 * sin_t + k[2] * along,
    )


@njit(cache=True, error_model="numpy")
def _shoulder(
    q3: float,
    x: float,
    y: float,
    z: float,
    q_e: float,
    r: float,
    fallback0: float,
    axes: NDArray[np.float64],
    elbow: NDArray[np.float64],
    v_w: NDArray[np.float64],
    x_perp: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    bend_sign: float,
    straight_tol: float,
    limit_tol: float,
    clipped: NDArray[np.float64],
    within: NDArray[np.bool_],
    raw: NDArray[np.float64],
    feasible: NDArray[np.bool_],
) -> None:
    """Both shoulder branches for one frame (``GeometricIK._shoulder_branches``).

    Writes ``clipped``, ``within``, ``raw`` (each ``(2, 3)``) and ``feasible`` ``(2,)``.
    """
    b3 = axes[3]
    kv0 = b3[1] * v_w[2] - b3[2] * v_w[1]
    kv1 = b3[2] * v_w[0] - b3[0] * v_w[2]
    kv2 = b3[0] * v_w[1] - b3[1] * v_w[0]
    along = b3[0] * v_w[0] + b3[1] * v_w[1] + b3[2] * v_w[2]
    c3, s3 = math.cos(q3), math.sin(q3)
    w0 = elbow[0] + along * b3[0] + c3 * (v_w[0] - along * b3[0]) + s3 * kv0
    w1 = elbow[1] + along * b3[1] + c3 * (v_w[1] - along * b3[1]) + s3 * kv1
    w2 = elbow[2] + along * b3[2] + c3 * (v_w[2] - along * b3[2]) + s3 * kv2
    inv = 1.0 / math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    nb0, nb1, nb2 = w0 * inv, w1 * inv, w2 * inv
    e_n = elbow[0] * nb0 + elbow[1] * nb1 + elbow[2] * nb2
    db0, db1, db2 = elbow[0] - e_n * nb0, elbow[1] - e_n * nb1, elbow[2] - e_n * nb2
    norm_d = math.sqrt(db0 * db0 + db1 * db1 + db2 * db2)
    if norm_d < straight_tol:
        fb0 = b3[1] * nb2 - b3[2] * nb1
        fb1 = b3[2] * nb0 - b3[0] * nb2
        fb2 = b3[0] * nb1 - b3[1] * nb0
        fb_inv = bend_sign / math.sqrt(fb0 * fb0 + fb1 * fb1 + fb2 * fb2)
        db0, db1, db2 = fb0 * fb_inv, fb1 * fb_inv, fb2 * fb_inv
    else:
        inv_d = 1.0 / norm_d
        db0, db1, db2 = db0 * inv_d, db1 * inv_d, db2 * inv_d
    inv_r = 1.0 / (r if r > 1e-9 else 1.0)
    n0, n1, n2 = x * inv_r, y * inv_r, z * inv_r
    # downward reference (elbow_elevation.downward_reference, component form)
    u0, u1, u2 = n2 * n0, n2 * n1, n2 * n2 - 1.0
    norm_u = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if norm_u < 1e-9:  # elbow_elevation.VERTICAL_TOL
        u0, u1, u2 = (1.0 if n2 >= 0.0 else -1.0), 0.0, 0.0
    else:
        inv_u = 1.0 / norm_u
        u0, u1, u2 = u0 * inv_u, u1 * inv_u, u2 * inv_u
    cq, sq = math.cos(q_e), math.sin(q_e)
    nu0 = n1 * u2 - n2 * u1
    nu1 = n2 * u0 - n0 * u2
    nu2 = n0 * u1 - n1 * u0
    d0, d1, d2 = cq * u0 + sq * nu0, cq * u1 + sq * nu1, cq * u2 + sq * nu2
    nd0 = n1 * d2 - n2 * d1
    nd1 = n2 * d0 - n0 * d2
    nd2 = n0 * d1 - n1 * d0
    bd0 = nb1 * db2 - nb2 * db1
    bd1 = nb2 * db0 - nb0 * db2
    bd2 = nb0 * db1 - nb1 * db0

    # r_sh(b2): [n, d, n x d] [n_b, d_b, n_b x d_b]^T b2
    b0, b1, b2 = axes[0], axes[1], axes[2]
    f0 = b2[0] * nb0 + b2[1] * nb1 + b2[2] * nb2
    f1 = b2[0] * db0 + b2[1] * db1 + b2[2] * db2
    f2 = b2[0] * bd0 + b2[1] * bd1 + b2[2] * bd2
    q0_ = n0 * f0 + d0 * f1 + nd0 * f2
    q1_ = n1 * f0 + d1 * f1 + nd1 * f2
    q2_ = n2 * f0 + d2 * f1 + nd2 * f2
    # r_sh(x_perp)
    g0 = x_perp[0] * nb0 + x_perp[1] * nb1 + x_perp[2] * nb2
    g1 = x_perp[0] * db0 + x_perp[1] * db1 + x_perp[2] * db2
    g2 = x_perp[0] * bd0 + x_perp[1] * bd1 + x_perp[2] * bd2
    mx0 = n0 * g0 + d0 * g1 + nd0 * g2
    mx1 = n1 * g0 + d1 * g1 + nd1 * g2
    mx2 = n2 * g0 + d2 * g1 + nd2 * g2

    # subproblem 2: Rot(b0, t_a) Rot(b1, t_b) b2 = r_sh(b2) (paden_kahan.two_axis_angles)
    rho = b0[0] * b1[0] + b0[1] * b1[1] + b0[2] * b1[2]
    ab0 = b0[1] * b1[2] - b0[2] * b1[1]
    ab1 = b0[2] * b1[0] - b0[0] * b1[2]
    ab2 = b0[0] * b1[1] - b0[1] * b1[0]
    ab_sq = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
    qa = b0[0] * q0_ + b0[1] * q1_ + b0[2] * q2_
    pb = b1[0] * b2[0] + b1[1] * b2[1] + b1[2] * b2[2]
    alpha = (qa - rho * pb) / (1.0 - rho * rho)
    beta = (pb - rho * qa) / (1.0 - rho * rho)
    pp = b2[0] * b2[0] + b2[1] * b2[1] + b2[2] * b2[2]
    gamma_sq = (pp - alpha * alpha - beta * beta - 2.0 * rho * alpha * beta) / ab_sq
    gamma = math.sqrt(max(gamma_sq, 0.0))
    for branch in range(2):
        signed = gamma if branch == 0 else -gamma
        cc0 = b0[0] * alpha + b1[0] * beta + ab0 * signed
        cc1 = b0[1] * alpha + b1[1] * beta + ab1 * signed
        cc2 = b0[2] * alpha + b1[2] * beta + ab2 * signed
        t_b, cos_b, sin_b = _angle_about(
            b1[0], b1[1], b1[2], b2[0], b2[1], b2[2], cc0, cc1, cc2, False, 0.0
        )
        t_a, cos_a, sin_a = _angle_about(
            b0[0], b0[1], b0[2], cc0, cc1, cc2, q0_, q1_, q2_, True, fallback0
        )
        # subproblem 1 for the yaw: Rot(b1, -t_b) Rot(b0, -t_a) r_sh(x_perp) about b2
        m0, m1, m2 = _rotate(b0, cos_a, -sin_a, mx0, mx1, mx2)
        m0, m1, m2 = _rotate(b1, cos_b, -sin_b, m0, m1, m2)
        t_c = _angle_about(
            b2[0], b2[1], b2[2], x_perp[0], x_perp[1], x_perp[2], m0, m1, m2, False, 0.0
        )[0]
        all_in = True
        for j in range(3):
            angle = t_a if j == 0 else (t_b if j == 1 else t_c)
            c, ok, w = _wrap(angle, lower[j], upper[j], limit_tol)
            clipped[branch, j] = c
            within[branch, j] = ok
            raw[branch, j] = w
            all_in = all_in and ok
        feasible[branch] = all_in


@njit(cache=True, nogil=True, error_model="numpy")
def geometric_ik(
    p: NDArray[np.float64],
    ref: NDArray[np.float64],
    n_batch: int,
    n_steps: int,
    continuous: bool,
    per_frame: bool,
    axes: NDArray[np.float64],
    elbow: NDArray[np.float64],
    v_w: NDArray[np.float64],
    x_perp: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    wrist_angles: NDArray[np.float64],
    k: float,
    c: float,
    phi: float,
    r_min: float,
    r_max: float,
    bend_sign: float,
    straight_tol: float,
    limit_tol: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """:meth:`GeometricIK.solve` frame by frame.

    Args:
        p: ``(x, y, z, q_E)``, shape ``(n_batch * n_steps, 4)``, C-contiguous.
        ref: reference postures, ``(1, 7)`` (first frame, then continuity) or
            ``(n_batch * n_steps, 7)`` (per frame, no continuity).
        n_batch, n_steps: the trajectory layout of the rows of ``p``.
        continuous: follow the shoulder branch along ``n_steps``.
        per_frame: ``ref`` has one row per frame.
        axes .. wrist_angles, k .. bend_sign: the :class:`GeometricIK` constants.
        straight_tol: ``STRAIGHT_TOL * |elbow|`` in [m].
        limit_tol: ``LIMIT_TOL``.

    Returns:
        ``(q (N, 7), code (N,), joint (N,), value (N,))`` as in :class:`IKSolution`.
    """
    n = p.shape[0]
    q = np.empty((n, 7))
    code = np.zeros(n, dtype=np.int64)
    joint = np.full(n, -1, dtype=np.int64)
    value = np.empty(n)
    sh = np.empty((n, 2, 3))
    within = np.empty((n, 2, 3), dtype=np.bool_)
    raw = np.empty((n, 2, 3))
    feasible = np.empty((n, 2), dtype=np.bool_)
    alt_sh = np.empty((2, 3))
    alt_within = np.empty((2, 3), dtype=np.bool_)
    alt_raw = np.empty((2, 3))
    alt_feasible = np.empty(2, dtype=np.bool_)
    label = np.empty(n, dtype=np.int64)
    lo3, hi3 = lower[3], upper[3]
    for i in range(n):
        x, y, z, q_e = p[i, 0], p[i, 1], p[i, 2], p[i, 3]
        ri = ref[i] if per_frame else ref[0]
        r = math.sqrt(x * x + y * y + z * z)
        if r < 1e-9 or r < r_min - limit_tol:
            code[i] = _TOO_CLOSE
        elif r > r_max + limit_tol:
            code[i] = _TOO_FAR
        value[i] = r
        # 1. elbow, Eq. B.1 (generalised)
        arg = min(max((k - r * r) / c, -1.0), 1.0)
        if abs(arg) > 1.0 - 1e-13:
            arg = 1.0 if arg > 0.0 else -1.0
        half = math.acos(arg)
        side = 1.0 if np.mod(ri[3] - phi + math.pi, _TWO_PI) - math.pi >= 0.0 else -1.0
        first, ok_first, _ = _wrap(phi + side * half, lo3, hi3, limit_tol)
        q3 = first
        if not ok_first:
            second, ok_second, _ = _wrap(phi - side * half, lo3, hi3, limit_tol)
            if ok_second:
                q3 = second
            elif code[i] == _OK:
                code[i], joint[i], value[i] = _JOINT_LIMIT, 3, phi + side * half
        _shoulder(
            q3, x, y, z, q_e, r, ri[0], axes, elbow, v_w, x_perp, lower, upper,
            bend_sign, straight_tol, limit_tol, sh[i], within[i], raw[i], feasible[i],
        )  # fmt: skip
        # no shoulder branch within the limits: try the other elbow solution
        if code[i] == _OK and not (feasible[i, 0] or feasible[i, 1]):
            other, ok_other, _ = _wrap(phi - side * half, lo3, hi3, limit_tol)
            if ok_other and abs(other - q3) > 0.0:
                _shoulder(
                    other, x, y, z, q_e, r, ri[0], axes, elbow, v_w, x_perp, lower, upper,
                    bend_sign, straight_tol, limit_tol, alt_sh, alt_within, alt_raw,
                    alt_feasible,
                )  # fmt: skip
                if alt_feasible[0] or alt_feasible[1]:
                    q3 = other
                    sh[i, :, :] = alt_sh
                    within[i, :, :] = alt_within
                    raw[i, :, :] = alt_raw
                    feasible[i, :] = alt_feasible
        q[i, 3] = q3
        # branch nearest to the reference
        best = 0
        dist0 = 0.0
        dist1 = 0.0
        for j in range(3):
            dist0 += abs(raw[i, 0, j] - ri[j])
        for j in range(3):
            dist1 += abs(raw[i, 1, j] - ri[j])
        dist0 += 0.0 if feasible[i, 0] else 1e6
        dist1 += 0.0 if feasible[i, 1] else 1e6
        if dist1 < dist0:
            best = 1
        label[i] = best
    # continuity along the time axis
    if continuous and not per_frame and n_steps > 1:
        for b in range(n_batch):
            start = b * n_steps
            first_label = label[start]
            parity = 0
            for t in range(n_steps):
                i = start + t
                if t > 0:
                    same = 0.0
                    swapped = 0.0
                    for j in range(3):
                        same += abs(sh[i, 0, j] - sh[i - 1, 0, j])
                    for j in range(3):
                        swapped += abs(sh[i, 0, j] - sh[i - 1, 1, j])
                    if swapped < same:
                        parity += 1
                lab = (first_label + parity) % 2
                if not feasible[i, lab] and feasible[i, 1 - lab]:
                    lab = 1 - lab
                label[i] = lab
    for i in range(n):
        lab = label[i]
        bad = -1
        for j in range(3):
            q[i, j] = sh[i, lab, j]
            if bad < 0 and not within[i, lab, j]:
                bad = j
        if code[i] == _OK and bad >= 0:
            code[i], joint[i], value[i] = _JOINT_LIMIT, bad, raw[i, lab, bad]
        for j in range(3):
            q[i, 4 + j] = wrist_angles[j]
    return q, code, joint, value


@njit(cache=True, nogil=True, error_model="numpy")
def inverse_augmented_jacobian_kernel(
    q: NDArray[np.float64],
    axes: NDArray[np.float64],
    origins: NDArray[np.float64],
    elbow0: NDArray[np.float64],
    wrist0: NDArray[np.float64],
    elbow_parent: int,
    wrist_parent: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """``dq/dp`` with the wrist joints held, frame by frame (``inverse_augmented_jacobian``).

    For a shoulder at the base-frame origin (not carried by a joint). The ``q_E`` row uses
    the closed-form gradient of ``elbow_elevation_gradient``; where that function would
    switch to central differences (near a vertical shoulder-wrist line, on any frame of
    the trajectory) the kernel returns ``regular = False`` and the caller uses the numpy
    path.

    Args:
        q: joint trajectory, shape ``(n_steps, 7)`` in [rad].
        axes, origins: the chain's screw axes and points on them, ``(7, 3)``.
        elbow0, wrist0: the elbow and wrist at ``q = 0``, ``(3,)`` in [m].
        elbow_parent, wrist_parent: the joints (0..6) that carry them.

    Returns:
        ``(jinv (n_steps, 7, 4), ratio (n_steps,), regular)``: the inverse (wrist rows
        zero), ``|det J| / prod(column norms)`` for the singularity test, and whether the
        closed-form ``q_E`` gradient applied.
    """
    n_steps = q.shape[0]
    n_joints = max(max(elbow_parent, wrist_parent) + 1, 4)
    jinv = np.zeros((n_steps, 7, 4))
    ratio = np.empty(n_steps)
    rot = np.empty((n_joints, 3, 3))
    trans = np.empty((n_joints, 3))
    ri = np.empty((3, 3))
    ra = np.empty((3, 3))
    ta = np.empty(3)
    J = np.empty((4, 4))
    Je = np.empty((3, 4))
    A = np.empty((4, 4))
    inv = np.empty((4, 4))
    e = np.empty(3)
    w = np.empty(3)
    for t in range(n_steps):
        # chain pose: G_0 ... G_i (kinematics.ChainGeometry.pose)
        for r in range(3):
            ta[r] = 0.0
            for m in range(3):
                ra[r, m] = 1.0 if r == m else 0.0
        for i in range(n_joints):
            compose_joint_pose(ra, ta, ri, axes[i], origins[i], q[t, i])
            for r in range(3):
                trans[i, r] = ta[r]
                for m in range(3):
                    rot[i, r, m] = ra[r, m]
        for r in range(3):
            e[r] = (
                rot[elbow_parent, r, 0] * elbow0[0]
                + rot[elbow_parent, r, 1] * elbow0[1]
                + rot[elbow_parent, r, 2] * elbow0[2]
                + trans[elbow_parent, r]
            )
            w[r] = (
                rot[wrist_parent, r, 0] * wrist0[0]
                + rot[wrist_parent, r, 1] * wrist0[1]
                + rot[wrist_parent, r, 2] * wrist0[2]
                + trans[wrist_parent, r]
            )
        # position Jacobians, first four columns: a_i x (x - o_i)
        for i in range(4):
            if i == 0:
                a0, a1, a2 = axes[0, 0], axes[0, 1], axes[0, 2]
            else:
                b = axes[i]
                a0 = rot[i - 1, 0, 0] * b[0] + rot[i - 1, 0, 1] * b[1] + rot[i - 1, 0, 2] * b[2]
                a1 = rot[i - 1, 1, 0] * b[0] + rot[i - 1, 1, 1] * b[1] + rot[i - 1, 1, 2] * b[2]
                a2 = rot[i - 1, 2, 0] * b[0] + rot[i - 1, 2, 1] * b[1] + rot[i - 1, 2, 2] * b[2]
            c = origins[i]
            o0 = rot[i, 0, 0] * c[0] + rot[i, 0, 1] * c[1] + rot[i, 0, 2] * c[2] + trans[i, 0]
            o1 = rot[i, 1, 0] * c[0] + rot[i, 1, 1] * c[1] + rot[i, 1, 2] * c[2] + trans[i, 1]
            o2 = rot[i, 2, 0] * c[0] + rot[i, 2, 1] * c[1] + rot[i, 2, 2] * c[2] + trans[i, 2]
            if i <= wrist_parent:
                dx0, dx1, dx2 = w[0] - o0, w[1] - o1, w[2] - o2
                J[0, i] = a1 * dx2 - a2 * dx1
                J[1, i] = a2 * dx0 - a0 * dx2
                J[2, i] = a0 * dx1 - a1 * dx0
            else:
                J[0, i], J[1, i], J[2, i] = 0.0, 0.0, 0.0
            if i <= elbow_parent:
                dx0, dx1, dx2 = e[0] - o0, e[1] - o1, e[2] - o2
                Je[0, i] = a1 * dx2 - a2 * dx1
                Je[1, i] = a2 * dx0 - a0 * dx2
                Je[2, i] = a0 * dx1 - a1 * dx0
            else:
                Je[0, i], Je[1, i], Je[2, i] = 0.0, 0.0, 0.0
        # closed-form gradient of q_E (elbow_elevation.elbow_elevation_gradient), g = -z
        rho = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
        n0, n1, n2 = w[0] / rho, w[1] / rho, w[2] / rho
        gn = n2 * -1.0
        an = e[0] * n0 + e[1] * n1 + e[2] * n2
        nxg0, nxg1, nxg2 = -n1, n0, 0.0  # n x g
        N = e[0] * nxg0 + e[1] * nxg1 + e[2] * nxg2
        D = e[2] * -1.0 - gn * an
        S = N * N + D * D
        u_norm = math.sqrt(max(1.0 - gn * gn, 0.0))
        if not (u_norm > 1e-3 and S > 1e-12 * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])):
            return jinv, ratio, False
        ge0 = (D * nxg0 - N * (0.0 - gn * n0)) / S
        ge1 = (D * nxg1 - N * (0.0 - gn * n1)) / S
        ge2 = (D * nxg2 - N * (-1.0 - gn * n2)) / S
        gxa0, gxa1, gxa2 = e[1], -e[0], 0.0  # g x a
        dn0 = (D * gxa0 + N * (gn * e[0])) / S
        dn1 = (D * gxa1 + N * (gn * e[1])) / S
        dn2 = (D * gxa2 + N * (-an + gn * e[2])) / S
        dnn = dn0 * n0 + dn1 * n1 + dn2 * n2
        gw0, gw1, gw2 = (dn0 - dnn * n0) / rho, (dn1 - dnn * n1) / rho, (dn2 - dnn * n2) / rho
        for i in range(4):
            J[3, i] = (ge0 * Je[0, i] + ge1 * Je[1, i] + ge2 * Je[2, i]) + (
                gw0 * J[0, i] + gw1 * J[1, i] + gw2 * J[2, i]
            )
        # singularity test and inverse: Gauss-Jordan with partial pivoting
        scale = 1.0
        for i in range(4):
            scale *= math.sqrt(J[0, i] ** 2 + J[1, i] ** 2 + J[2, i] ** 2 + J[3, i] ** 2)
        for r in range(4):
            for m in range(4):
                A[r, m] = J[r, m]
                inv[r, m] = 1.0 if r == m else 0.0
        det = 1.0
        for col in range(4):
            piv = col
            for row in range(col + 1, 4):
                if abs(A[row, col]) > abs(A[piv, col]):
                    piv = row
            if piv != col:
                for m in range(4):
                    A[col, m], A[piv, m] = A[piv, m], A[col, m]
                    inv[col, m], inv[piv, m] = inv[piv, m], inv[col, m]
                det = -det
            pv = A[col, col]
            det *= pv
            if pv == 0.0:
                break
            for m in range(4):
                A[col, m] /= pv
                inv[col, m] /= pv
            for row in range(4):
                if row != col:
                    f = A[row, col]
                    if f != 0.0:
                        for m in range(4):
                            A[row, m] -= f * A[col, m]
                            inv[row, m] -= f * inv[col, m]
        ratio[t] = abs(det) / max(scale, 2.2250738585072014e-308)
        for r in range(4):
            for m in range(4):
                jinv[t, r, m] = inv[r, m]
    return jinv, ratio, True
