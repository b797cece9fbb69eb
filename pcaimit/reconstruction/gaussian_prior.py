r"""A Gaussian prior over whole trajectories, learned from demonstrations (beyond the thesis).

The thesis's ridge solve (Eq. 2.10) is the most probable weight vector under an isotropic
prior on the component weights. This module learns the prior from the demonstrations
instead. With the demonstrations flattened to ``y_i = vec(Y_i)`` (C order of
``(n_steps, n_dims)``, so index ``t * n_dims + k``), the prior is

.. math::

    y \sim \mathcal{N}(\mu, \Sigma), \qquad \mu = \bar y, \qquad
    \Sigma = U U^T + \bar v \, K \otimes I_{n_{dims}} + w_c \, \Phi \Phi^T,

    K(s, s') = \sum_a c_a\, k_{\ell_a}(s, s') + \beta \Big(\sum_a c_a\Big) k_{\ell_s}(s, s'),
    \qquad k_\ell(s, s') = \exp\big(-(s - s')^2 / (2 \ell^2)\big),

- ``U U^T``, ``U = X^T / sqrt(n_demos - 1)`` with ``X`` the centred demonstrations
  ``(n_demos, n_steps * n_dims)``: the sample covariance of the demonstrations, all
  dimensions jointly. It lives in their principal subspace (rank ``n_demos - 1``): the
  PCA of Eq. 2.2 done jointly over the dimensions, each component weighted by its own
  variance instead of the isotropic ``lam`` of Eq. 2.10.
- ``k_ell``: squared-exponential kernels in normalised time ``s = t / T`` with lengths
  ``ell_a`` (unitless) and weights ``c_a`` (unitless): the smooth residual that lets a new
  motion leave the span of the few demonstrations. ``fit`` chooses the weights by
  leave-one-out (:mod:`~pcaimit.reconstruction.prior_selection`); a single
  ``(ell, rho)`` is the special case of one term.
- ``beta k_{ell_s}`` with ``ell_s = 0.01``, ``beta = 0.03``: a short-range term. It lets
  an exact *velocity* condition at an end bend the motion there only, instead of
  through a whole-motion wiggle of the smooth terms (measured on the 30 LASA shapes
  with the held-out demonstrations' end velocities: 3.78 mm mean leave-one-out RMSE
  without it, 2.73 mm with it; 2.749 mm either way with positions only;
  ``benchmarks/gaussian_prior_criteria.py``).
- ``w_s Phi_s Phi_s^T + w_r Phi_r Phi_r^T``: the *conformal* term, a random scaling
  (``Phi_s``) and rotation (``Phi_r``) of the mean about its goal. With
  ``phi = mu - mu(T)`` (shape ``(n_steps, n_dims)``), ``Phi_s = vec(phi)`` and one column
  ``vec(phi G_ab^T)`` of ``Phi_r`` per coordinate plane ``(a, b)``, ``G_ab`` the rotation
  generator (``-1`` at ``(a, b)``, ``+1`` at ``(b, a)``); each of ``Phi_s`` and ``Phi_r``
  is scaled so that ``trace(Phi Phi^T) = n_steps n_dims v_bar`` (``conformal_factors``).
  ``w_s``, ``w_r`` (unitless) are ``PriorHyperparameters.scale_weight`` and
  ``rotation_weight``. Conditioned on a moved start it carries the demonstrated shape
  onto it as a scaled and rotated copy (which neither the mean + Eq. 2.12 ramp nor the
  sample covariance of 6 demonstrations does). The rotations mix dimensions, so they
  assume dimensions of one unit (positions); leave-one-out gives a term a small weight
  where it does not help. Measured on the 30 LASA shapes
  (``benchmarks/gaussian_prior_averaging.py``; ``w_s`` and ``w_r`` two more axes of the
  leave-one-out grid): 2.795 -> 2.749 mm mean leave-one-out RMSE, best of all methods on
  14 -> 18 shapes (positions); 2.759 -> 2.732 mm, 16 -> 19 shapes (with end
  velocities). One weight for both (``w_s = w_r``): 2.757 mm / 15 and 2.732 mm / 18.
- ``v_bar = trace(U U^T) / (n_steps n_dims)`` in [unit^2]: the mean variance of the
  demonstrations, so the residual has the units of the data.

Conditioning on linear constraints is in
:mod:`~pcaimit.reconstruction.trajectory_distribution`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError

__all__ = [
    "DEFAULT_LENGTH",
    "DEFAULT_RATIO",
    "SHORT_LENGTH",
    "SHORT_RATIO",
    "GaussianPrior",
    "PriorHyperparameters",
    "conformal_factors",
    "conformal_generators",
    "se_kernel",
]

#: Relative eigenvalue below which the kernel is truncated (see ``kernel_factor``).
_KERNEL_EIG_TOL = 1e-12
#: Kernel length in normalised time used when leave-one-out is not possible (2 demos).
DEFAULT_LENGTH = 0.4
#: Residual weight used when leave-one-out is not possible.
DEFAULT_RATIO = 0.7
#: Length of the short-range term in normalised time.
SHORT_LENGTH = 0.01
#: Weight of the short-range term relative to the smooth ones.
SHORT_RATIO = 0.03


def _positive(name: str, values: tuple[float, ...]) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not out or not all(np.isfinite(v) and v > 0 for v in out):
        raise InvalidValueError(f"{name}: expected finite numbers > 0, got {values!r}")
    return out


@dataclass(frozen=True)
class PriorHyperparameters:
    """The residual kernel ``K`` of the module docstring.

    Attributes:
        lengths: ``ell_a``, kernel lengths in normalised time ``t / T``, each > 0.
        weights: ``c_a``, one per length, each > 0 (unitless, relative to ``v_bar``).
        short_length: ``ell_s`` of the short-range term.
        short_ratio: ``beta``; 0 switches the short-range term off.
        scale_weight: ``w_s`` of the conformal term's scaling, >= 0 (unitless, relative
            to ``v_bar``); 0 switches it off.
        rotation_weight: ``w_r`` of its rotations, >= 0; 0 switches them off.
        criterion: how they were chosen: ``"loo-weighted"``, ``"loo-best"``
            (:mod:`~pcaimit.reconstruction.prior_selection`), ``"fixed"`` (defaults,
            fewer than 3 demonstrations) or ``"user"``.
    """

    lengths: tuple[float, ...] = (DEFAULT_LENGTH,)
    weights: tuple[float, ...] = (DEFAULT_RATIO,)
    short_length: float = SHORT_LENGTH
    short_ratio: float = SHORT_RATIO
    criterion: str = "user"
    scale_weight: float = 0.0
    rotation_weight: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "lengths", _positive("lengths", tuple(self.lengths)))
        object.__setattr__(self, "weights", _positive("weights", tuple(self.weights)))
        if len(self.lengths) != len(self.weights):
            raise InvalidValueError(
                f"weights: expected one per length ({len(self.lengths)}), got {len(self.weights)}"
            )
        _positive("short_length", (self.short_length,))
        if not np.isfinite(self.short_ratio) or self.short_ratio < 0:
            raise InvalidValueError(
                f"short_ratio: expected a number >= 0, got {self.short_ratio!r}"
            )
        for name in ("scale_weight", "rotation_weight"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InvalidValueError(f"{name}: expected a number >= 0, got {value!r}")

    @classmethod
    def single(
        cls, length: float, ratio: float, *, criterion: str = "user"
    ) -> PriorHyperparameters:
        """One smooth term ``ratio * k_length`` (plus the default short-range term)."""
        return cls(lengths=(length,), weights=(ratio,), criterion=criterion)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready record (for a database manifest or a tracker)."""
        return {
            "lengths": list(self.lengths),
            "weights": list(self.weights),
            "short_length": self.short_length,
            "short_ratio": self.short_ratio,
            "criterion": self.criterion,
            "scale_weight": self.scale_weight,
            "rotation_weight": self.rotation_weight,
        }

    def kernel(self, n_steps: int) -> NDArray[np.float64]:
        """``K`` on ``s = linspace(0, 1, n_steps)``, shape ``(n_steps, n_steps)``, unitless."""
        K = sum(
            c * se_kernel(n_steps, ell) for ell, c in zip(self.lengths, self.weights, strict=True)
        )
        if self.short_ratio > 0:
            K = K + self.short_ratio * sum(self.weights) * se_kernel(n_steps, self.short_length)
        return np.asarray(K, dtype=np.float64)


def se_kernel(n_steps: int, length: float) -> NDArray[np.float64]:
    """Squared-exponential kernel ``exp(-(s_i - s_j)^2 / (2 ell^2))`` on ``s = linspace(0, 1)``.

    Args:
        n_steps: samples.
        length: ``ell`` in normalised time.

    Returns:
        shape ``(n_steps, n_steps)``, unitless, ones on the diagonal.
    """
    s = np.linspace(0.0, 1.0, n_steps)
    return np.exp(-0.5 * ((s[:, None] - s[None, :]) / length) ** 2)


def conformal_generators(n_dims: int) -> NDArray[np.float64]:
    """The rotation generators ``G_ab`` of the module docstring, one per plane ``a < b``.

    Returns:
        shape ``(n_dims (n_dims - 1) / 2, n_dims, n_dims)``, unitless, skew-symmetric.
    """
    out = np.zeros((n_dims * (n_dims - 1) // 2, n_dims, n_dims))
    planes = [(a, b) for a in range(n_dims) for b in range(a + 1, n_dims)]
    for i, (a, b) in enumerate(planes):
        out[i, a, b], out[i, b, a] = -1.0, 1.0
    return out


def conformal_factors(
    mean: NDArray[np.float64], v_bar: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``Phi_s`` and ``Phi_r`` of the module docstring (for ``w_s = w_r = 1``).

    Args:
        mean: ``mu``, shape ``(n_steps, n_dims)`` in [unit].
        v_bar: mean variance of the demonstrations in [unit^2].

    Returns:
        ``Phi_s`` shape ``(n_steps * n_dims, 1)`` and ``Phi_r`` shape
        ``(n_steps * n_dims, n_dims (n_dims - 1) / 2)``, in [unit], each with
        ``trace(Phi Phi^T) = n_steps n_dims v_bar`` (zero if ``mu`` is constant).
    """
    phi = mean - mean[-1]
    scale = phi.reshape(-1, 1)
    rotation = np.stack(
        [(phi @ g.T).reshape(-1) for g in conformal_generators(mean.shape[1])], axis=1
    ).reshape(scale.shape[0], -1)

    def normalised(Phi: NDArray[np.float64]) -> NDArray[np.float64]:
        norm = float(np.sum(Phi**2))
        if norm <= 0.0:
            return np.zeros_like(Phi)
        return np.asarray(Phi * np.sqrt(mean.size * v_bar / norm), dtype=np.float64)

    return normalised(scale), normalised(rotation)


@dataclass(frozen=True)
class GaussianPrior:
    """``N(mu, U U^T + v_bar K ⊗ I)`` over flattened trajectories (module docstring).

    Attributes:
        mean: ``mu`` as a trajectory, shape ``(n_steps, n_dims)``.
        factor: ``[U, sqrt(w_s) Phi_s, sqrt(w_r) Phi_r]`` (each conformal block only if
            its weight is > 0), shape ``(n_steps * n_dims, n_factors)`` in [unit].
        hyper: the residual kernel's :class:`PriorHyperparameters`.
        v_bar: mean variance of the demonstrations in [unit^2].
    """

    mean: NDArray[np.float64]
    factor: NDArray[np.float64]
    hyper: PriorHyperparameters
    v_bar: float

    @classmethod
    def from_demonstrations(
        cls, Y: NDArray[np.float64], hyper: PriorHyperparameters
    ) -> GaussianPrior:
        """The prior of the module docstring from ``Y`` ``(n_demos, n_steps, n_dims)``.

        ``v_bar`` is that of the sample covariance ``U U^T`` alone.
        """
        n_demos, n_steps, n_dims = Y.shape
        mean = Y.mean(axis=0)
        X = (Y - mean).reshape(n_demos, n_steps * n_dims)
        factor = np.ascontiguousarray(X.T / np.sqrt(max(n_demos - 1, 1)))
        v_bar = float(np.sum(factor**2) / (n_steps * n_dims))
        scale, rotation = conformal_factors(mean, v_bar)
        blocks = [factor]
        for Phi, w in ((scale, hyper.scale_weight), (rotation, hyper.rotation_weight)):
            if w > 0 and Phi.shape[1] > 0:
                blocks.append(Phi * np.sqrt(w))
        factor = np.ascontiguousarray(np.hstack(blocks))
        return cls.from_arrays(mean, factor, hyper, v_bar=v_bar)

    @classmethod
    def from_arrays(
        cls,
        mean: NDArray[np.float64],
        factor: NDArray[np.float64],
        hyper: PriorHyperparameters,
        *,
        v_bar: float,
    ) -> GaussianPrior:
        """Build from stored arrays (a saved database), made read-only."""
        m = np.array(mean, dtype=np.float64)
        u = np.array(factor, dtype=np.float64)
        m.setflags(write=False)
        u.setflags(write=False)
        return cls(mean=m, factor=u, hyper=hyper, v_bar=float(v_bar))

    @property
    def n_steps(self) -> int:
        """Samples per trajectory."""
        return int(self.mean.shape[0])

    @property
    def n_dims(self) -> int:
        """Dimensions."""
        return int(self.mean.shape[1])

    def kernel(self) -> NDArray[np.float64]:
        """``v_bar * K``, shape ``(n_steps, n_steps)`` in [unit^2]."""
        return self.v_bar * self.hyper.kernel(self.n_steps)

    def kernel_factor(self) -> NDArray[np.float64]:
        """``F`` with ``F F^T = v_bar * K`` to relative ``1e-12``, shape ``(n_steps, r_K)``.

        The eigenvectors of ``K`` whose eigenvalues exceed ``1e-12`` of the largest (a
        sum of SE kernels on a fine grid is numerically low-rank).
        """
        w, V = np.linalg.eigh(self.kernel())
        keep = w > _KERNEL_EIG_TOL * w[-1]
        return np.ascontiguousarray(V[:, keep] * np.sqrt(w[keep]))

    def covariance(self) -> NDArray[np.float64]:
        """The full ``Sigma``, shape ``(n_steps * n_dims, n_steps * n_dims)``."""
        return self.factor @ self.factor.T + np.kron(self.kernel(), np.eye(self.n_dims))
