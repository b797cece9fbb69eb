"""Synthetic 3-D infinity-shaped demonstrations for the thesis's Fig. 2.5.

The thesis learns a 3-D "∞" motion from a few demonstrations; those data are not public,
so these are **synthetic**. Each demonstration ``i`` follows, with the minimum-jerk
progress ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` of the normalised time ``tau = t / T``
(rest to rest),

    x = a_i sin(2 pi s) + d_x s,   y = b_i sin(4 pi s) / 2,
    z = c_i (1 - cos(2 pi s)) / 2 + d_z s,

a figure eight (Gerono's lemniscate in ``x, y``) lifted in ``z``, from the origin to
``(d_x, 0, d_z)``. Per demonstration the amplitudes ``a_i, b_i, c_i`` are drawn around
0.15, 0.10, 0.05 m with 10 % relative standard deviation, the progress is warped by
``s -> s + e_i s (1 - s)`` with ``e_i ~ N(0, 0.1)`` (earlier or later turns), and each
demonstration ends ``N(0, (1 cm)^2)`` away from the nominal goal per coordinate.
"""

from __future__ import annotations

import numpy as np

from pcaimit.reconstruction.pca_basis import PreparedDemonstrations

__all__ = ["infinity_demonstrations"]


def infinity_demonstrations(
    rng: np.random.Generator, *, n_demos: int = 7, n_steps: int = 201, duration: float = 4.0
) -> PreparedDemonstrations:
    """Synthetic ∞ demonstrations (module docstring).

    Args:
        rng: the random generator.
        n_demos: demonstrations.
        n_steps: samples per demonstration.
        duration: ``T`` in [s].

    Returns:
        ``(Y, dt)``: ``Y`` shape ``(n_demos, n_steps, 3)`` in [m], ``dt`` in [s].
    """
    tau = np.linspace(0.0, 1.0, n_steps)
    base = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    out = np.empty((n_demos, n_steps, 3))
    for i in range(n_demos):
        a, b, c = np.array([0.15, 0.10, 0.05]) * (1 + 0.1 * rng.standard_normal(3))
        s = base + 0.1 * rng.standard_normal() * base * (1 - base)
        end = np.array([0.10, 0.0, 0.05]) + 0.01 * rng.standard_normal(3)
        out[i, :, 0] = a * np.sin(2 * np.pi * s) + end[0] * s
        out[i, :, 1] = b * np.sin(4 * np.pi * s) / 2 + end[1] * s
        out[i, :, 2] = c * (1 - np.cos(2 * np.pi * s)) / 2 + end[2] * s
    return PreparedDemonstrations(out, duration / (n_steps - 1))
