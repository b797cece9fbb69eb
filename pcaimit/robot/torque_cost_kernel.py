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
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from pcaimit.robot.ik_kernels import compose_joint_pose

__all__ = ["cost_gradient", "rnea_adjoint", "trajectory_derivatives"]


@njit(cache=True)
def _gradient(y: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """``numpy.gradient(y, dt, axis=0, edge_order=2)``, the same operations (bit for bit)."""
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
    v = _gradient(q, dt)
    return v, _gradient(v, dt)


@njit(cache=True)
def _mxm(a: NDArray[np.float64], b: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """Motion cross motion: ``(a_w x b_w, a_w x b_v + a_v x b_w)``."""
    w0 = a[1] * b[2] - a[2] * b[1]
    w1 = a[2] * b[0] - a[0] * b[2]
    w2 = a[0] * b[1] - a[1] * b[0]
    v0 = a[1] * b[5] - a[2] * b[4] + a[4] * b[2] - a[5] * b[1]
    v1 = a[2] * b[3] - a[0] * b[5] + a[5] * b[0] - a[3] * b[2]
    v2 = a[0] * b[4] - a[1] * b[3] + a[3] * b[1] - a[4] * b[0]
    out[0], out[1], out[2], out[3], out[4], out[5] = w0, w1, w2, v0, v1, v2


@njit(cache=True)
def _mxf(m: NDArray[np.float64], f: NDArray[np.float64], out: NDArray[np.float64]) -> None:
    """Motion cross force: ``(m_w x f_n + m_v x f_f, m_w x f_f)``."""
    n0 = m[1] * f[2] - m[2] * f[1] + m[4] * f[5] - m[5] * f[4]
    n1 = m[2] * f[0] - m[0] * f[2] + m[5] * f[3] - m[3] * f[5]
    n2 = m[0] * f[1] - m[1] * f[0] + m[3] * f[4] - m[4] * f[3]
    f0 = m[1] * f[5] - m[2] * f[4]
    f1 = m[2] * f[3] - m[0] * f[5]
    f2 = m[0] * f[4] - m[1] * f[3]
    out[0], out[1], out[2], out[3], out[4], out[5] = n0, n1, n2, f0, f1, f2


@njit(cache=True)
def _inertia(
    mass: float,
    c: NDArray[np.float64],
    ic: NDArray[np.float64],
    m: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """Spatial inertia times motion: ``(Ic w + c x p, p)``, ``p = mass (v + w x c)``."""
    p0 = mass * (m[3] + m[1] * c[2] - m[2] * c[1])
    p1 = mass * (m[4] + m[2] * c[0] - m[0] * c[2])
    p2 = mass * (m[5] + m[0] * c[1] - m[1] * c[0])
    out[0] = ic[0, 0] * m[0] + ic[0, 1] * m[1] + ic[0, 2] * m[2] + c[1] * p2 - c[2] * p1
    out[1] = ic[1, 0] * m[0] + ic[1, 1] * m[1] + ic[1, 2] * m[2] + c[2] * p0 - c[0] * p2
    out[2] = ic[2, 0] * m[0] + ic[2, 1] * m[1] + ic[2, 2] * m[2] + c[0] * p1 - c[1] * p0
    out[3], out[4], out[5] = p0, p1, p2


@njit(cache=True)
def _dot6(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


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
    tau = np.empty((n_steps, n))
    gq = np.empty((n_steps, n))
    gv = np.empty((n_steps, n))
    ga = np.empty((n_steps, n))
    S = np.empty((n, 6))
    V = np.empty((n, 6))
    A = np.empty((n, 6))
    H = np.empty((n, 6))
    F = np.empty((n, 6))
    FB = np.empty((n, 6))
    com = np.empty((n, 3))
    ic = np.empty((n, 3, 3))
    ra = np.empty((3, 3))
    ri = np.empty((3, 3))
    tmp = np.empty((3, 3))
    ta = np.empty(3)
    w1 = np.empty(6)
    w2 = np.empty(6)
    w3 = np.empty(6)
    sP = np.empty(6)
    sY = np.empty(6)
    sVY = np.empty(6)
    sZI = np.empty(6)
    sF = np.empty(6)
    acc = np.empty(6)
    for t in range(n_steps):
        # kinematics: joint axes and body inertias in world coordinates
        for r in range(3):
            ta[r] = 0.0
            for c in range(3):
                ra[r, c] = 1.0 if r == c else 0.0
        for i in range(n):
            b, o = axes[i], origins[i]
            z0 = ra[0, 0] * b[0] + ra[0, 1] * b[1] + ra[0, 2] * b[2]
            z1 = ra[1, 0] * b[0] + ra[1, 1] * b[1] + ra[1, 2] * b[2]
            z2 = ra[2, 0] * b[0] + ra[2, 1] * b[1] + ra[2, 2] * b[2]
            p0 = ra[0, 0] * o[0] + ra[0, 1] * o[1] + ra[0, 2] * o[2] + ta[0]
            p1 = ra[1, 0] * o[0] + ra[1, 1] * o[1] + ra[1, 2] * o[2] + ta[1]
            p2 = ra[2, 0] * o[0] + ra[2, 1] * o[1] + ra[2, 2] * o[2] + ta[2]
            S[i, 0], S[i, 1], S[i, 2] = z0, z1, z2
            S[i, 3] = p1 * z2 - p2 * z1
            S[i, 4] = p2 * z0 - p0 * z2
            S[i, 5] = p0 * z1 - p1 * z0
            # G_acc * G_i (kinematics.ChainGeometry.pose)
            compose_joint_pose(ra, ta, ri, b, o, q[t, i])
            cm = com0[i]
            for r in range(3):
                com[i, r] = ra[r, 0] * cm[0] + ra[r, 1] * cm[1] + ra[r, 2] * cm[2] + ta[r]
            i0 = inertia0[i]
            for r in range(3):  # R I0 R^T
                for c in range(3):
                    tmp[r, c] = ra[r, 0] * i0[0, c] + ra[r, 1] * i0[1, c] + ra[r, 2] * i0[2, c]
            for r in range(3):
                for c in range(3):
                    ic[i, r, c] = tmp[r, 0] * ra[c, 0] + tmp[r, 1] * ra[c, 1] + tmp[r, 2] * ra[c, 2]
        # forward pass: velocities, accelerations, body forces
        for i in range(n):
            qd, qdd = v[t, i], a[t, i]
            for k in range(6):
                prev_v = V[i - 1, k] if i > 0 else 0.0
                V[i, k] = prev_v + S[i, k] * qd
            _mxm(V[i], S[i], w1)
            for k in range(6):
                if i > 0:
                    prev_a = A[i - 1, k]
                else:
                    prev_a = 0.0 if k < 3 else -gravity[k - 3]
                A[i, k] = prev_a + S[i, k] * qdd + w1[k] * qd
            _inertia(mass[i], com[i], ic[i], V[i], H[i])
            _inertia(mass[i], com[i], ic[i], A[i], w2)
            _mxf(V[i], H[i], w3)
            for k in range(6):
                F[i, k] = w2[k] + w3[k]
        # backward pass: joint torques
        for i in range(n - 1, -1, -1):
            if i < n - 1:
                for k in range(6):
                    F[i, k] += F[i + 1, k]
            tau[t, i] = _dot6(S[i], F[i]) + armature[i] * a[t, i]
        if not adjoint:
            continue
        # adjoint: Fb_k = sum_{i <= k} g_i s_i
        for i in range(n):
            g = weights[t] * tau[t, i]
            for k in range(6):
                FB[i, k] = (FB[i - 1, k] if i > 0 else 0.0) + g * S[i, k]
        for k in range(6):
            sP[k] = 0.0
            sY[k] = 0.0
            sVY[k] = 0.0
            sZI[k] = 0.0
            sF[k] = 0.0
        for j in range(n - 1, -1, -1):
            # body j's terms join the suffix sums
            _inertia(mass[j], com[j], ic[j], A[j], w1)  # I A
            _mxf(FB[j], w1, w2)
            for k in range(6):
                sP[k] -= w2[k]
            _mxf(FB[j], H[j], w2)  # z = Fb x* h
            _mxf(V[j], w2, w3)
            for k in range(6):
                sP[k] -= w3[k]
                sZI[k] += w2[k]
            _mxm(V[j], FB[j], w1)  # m = V x Fb
            _mxf(w1, H[j], w2)
            for k in range(6):
                sP[k] += w2[k]
            _inertia(mass[j], com[j], ic[j], w1, w2)  # I m
            for k in range(6):
                sZI[k] += w2[k]
            _inertia(mass[j], com[j], ic[j], FB[j], w1)  # y = I Fb
            _mxf(V[j], w1, w2)
            for k in range(6):
                sY[k] += w1[k]
                sVY[k] += w2[k]
            s = S[j]
            ga[t, j] = _dot6(s, sY) + armature[j] * weights[t] * tau[t, j]
            # G_v: VY - 2 V_j x* Y - (Z + IM)
            _mxf(V[j], sY, w1)
            for k in range(6):
                acc[k] = sVY[k] - 2.0 * w1[k] - sZI[k]
            gv[t, j] = _dot6(s, acc)
            # G_q: P - A_j x* Y - V_j x* (VY - V_j x* Y) + V_j x* (Z + IM) + sum_{i>j} ...
            _mxf(A[j], sY, w2)
            for k in range(6):
                acc[k] = sVY[k] - w1[k]
            _mxf(V[j], acc, w3)
            _mxf(V[j], sZI, w1)
            for k in range(6):
                acc[k] = sP[k] - w2[k] - w3[k] + w1[k] + sF[k]
            gq[t, j] = _dot6(s, acc)
            # s_j x* F_j joins the strict suffix sum of the next (smaller) j
            _mxf(s, F[j], w1)
            g = weights[t] * tau[t, j]
            for k in range(6):
                sF[k] += g * w1[k]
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
