"""Compiled (numba) inverse dynamics with the adjoint of Eq. 3.4's integrand, for the gradient.

For a serial chain of revolute joints, in world (arm base frame) coordinates with spatial
vectors ``motion = (w, v)`` (angular, linear at the origin) and ``force = (n, f)``, the
recursive Newton-Euler algorithm (Eq. 3.3) at one sample is::

    s_i = (z_i, o_i x z_i)                     joint i's axis (direction z_i through o_i)
    V_i = V_{i-1} + s_i qd_i,    A_i = A_{i-1} + s_i qdd_i + (V_i x s_i) qd_i,   A_{-1} = (0, -g)
    f_i = I_i A_i + V_i x* I_i V_i,   F_i = f_i + F_{i+1},   tau_i = s_i . F_i

(``x`` and ``x*`` the spatial cross products, ``I_i`` body i's spatial inertia). The
gradient of the torque cost needs only the vector-Jacobian products
``G_x = (dtau/dx)^T g`` with ``g_t = w_t dt tau_t`` (:mod:`pcaimit.robot.torque_cost`),
not the full ``dtau/dq``, ``dtau/dv``, ``dtau/da`` matrices Pinocchio's
``computeRNEADerivatives`` returns. With ``Fb_k = sum_{i <= k} g_i s_i`` and the derivatives
of world-frame quantities under joint ``j`` (``ds_i/dq_j = s_j x s_i``,
``dI_i/dq_j = s_j x* I_i - I_i s_j x`` for the bodies after ``j``), the products collapse to
suffix sums over the bodies ``k >= j`` (``y = I Fb``, ``h = I V``, ``m = V x Fb``,
``z = Fb x* h``)::

    G_a[j] = s_j . sum y_k
    G_v[j] = s_j . (sum V_k x* y_k - 2 V_j x* sum y_k - sum z_k - sum I_k m_k)
    G_q[j] = s_j . (sum [-Fb_k x* I_k A_k - V_k x* z_k + m_k x* h_k] - A_j x* sum y_k
                    - V_j x* (sum V_k x* y_k - V_j x* sum y_k) + V_j x* (sum z_k + sum I_k m_k)
                    + sum_{i > j} g_i s_i x* F_i)

O(n) per sample instead of O(n^2), and no Python call per sample. Tests check ``tau`` and
the three products against Pinocchio's ``rnea`` and ``computeRNEADerivatives`` to 1e-10.

Layout: the samples are independent, the recursions run along the chain. So the kernel
keeps every spatial quantity of every body for all samples at once, ``X[body, component,
sample]``, and runs each step of the recursion as a loop over the samples, innermost and
contiguous, which LLVM can compile to 4-wide vector instructions (AVX2). The floating-point
operations of each sample are those of the sample-by-sample form this replaced, in the same
order, so the numbers are the same bit for bit (the evolution's databases did not change);
the joint's pose is :func:`pcaimit.robot.ik_kernels.compose_joint_pose` written out per
sample, and must stay the same formula in the same order;
the torque cost and its gradient of a 201-step trajectory take 0.75-0.80 of the time they
took (0.39-0.75 against 0.52-0.93 ms, interleaved in one process on a loaded 2-core
machine, three runs).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["cost_gradient", "rnea_adjoint", "time_derivative", "trajectory_derivatives"]


@njit(cache=True)
def time_derivative(y: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """``numpy.gradient(y, dt, axis=0, edge_order=2)`` of ``y`` ``(n_steps, k)``, the same
    operations (bit for bit; :func:`pcaimit.derivative.derivative`)."""
    n, k = y.shape
    out = np.empty((n, k))
    two_dt = 2.0 * dt
    for i in range(1, n - 1):
        for j in range(k):
            out[i, j] = (y[i + 1, j] - y[i - 1, j]) / two_dt
    a0, b0, c0 = -1.5 / dt, 2.0 / dt, -0.5 / dt
    a1, b1, c1 = 0.5 / dt, -2.0 / dt, 1.5 / dt
    for j in range(k):
        out[0, j] = a0 * y[0, j] + b0 * y[1, j] + c0 * y[2, j]
        out[n - 1, j] = a1 * y[n - 3, j] + b1 * y[n - 2, j] + c1 * y[n - 1, j]
    return out


@njit(cache=True, nogil=True)
def trajectory_derivatives(
    q: NDArray[np.float64], dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Velocities and accelerations of ``q`` (n_steps, n) as
    :func:`pcaimit.robot.inverse_dynamics.trajectory_derivatives` computes them."""
    v = time_derivative(q, dt)
    return v, time_derivative(v, dt)


@njit(cache=True, nogil=True)
def _mxm(a: NDArray[np.float64], b: NDArray[np.float64], out: NDArray[np.float64], T: int) -> None:
    """Motion cross motion per sample: ``(a_w x b_w, a_w x b_v + a_v x b_w)``; each
    argument ``(6, T)``."""
    for t in range(T):
        a0, a1, a2, a3, a4, a5 = a[0, t], a[1, t], a[2, t], a[3, t], a[4, t], a[5, t]
        b0, b1, b2, b3, b4, b5 = b[0, t], b[1, t], b[2, t], b[3, t], b[4, t], b[5, t]
        out[0, t] = a1 * b2 - a2 * b1
        out[1, t] = a2 * b0 - a0 * b2
        out[2, t] = a0 * b1 - a1 * b0
        out[3, t] = a1 * b5 - a2 * b4 + a4 * b2 - a5 * b1
        out[4, t] = a2 * b3 - a0 * b5 + a5 * b0 - a3 * b2
        out[5, t] = a0 * b4 - a1 * b3 + a3 * b1 - a4 * b0


@njit(cache=True, nogil=True)
def _mxf(m: NDArray[np.float64], f: NDArray[np.float64], out: NDArray[np.float64], T: int) -> None:
    """Motion cross force per sample: ``(m_w x f_n + m_v x f_f, m_w x f_f)``; each ``(6, T)``."""
    for t in range(T):
        m0, m1, m2, m3, m4, m5 = m[0, t], m[1, t], m[2, t], m[3, t], m[4, t], m[5, t]
        f0, f1, f2, f3, f4, f5 = f[0, t], f[1, t], f[2, t], f[3, t], f[4, t], f[5, t]
        out[0, t] = m1 * f2 - m2 * f1 + m4 * f5 - m5 * f4
        out[1, t] = m2 * f0 - m0 * f2 + m5 * f3 - m3 * f5
        out[2, t] = m0 * f1 - m1 * f0 + m3 * f4 - m4 * f3
        out[3, t] = m1 * f5 - m2 * f4
        out[4, t] = m2 * f3 - m0 * f5
        out[5, t] = m0 * f4 - m1 * f3


@njit(cache=True, nogil=True)
def _dot6(a: NDArray[np.float64], b: NDArray[np.float64], out: NDArray[np.float64], T: int) -> None:
    """``out[t] = a[:, t] . b[:, t]`` (six terms, summed in order); ``a``, ``b`` ``(6, T)``."""
    for t in range(T):
        out[t] = (
            a[0, t] * b[0, t]
            + a[1, t] * b[1, t]
            + a[2, t] * b[2, t]
            + a[3, t] * b[3, t]
            + a[4, t] * b[4, t]
            + a[5, t] * b[5, t]
        )


@njit(cache=True, nogil=True)
def _inertia(
    mass: float,
    c: NDArray[np.float64],
    ic: NDArray[np.float64],
    m: NDArray[np.float64],
    out: NDArray[np.float64],
    T: int,
) -> None:
    """Spatial inertia times motion per sample: ``(Ic w + c x p, p)``, ``p = mass (v + w x c)``,
    with the centre of mass ``c`` ``(3, T)`` [m] and rotational inertia ``ic`` ``(9, T)``
    (row-major 3 x 3) [kg m^2] in world coordinates; ``m``, ``out`` ``(6, T)``."""
    for t in range(T):
        m0, m1, m2, m3, m4, m5 = m[0, t], m[1, t], m[2, t], m[3, t], m[4, t], m[5, t]
        c0, c1, c2 = c[0, t], c[1, t], c[2, t]
        p0 = mass * (m3 + m1 * c2 - m2 * c1)
        p1 = mass * (m4 + m2 * c0 - m0 * c2)
        p2 = mass * (m5 + m0 * c1 - m1 * c0)
        out[0, t] = ic[0, t] * m0 + ic[1, t] * m1 + ic[2, t] * m2 + c1 * p2 - c2 * p1
        out[1, t] = ic[3, t] * m0 + ic[4, t] * m1 + ic[5, t] * m2 + c2 * p0 - c0 * p2
        out[2, t] = ic[6, t] * m0 + ic[7, t] * m1 + ic[8, t] * m2 + c0 * p1 - c1 * p0
        out[3, t] = p0
        out[4, t] = p1
        out[5, t] = p2


@njit(cache=True, nogil=True)
def rnea_adjoint(
    q: NDArray[np.float64],
    v: NDArray[np.float64],
    a: NDArray[np.float64],
    weights: NDArray[np.float64],
    axes: NDArray[np.float64],
    origins: NDArray[np.float64],
    mass: NDArray[np.float64],
    com0: NDArray[np.float64],
    inertia0: NDArray[np.float64],
    gravity: NDArray[np.float64],
    armature: NDArray[np.float64],
    adjoint: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Torques and ``(dtau/dx)^T g`` for ``x = q, v, a`` along a trajectory (module doc).

    Args:
        q, v, a: joint angles [rad], velocities [rad/s], accelerations [rad/s^2],
            each ``(n_steps, n)``.
        weights: ``w_t dt`` [s] of ``g_t = w_t dt tau_t``, shape ``(n_steps,)``.
        axes, origins: joint axes and points on them at ``q = 0``, ``(n, 3)``.
        mass: body masses [kg], ``(n,)``.
        com0: centres of mass at ``q = 0`` [m], ``(n, 3)``.
        inertia0: rotational inertias about them at ``q = 0`` [kg m^2], ``(n, 3, 3)``.
        gravity: gravity [m/s^2], ``(3,)``.
        armature: rotor inertias added to the joint torques [kg m^2], ``(n,)``.
        adjoint: also compute the products (else they are left uninitialised).

    Returns:
        ``(tau, G_q, G_v, G_a)``, each ``(n_steps, n)``.
    """
    n_steps, n = q.shape
    T = n_steps
    tau = np.empty((n_steps, n))
    gq = np.empty((n_steps, n))
    gv = np.empty((n_steps, n))
    ga = np.empty((n_steps, n))
    S = np.empty((n, 6, T))
    V = np.empty((n, 6, T))
    A = np.empty((n, 6, T))
    H = np.empty((n, 6, T))
    F = np.empty((n, 6, T))
    FB = np.empty((n, 6, T))
    com = np.empty((n, 3, T))
    ic = np.empty((n, 9, T))
    ra = np.empty((9, T))
    ta = np.empty((3, T))
    sn = np.empty(T)
    cs = np.empty(T)
    w1 = np.empty((6, T))
    w2 = np.empty((6, T))
    w3 = np.empty((6, T))
    sP = np.zeros((6, T))
    sY = np.zeros((6, T))
    sVY = np.zeros((6, T))
    sZI = np.zeros((6, T))
    sF = np.zeros((6, T))
    acc = np.empty((6, T))
    gt = np.empty(T)
    dots = np.empty(T)
    # kinematics: joint axes and body inertias in world coordinates, the chain's pose
    # (ra row-major 3 x 3, ta) accumulated joint by joint for every sample
    for t in range(T):
        for k in range(9):
            ra[k, t] = 0.0
        ra[0, t] = 1.0
        ra[4, t] = 1.0
        ra[8, t] = 1.0
        ta[0, t] = 0.0
        ta[1, t] = 0.0
        ta[2, t] = 0.0
    for i in range(n):
        b0, b1, b2 = axes[i, 0], axes[i, 1], axes[i, 2]
        o0, o1, o2 = origins[i, 0], origins[i, 1], origins[i, 2]
        cm0, cm1, cm2 = com0[i, 0], com0[i, 1], com0[i, 2]
        i0 = inertia0[i]
        for t in range(T):
            sn[t] = math.sin(q[t, i])
            cs[t] = math.cos(q[t, i])
        Si = S[i]
        ci = com[i]
        ii = ic[i]
        for t in range(T):
            r00, r01, r02 = ra[0, t], ra[1, t], ra[2, t]
            r10, r11, r12 = ra[3, t], ra[4, t], ra[5, t]
            r20, r21, r22 = ra[6, t], ra[7, t], ra[8, t]
            t0, t1, t2 = ta[0, t], ta[1, t], ta[2, t]
            z0 = r00 * b0 + r01 * b1 + r02 * b2
            z1 = r10 * b0 + r11 * b1 + r12 * b2
            z2 = r20 * b0 + r21 * b1 + r22 * b2
            p0 = r00 * o0 + r01 * o1 + r02 * o2 + t0
            p1 = r10 * o0 + r11 * o1 + r12 * o2 + t1
            p2 = r20 * o0 + r21 * o1 + r22 * o2 + t2
            Si[0, t], Si[1, t], Si[2, t] = z0, z1, z2
            Si[3, t] = p1 * z2 - p2 * z1
            Si[4, t] = p2 * z0 - p0 * z2
            Si[5, t] = p0 * z1 - p1 * z0
            # G_acc * G_i (ik_kernels.compose_joint_pose, kinematics.ChainGeometry.pose)
            ax, ay, az = b0, b1, b2
            s, c = sn[t], cs[t]
            vv = 1.0 - c
            q00 = 1.0 + vv * (-(az * az) - ay * ay)
            q01 = s * -az + vv * (ay * ax)
            q02 = s * ay + vv * (az * ax)
            q10 = s * az + vv * (ax * ay)
            q11 = 1.0 + vv * (-(az * az) - ax * ax)
            q12 = s * -ax + vv * (az * ay)
            q20 = s * -ay + vv * (ax * az)
            q21 = s * ax + vv * (ay * az)
            q22 = 1.0 + vv * (-(ay * ay) - ax * ax)
            d0 = o0 - (q00 * o0 + q01 * o1 + q02 * o2)
            d1 = o1 - (q10 * o0 + q11 * o1 + q12 * o2)
            d2 = o2 - (q20 * o0 + q21 * o1 + q22 * o2)
            t0 += r00 * d0 + r01 * d1 + r02 * d2
            t1 += r10 * d0 + r11 * d1 + r12 * d2
            t2 += r20 * d0 + r21 * d1 + r22 * d2
            n00 = r00 * q00 + r01 * q10 + r02 * q20
            n01 = r00 * q01 + r01 * q11 + r02 * q21
            n02 = r00 * q02 + r01 * q12 + r02 * q22
            n10 = r10 * q00 + r11 * q10 + r12 * q20
            n11 = r10 * q01 + r11 * q11 + r12 * q21
            n12 = r10 * q02 + r11 * q12 + r12 * q22
            n20 = r20 * q00 + r21 * q10 + r22 * q20
            n21 = r20 * q01 + r21 * q11 + r22 * q21
            n22 = r20 * q02 + r21 * q12 + r22 * q22
            ra[0, t], ra[1, t], ra[2, t] = n00, n01, n02
            ra[3, t], ra[4, t], ra[5, t] = n10, n11, n12
            ra[6, t], ra[7, t], ra[8, t] = n20, n21, n22
            ta[0, t], ta[1, t], ta[2, t] = t0, t1, t2
            ci[0, t] = n00 * cm0 + n01 * cm1 + n02 * cm2 + t0
            ci[1, t] = n10 * cm0 + n11 * cm1 + n12 * cm2 + t1
            ci[2, t] = n20 * cm0 + n21 * cm1 + n22 * cm2 + t2
            # R I0 R^T
            m00 = n00 * i0[0, 0] + n01 * i0[1, 0] + n02 * i0[2, 0]
            m01 = n00 * i0[0, 1] + n01 * i0[1, 1] + n02 * i0[2, 1]
            m02 = n00 * i0[0, 2] + n01 * i0[1, 2] + n02 * i0[2, 2]
            m10 = n10 * i0[0, 0] + n11 * i0[1, 0] + n12 * i0[2, 0]
            m11 = n10 * i0[0, 1] + n11 * i0[1, 1] + n12 * i0[2, 1]
            m12 = n10 * i0[0, 2] + n11 * i0[1, 2] + n12 * i0[2, 2]
            m20 = n20 * i0[0, 0] + n21 * i0[1, 0] + n22 * i0[2, 0]
            m21 = n20 * i0[0, 1] + n21 * i0[1, 1] + n22 * i0[2, 1]
            m22 = n20 * i0[0, 2] + n21 * i0[1, 2] + n22 * i0[2, 2]
            ii[0, t] = m00 * n00 + m01 * n01 + m02 * n02
            ii[1, t] = m00 * n10 + m01 * n11 + m02 * n12
            ii[2, t] = m00 * n20 + m01 * n21 + m02 * n22
            ii[3, t] = m10 * n00 + m11 * n01 + m12 * n02
            ii[4, t] = m10 * n10 + m11 * n11 + m12 * n12
            ii[5, t] = m10 * n20 + m11 * n21 + m12 * n22
            ii[6, t] = m20 * n00 + m21 * n01 + m22 * n02
            ii[7, t] = m20 * n10 + m21 * n11 + m22 * n12
            ii[8, t] = m20 * n20 + m21 * n21 + m22 * n22
    # forward pass: velocities, accelerations, body forces
    for i in range(n):
        Si, Vi, Ai = S[i], V[i], A[i]
        for k in range(6):
            for t in range(T):
                prev_v = V[i - 1, k, t] if i > 0 else 0.0
                Vi[k, t] = prev_v + Si[k, t] * v[t, i]
        _mxm(Vi, Si, w1, T)
        for k in range(6):
            g = 0.0 if k < 3 else -gravity[k - 3]
            for t in range(T):
                prev_a = A[i - 1, k, t] if i > 0 else g
                Ai[k, t] = prev_a + Si[k, t] * a[t, i] + w1[k, t] * v[t, i]
        _inertia(mass[i], com[i], ic[i], Vi, H[i], T)
        _inertia(mass[i], com[i], ic[i], Ai, w2, T)
        _mxf(Vi, H[i], w3, T)
        Fi = F[i]
        for k in range(6):
            for t in range(T):
                Fi[k, t] = w2[k, t] + w3[k, t]
    # backward pass: joint torques
    for i in range(n - 1, -1, -1):
        Fi, Si = F[i], S[i]
        if i < n - 1:
            for k in range(6):
                for t in range(T):
                    Fi[k, t] += F[i + 1, k, t]
        _dot6(Si, Fi, dots, T)
        for t in range(T):
            tau[t, i] = dots[t] + armature[i] * a[t, i]
    if not adjoint:
        return tau, gq, gv, ga
    # adjoint: Fb_k = sum_{i <= k} g_i s_i, then the suffix sums over the bodies j, descending
    for i in range(n):
        Si, FBi = S[i], FB[i]
        for t in range(T):
            gt[t] = weights[t] * tau[t, i]
        for k in range(6):
            for t in range(T):
                prev = FB[i - 1, k, t] if i > 0 else 0.0
                FBi[k, t] = prev + gt[t] * Si[k, t]
    for j in range(n - 1, -1, -1):
        Vj, Aj, Hj, FBj, s = V[j], A[j], H[j], FB[j], S[j]
        _inertia(mass[j], com[j], ic[j], Aj, w1, T)
        _mxf(FBj, w1, w2, T)
        for k in range(6):
            for t in range(T):
                sP[k, t] -= w2[k, t]
        _mxf(FBj, Hj, w2, T)
        _mxf(Vj, w2, w3, T)
        for k in range(6):
            for t in range(T):
                sP[k, t] -= w3[k, t]
                sZI[k, t] += w2[k, t]
        _mxm(Vj, FBj, w1, T)
        _mxf(w1, Hj, w2, T)
        for k in range(6):
            for t in range(T):
                sP[k, t] += w2[k, t]
        _inertia(mass[j], com[j], ic[j], w1, w2, T)
        for k in range(6):
            for t in range(T):
                sZI[k, t] += w2[k, t]
        _inertia(mass[j], com[j], ic[j], FBj, w1, T)
        _mxf(Vj, w1, w2, T)
        for k in range(6):
            for t in range(T):
                sY[k, t] += w1[k, t]
                sVY[k, t] += w2[k, t]
        arm_j = armature[j]
        _dot6(s, sY, dots, T)
        for t in range(T):
            ga[t, j] = dots[t] + arm_j * weights[t] * tau[t, j]
        _mxf(Vj, sY, w1, T)
        for k in range(6):
            for t in range(T):
                acc[k, t] = sVY[k, t] - 2.0 * w1[k, t] - sZI[k, t]
        _dot6(s, acc, dots, T)
        for t in range(T):
            gv[t, j] = dots[t]
        _mxf(Aj, sY, w2, T)
        for k in range(6):
            for t in range(T):
                acc[k, t] = sVY[k, t] - w1[k, t]
        _mxf(Vj, acc, w3, T)
        _mxf(Vj, sZI, w1, T)
        for k in range(6):
            for t in range(T):
                acc[k, t] = sP[k, t] - w2[k, t] - w3[k, t] + w1[k, t] + sF[k, t]
        _dot6(s, acc, dots, T)
        for t in range(T):
            gq[t, j] = dots[t]
        _mxf(s, F[j], w1, T)
        for t in range(T):
            gt[t] = weights[t] * tau[t, j]
        for k in range(6):
            for t in range(T):
                sF[k, t] += gt[t] * w1[k, t]
    return tau, gq, gv, ga


@njit(cache=True)
def _derivative_transpose(x: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """``inverse_dynamics.derivative_transpose``: ``D^T x`` from the stencil."""
    n, k = x.shape
    out = np.zeros((n, k))
    h = 1.0 / (2.0 * dt)
    for i in range(1, n - 1):
        for j in range(k):
            inner = x[i, j] * h
            out[i + 1, j] += inner
            out[i - 1, j] -= inner
    for j in range(k):
        first, last = x[0, j] / dt, x[n - 1, j] / dt
        out[0, j] += -1.5 * first
        out[1, j] += 2.0 * first
        out[2, j] += -0.5 * first
        out[n - 3, j] += 0.5 * last
        out[n - 2, j] += -2.0 * last
        out[n - 1, j] += 1.5 * last
    return out


@njit(cache=True, nogil=True)
def cost_gradient(
    q: NDArray[np.float64],
    dt: float,
    weights: NDArray[np.float64],
    axes: NDArray[np.float64],
    origins: NDArray[np.float64],
    mass: NDArray[np.float64],
    com0: NDArray[np.float64],
    inertia0: NDArray[np.float64],
    gravity: NDArray[np.float64],
    armature: NDArray[np.float64],
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """Eq. 3.4 of a trajectory with its gradient in one call (``torque_cost_gradient``).

    Returns:
        ``(f, df/dQ (n_steps, n), tau (n_steps, n))`` with
        ``df/dQ = G_q + D^T (G_v + D^T G_a)``.
    """
    v, a = trajectory_derivatives(q, dt)
    tau, g_q, g_v, g_a = rnea_adjoint(
        q, v, a, weights, axes, origins, mass, com0, inertia0, gravity, armature, True
    )
    inner = g_v + _derivative_transpose(g_a, dt)
    gradient = g_q + _derivative_transpose(inner, dt)
    n_steps, n = tau.shape
    value = 0.0
    for t in range(n_steps):
        sq = 0.0
        for j in range(n):
            sq += tau[t, j] * tau[t, j]
        value += weights[t] * sq
    return 0.5 * value, gradient, tau
