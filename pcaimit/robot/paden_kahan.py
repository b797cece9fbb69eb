"""Paden-Kahan subproblems 1 and 2, vectorised over component arrays.

The geometric inverse kinematics (Appendix B) splits the upper-arm rotation into the three
shoulder angles: three rotations about known axes that compose to a known rotation.
Subproblem 2 (two rotations taking one vector to another) gives the first two angles,
subproblem 1 (one rotation) the third.

Speed: a 3-vector is a tuple ``(x, y, z)`` of equally shaped arrays (a whole trajectory at
once), and the joint axes are constant tuples of floats, so the zero components of the
usual coordinate axes cost nothing. On a 201-step trajectory this is several times faster
than numpy ops on ``(n, 3)`` stacks, whose per-call overhead dominates at that size.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Axis",
    "TwoAxisAngles",
    "Vec",
    "angle_about_axis",
    "axis_dot",
    "cross",
    "cross_axis",
    "dot",
    "rotate",
    "two_axis_angles",
]

#: A constant unit axis: three floats.
Axis = tuple[float, float, float]
#: A stack of 3-vectors as components (arrays of one shape, or floats for constants).
Vec = tuple[Any, Any, Any]

#: Below this norm a projected vector is treated as zero (degenerate subproblem).
DEGENERATE_NORM = 1e-12


def _lin(*terms: tuple[float, Any]) -> Any:
    """``sum(coef * value)``, skipping zero coefficients and multiplications by +-1."""
    out: Any = None
    for coef, value in terms:
        if coef == 0.0:
            continue
        term = value if coef == 1.0 else (-value if coef == -1.0 else coef * value)
        out = term if out is None else out + term
    return 0.0 if out is None else out


def _is_zero(value: Any) -> bool:
    return isinstance(value, float) and value == 0.0


def dot(a: Vec, b: Vec) -> Any:
    """``a . b`` component-wise."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    """``a x b`` component-wise."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def cross_axis(k: Axis, v: Vec) -> Vec:
    """``k x v`` for a constant axis ``k``."""
    return (
        _lin((k[1], v[2]), (-k[2], v[1])),
        _lin((k[2], v[0]), (-k[0], v[2])),
        _lin((k[0], v[1]), (-k[1], v[0])),
    )


def axis_dot(k: Axis, v: Vec) -> Any:
    """``k . v`` for a constant axis ``k``."""
    return _lin((k[0], v[0]), (k[1], v[1]), (k[2], v[2]))


def rotate(k: Axis, cos_t: Any, sin_t: Any, v: Vec) -> Vec:
    """``Rot(k, t) v = v cos t + (k x v) sin t + k (k . v)(1 - cos t)`` (Rodrigues)."""
    kv = cross_axis(k, v)
    along = (1.0 - cos_t) * axis_dot(k, v)
    out = []
    for i in range(3):
        comp = v[i] * cos_t
        if not _is_zero(kv[i]):
            comp = comp + kv[i] * sin_t
        if k[i] != 0.0:
            comp = comp + _lin((k[i], along))
        out.append(comp)
    return (out[0], out[1], out[2])


def _project(k: Axis, v: Vec) -> Vec:
    """Component of ``v`` normal to the unit axis ``k``."""
    along = axis_dot(k, v)
    x, y, z = (v[i] if k[i] == 0.0 else v[i] - _lin((k[i], along)) for i in range(3))
    return (x, y, z)


def angle_about_axis(
    k: Axis, x: Vec, y: Vec, fallback: Any = 0.0, *, check: bool = True
) -> NDArray[np.float64]:
    """Subproblem 1: the angle ``t`` with ``Rot(k, t) x`` closest to ``y``.

    ``t = atan2(k . (x' x y'), x' . y')`` with ``x'``, ``y'`` the components normal to ``k``.

    Args:
        k: constant unit axis.
        x, y: vectors (components broadcast together).
        fallback: angle [rad] where a projection vanishes (the angle is then arbitrary,
            e.g. at a gimbal lock).
        check: look for vanishing projections; ``False`` where the caller knows that both
            projections have a fixed non-zero length.

    Returns:
        angle in [rad], in ``(-pi, pi]``.
    """
    xp = _project(k, x)
    yp = _project(k, y)
    sin_t = dot(cross_axis(k, xp), yp)
    cos_t = dot(xp, yp)
    angle = np.arctan2(sin_t, cos_t)
    if not check:
        return angle
    tol = DEGENERATE_NORM * DEGENERATE_NORM
    degenerate = np.asarray((dot(xp, xp) < tol) | (dot(yp, yp) < tol))
    if degenerate.any():
        angle = np.where(degenerate, fallback, angle)
    return angle


class TwoAxisAngles(NamedTuple):
    """The two angles of subproblem 2 in [rad], each of shape ``(2, ...)`` (two branches)."""

    t_a: NDArray[np.float64]
    t_b: NDArray[np.float64]


def two_axis_angles(a: Axis, b: Axis, p: Vec, q: Vec, fallback_a: Any = 0.0) -> TwoAxisAngles:
    """Subproblem 2: ``Rot(a, t_a) Rot(b, t_b) p = q``, both branches.

    The intermediate vector ``c = Rot(b, t_b) p = Rot(a, -t_a) q`` satisfies
    ``b . c = b . p``, ``a . c = a . q`` and ``|c| = |p|``; with
    ``c = alpha a + beta b + gamma (a x b)``, ``alpha`` and ``beta`` are linear and
    ``gamma = +- sqrt(...)`` gives the two branches (a negative radicand, round-off only
    for consistent inputs, is clamped to zero).

    Args:
        a: outer constant unit axis, not parallel to ``b``.
        b: inner constant unit axis.
        p: vector before both rotations (constant or components).
        q: vector after both rotations, ``|q| = |p|``.
        fallback_a: ``t_a`` [rad] where it is arbitrary (``q`` parallel to ``a``).

    Returns:
        ``TwoAxisAngles(t_a, t_b)`` in [rad], each of shape ``(2, ...)``: index 0 is the branch with
        ``gamma >= 0``, index 1 the one with ``gamma <= 0``.
    """
    rho = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    ab = cross_axis(a, b)
    ab_sq = ab[0] ** 2 + ab[1] ** 2 + ab[2] ** 2
    qa = axis_dot(a, q)
    pb = axis_dot(b, p)
    alpha = (qa - rho * pb) / (1.0 - rho * rho)
    beta = (pb - rho * qa) / (1.0 - rho * rho)
    gamma_sq = (dot(p, p) - alpha * alpha - beta * beta - 2.0 * rho * alpha * beta) / ab_sq
    gamma = np.sqrt(np.maximum(gamma_sq, 0.0))
    signed = np.stack([gamma, -gamma])  # both branches in one pass: leading axis 2
    c0, c1, c2 = (_lin((a[i], alpha), (b[i], beta), (ab[i], signed)) for i in range(3))
    c = (c0, c1, c2)
    # |c - (b . c) b| = |p - (b . p) b|: degenerate only if p is along b (not for an arm)
    t_b = angle_about_axis(b, p, c, check=False)
    t_a = angle_about_axis(a, c, q, fallback_a)
    return TwoAxisAngles(t_a, t_b)
