"""The elbow elevation angle ``q_E`` (docs/method.md, Appendix B, Fig. B.1) and its inverse.

With shoulder ``s``, elbow ``e`` and wrist ``w`` in the arm base frame (x forward, y left,
z up), axis ``n = (w - s) / |w - s|``, ``u`` the downward vertical ``(0, 0, -1)`` projected
onto the plane normal to ``n`` and ``d`` the elbow direction ``e - s`` projected onto that
plane::

    q_E = atan2(n . (u x d), u . d)

``q_E = 0`` when the elbow hangs lowest on its circle about the shoulder-wrist line.
Positive ``q_E`` turns the elbow about ``n`` by the right-hand rule: for a right arm reaching
forward (``n = +x``), the elbow out to the right side (``-y``) is ``q_E = -pi/2`` and the
elbow towards the body (``+y``) is ``q_E = +pi/2``.

Degenerate cases, handled explicitly (never NaN):

* **Vertical shoulder-wrist line** (``|u| < VERTICAL_TOL``): ``u`` is replaced by
  ``sign(n_z) * x``, i.e. backward when the wrist is below the shoulder and forward when it
  is above. This is the limit of ``u`` as the wrist approaches the vertical from the front
  (the side the reaching motions come from).
* **Straight arm** (``|d| < STRAIGHT_TOL * |e - s|``): ``d`` is replaced by the caller's
  ``bend_direction``, the direction the elbow would move off the line if the elbow bent
  (for a revolute elbow: ``+-(elbow axis x n)``, see :class:`pcaimit.robot.Arm`), which
  is the limit of ``d`` as the arm straightens. Without it, ``q_E = 0``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pcaimit.robot.rotations import cross

__all__ = [
    "STRAIGHT_TOL",
    "VERTICAL_TOL",
    "downward_reference",
    "elbow_direction",
    "elbow_elevation",
    "elbow_elevation_gradient",
]

#: |u| (sine of the angle between n and the vertical) below which n counts as vertical.
VERTICAL_TOL = 1e-9
#: |d| / |e - s| below which the arm counts as straight.
STRAIGHT_TOL = 1e-9

_DOWN = np.array([0.0, 0.0, -1.0])
_FORWARD = np.array([1.0, 0.0, 0.0])


def downward_reference(n: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit vector ``u / |u|``: the downward vertical projected normal to ``n``.

    Args:
        n: unit shoulder-to-wrist directions, shape ``(..., 3)``.

    Returns:
        shape ``(..., 3)``, unit, normal to ``n``; the vertical-line fallback of the module
        docstring where ``|u| < VERTICAL_TOL``.
    """
    u = _DOWN - (n @ _DOWN)[..., None] * n
    norm = np.sqrt(np.einsum("...i,...i->...", u, u))
    vertical = norm < VERTICAL_TOL
    fallback = np.where(n[..., 2:3] >= 0.0, 1.0, -1.0) * _FORWARD
    safe = np.where(vertical, 1.0, norm)
    return np.where(vertical[..., None], fallback, u / safe[..., None])


def elbow_elevation(
    shoulder: NDArray[np.float64],
    elbow: NDArray[np.float64],
    wrist: NDArray[np.float64],
    *,
    bend_direction: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Elbow elevation angle ``q_E = atan2(n . (u x d), u . d)`` (docs/method.md, Fig. B.1).

    Args:
        shoulder: shoulder centre ``s``, shape ``(..., 3)`` in [m].
        elbow: elbow centre ``e``, shape ``(..., 3)`` in [m].
        wrist: wrist centre ``w``, shape ``(..., 3)`` in [m]; ``w != s``.
        bend_direction: used in place of ``d`` where the arm is straight, shape
            ``(..., 3)``; ``None`` gives ``q_E = 0`` there.

    Returns:
        ``q_E`` in [rad], in ``(-pi, pi]``, shape ``(...)``.
    """
    sw = wrist - shoulder
    n = sw / np.linalg.norm(sw, axis=-1, keepdims=True)
    u = downward_reference(n)
    se = elbow - shoulder
    d = se - np.sum(se * n, axis=-1, keepdims=True) * n
    straight = np.linalg.norm(d, axis=-1) < STRAIGHT_TOL * np.linalg.norm(se, axis=-1)
    if bend_direction is None:
        d = np.where(straight[..., None], u, d)
    else:
        b = bend_direction - np.sum(bend_direction * n, axis=-1, keepdims=True) * n
        d = np.where(straight[..., None], b, d)
    return np.arctan2(np.sum(n * cross(u, d), axis=-1), np.sum(u * d, axis=-1))


def elbow_direction(n: NDArray[np.float64], q_e: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit elbow direction normal to ``n`` for a given ``q_E`` (inverse of the definition).

    ``d_hat = cos(q_E) u_hat + sin(q_E) (n x u_hat)`` with ``u_hat`` from
    :func:`downward_reference`, so that :func:`elbow_elevation` of an elbow at
    ``s + h n + r d_hat`` (``r > 0``) returns ``q_E``.

    Args:
        n: unit shoulder-to-wrist directions, shape ``(..., 3)``.
        q_e: elbow elevation angles in [rad], shape ``(...)``.

    Returns:
        shape ``(..., 3)``, unit vectors normal to ``n``.
    """
    u = downward_reference(n)
    return np.cos(q_e)[..., None] * u + np.sin(q_e)[..., None] * cross(n, u)


def elbow_elevation_gradient(
    s: NDArray[np.float64],
    e: NDArray[np.float64],
    w: NDArray[np.float64],
    step: float,
    *,
    numeric: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``dq_E/de`` and ``dq_E/dw``, each ``(..., 3)``.

    With ``a = e - s``, ``n = (w - s)/|w - s|`` and ``g`` the downward vertical, the
    projections onto the plane normal to ``n`` drop out of the dot products and
    ``q_E = atan2(N, D)``, ``N = a . (n x g)``, ``D = a . g - (g . n)(a . n)`` (the common
    factor ``1/|u|`` cancels in ``atan2``). Hence, with ``S = N^2 + D^2``::

        dq_E/da = (D (n x g) - N (g - (g . n) n)) / S
        dq_E/dn = (D (g x a) + N ((a . n) g + (g . n) a)) / S
        dq_E/dw = (I - n n^T) / |w - s| . dq_E/dn

    Near a vertical shoulder-wrist line (where the definition switches to its fallback)
    central differences of :func:`elbow_elevation` are used instead (also with
    ``numeric=True``).
    """
    g = np.array([0.0, 0.0, -1.0])
    a = e - s
    r = w - s
    rho = np.linalg.norm(r, axis=-1, keepdims=True)
    n = r / rho
    gn = n[..., 2:3] * g[2]
    an = np.sum(a * n, axis=-1, keepdims=True)
    n_x_g = np.cross(n, g)
    N = np.sum(a * n_x_g, axis=-1, keepdims=True)
    D = a[..., 2:3] * g[2] - gn * an
    S = N * N + D * D
    u_norm = np.sqrt(np.maximum(1.0 - gn * gn, 0.0))
    regular = np.all(u_norm > 1e-3) and np.all(S > 1e-12 * np.sum(a * a, axis=-1, keepdims=True))
    if regular and not numeric:
        grad_e = (D * n_x_g - N * (g - gn * n)) / S
        dn = (D * np.cross(g, a) + N * (an * g + gn * a)) / S
        grad_w = (dn - np.sum(dn * n, axis=-1, keepdims=True) * n) / rho
        return grad_e, grad_w
    eye = step * np.eye(3)
    E = np.broadcast_to(e[..., None, :], (*e.shape[:-1], 3, 3))
    W = np.broadcast_to(w[..., None, :], E.shape)
    Sh = np.broadcast_to(s[..., None, :], E.shape)
    q_e = elbow_elevation(
        np.broadcast_to(Sh, (4, *E.shape)),
        np.stack([E + eye, E - eye, E, E]),
        np.stack([W, W, W + eye, W - eye]),
    )
    grad_e = np.angle(np.exp(1j * (q_e[0] - q_e[1]))) / (2 * step)
    grad_w = np.angle(np.exp(1j * (q_e[2] - q_e[3]))) / (2 * step)
    return grad_e, grad_w
