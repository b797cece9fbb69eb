"""The data of one offspring's optimisation (Eq. 3.2-3.6): its task and its problem.

:class:`OffspringTask` is what a generation hands to an offspring (independent of every
other); :class:`OffspringProblem` is Eq. 3.5 in normalised coefficients, built by
:func:`pcaimit.evolution.offspring.offspring_problem` (pcaimit's construction) or by
:func:`pcaimit.evolution.thesis_offspring.thesis_problem` (the thesis's), and solved by
:func:`pcaimit.evolution.offspring.make_offspring`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import ShapeError, UnreachableTargetError
from pcaimit.robot.arm import Arm
from pcaimit.robot.augmented_jacobian import inverse_augmented_jacobian
from pcaimit.robot.torque_cost import quadrature_weights

__all__ = ["OffspringProblem", "OffspringTask"]

#: ``(f, df/dz, p, q)`` of :meth:`OffspringProblem.cost_and_gradient`.
_Evaluation = tuple[float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


@cache
def _offspring_kernels() -> ModuleType:
    """:mod:`pcaimit.evolution.offspring_kernels` (imports numba; only called where
    :meth:`pcaimit.robot.Arm.compiled_objective_arguments` says the kernels are in use)."""
    from pcaimit.evolution import offspring_kernels

    return offspring_kernels


@dataclass(frozen=True)
class OffspringTask:
    """Everything one offspring needs; independent of every other offspring.

    Attributes:
        index: the condition set.
        target: ``[x, y, z, q_E]`` of the condition set, shape ``(4,)``.
        start: the common start position, shape ``(4,)``.
        parents: augmented trajectories of the parents, shape ``(n_parents, n_steps, 4)``.
        generation: the generation being computed.
    """

    index: int
    target: NDArray[np.float64]
    start: NDArray[np.float64]
    parents: NDArray[np.float64]
    generation: int


@dataclass(frozen=True)
class OffspringProblem:
    """The optimisation problem of Eq. 3.5 in normalised coefficients ``z`` in [-1, 1].

    ``gamma = gamma0 + sigma * z`` (Eq. 3.6 becomes ``-1 <= z <= 1``);
    ``p(z) = p_base + B gamma`` meets the boundary conditions exactly for every ``z``.

    Attributes:
        gamma0: ridge coefficients (Eq. 2.10), shape ``(n_dims, m)``.
        sigma: bound half-widths, shape ``(n_dims, m)`` (0 for absent components).
        B: ``dp/dgamma`` per dimension, shape ``(n_dims, n_steps, m)``.
        p_base: ``p`` at ``gamma = 0``, shape ``(n_steps, n_dims)``.
        z_start: where the optimiser starts, shape ``(n_dims * m,)``; ``None`` for 0.
    """

    gamma0: NDArray[np.float64]
    sigma: NDArray[np.float64]
    B: NDArray[np.float64]
    p_base: NDArray[np.float64]
    z_start: NDArray[np.float64] | None = None

    @property
    def free(self) -> NDArray[np.bool_]:
        """Mask of the coefficients with non-zero bounds, flattened ``(n_dims * m,)``."""
        return self.sigma.reshape(-1) > 0

    def trajectory(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """``p(z)`` of Eq. 3.2 with the Hermite fitting, shape ``(n_steps, n_dims)``.

        Raises:
            ShapeError: ``z`` is not ``(n_dims * m,)``.
        """
        if np.shape(z) != (self.gamma0.size,):
            raise ShapeError(f"z: expected shape ({self.gamma0.size},), got {np.shape(z)}")
        gamma = self.gamma0 + self.sigma * z.reshape(self.gamma0.shape)
        return self.p_base + np.einsum("kti,ki->tk", self.B, gamma)

    def cost_and_gradient(
        self, z: NDArray[np.float64], arm: Arm, dt: float, *, fused: bool = True
    ) -> _Evaluation | None:
        """Torque cost (Eq. 3.4) of ``p(z)`` and its gradient ``df/dz``.

        Args:
            z: normalised coefficients, shape ``(n_dims * m,)``.
            arm: the robot.
            dt: sampling period in [s].
            fused: with the compiled kernels in use, evaluate in one compiled call
                (:mod:`pcaimit.evolution.offspring_kernels`, the same numbers); ``False``
                takes the steps one by one (the reference the kernel is tested against).

        Returns:
            ``(f, df/dz (n_dims * m,), p, q)``, or ``None`` when IK fails or the arm is
            singular at some frame.
        """
        if fused and self.B.flags.c_contiguous:
            applies, out = self._fused(z, arm, dt)
            if applies:
                return out
        p = self.trajectory(z)
        solve = arm.compiled_trajectory_ik()  # the same numbers as ik_or_none, leaner
        if solve is None:
            q = arm.ik_or_none(p, arm.rest_posture)
            if q is None:
                return None
        else:
            q, reachable = solve(p)
            if not reachable.all():
                return None
        try:
            jinv = inverse_augmented_jacobian(arm, q)  # (n_steps, 7, n_dims)
        except UnreachableTargetError:
            return None
        tc = arm.torque_cost_gradient(q, dt)
        df_dp = np.einsum("tj,tjk->tk", tc.gradient, jinv)  # (n_steps, n_dims)
        df_dgamma = np.einsum("tk,kti->ki", df_dp, self.B)
        return tc.value, (df_dgamma * self.sigma).reshape(-1), p, q

    def _fused(
        self, z: NDArray[np.float64], arm: Arm, dt: float
    ) -> tuple[bool, _Evaluation | None]:
        """:meth:`cost_and_gradient` in one compiled call: ``(True, its result)``, or
        ``(False, None)`` where the call does not apply (a step is not compiled for this
        arm, or a case the separate steps handle and name: see ``offspring_kernels``)."""
        arguments = arm.compiled_objective_arguments()
        z = np.ascontiguousarray(z, dtype=np.float64)
        if arguments is None or z.shape != (self.gamma0.size,):  # trajectory() names it
            return False, None
        kernel = _offspring_kernels()
        status, f, grad, p, q = kernel.offspring_cost_gradient(
            z,
            self.gamma0,
            self.sigma,
            self.B,
            self.p_base,
            float(dt),
            quadrature_weights(self.p_base.shape[0], dt),
            *arguments,
        )
        if status == kernel.FEASIBLE:
            return True, (f, grad, p, q)
        if status == kernel.UNREACHABLE:
            return True, None
        return False, None  # IRREGULAR or NOT_FINITE
