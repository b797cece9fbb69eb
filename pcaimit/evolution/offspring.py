"""Optimisation-based generation of one offspring (Section 3.4, Eq. 3.2-3.6).

For a condition set (target ``[x, y, z, q_E]``) and its parents, per dimension ``k``::

    p_k(gamma) = H[ mean_k + sum_{i=1..4} gamma_k,i pc_k,i + gamma_k,5 ]          (Eq. 3.2)

where ``mean_k``, ``pc_k,i`` come from the PCA of the parents and ``H`` is the Hermite curve
fitting of :mod:`pcaimit.reconstruction.curve_fitting`, which makes the four boundary
conditions (start at the common rest position, end at the target, at rest at both ends)
hold *exactly* for every ``gamma``. The coefficients minimise the torque cost

    f(gamma) = 1/2 integral ||tau(q, q', q'')||^2 dt,   q(t) = IK(p(t))       (Eq. 3.4, 3.5)

within ``gamma_0 - sigma <= gamma <= gamma_0 + sigma`` (Eq. 3.6), ``gamma_0`` the ridge
solution (Eq. 2.10). L-BFGS-B uses the exact gradient: ``df/dQ`` from Pinocchio's RNEA
derivatives, ``dQ/dp`` from the inverse augmented Jacobian, ``dp/dgamma`` constant.

Decision (METHOD.md, "where you find a better answer"): the thesis counts 5 unknowns
against 4 boundary conditions, i.e. one free coefficient per dimension. With 3 parents
the PCA has only 2 non-zero components and the 4 conditions cannot be met by Eq. 3.2
alone, so pcaimit meets them with the curve fitting instead. Then the offset
``gamma_k,5`` has no effect (the fitting removes constants); it stays at its initial
value 0 (the thesis's ``gamma_k,5_0``) and the 4 component coefficients per dimension are
free within Eq. 3.6. Components that are zero (too few parents) get zero-width bounds.

An offspring whose initial or final trajectory leaves the arm's reach or joint limits is
rejected, with the reason; trial points outside are penalised during the search and never
returned.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from pcaimit.errors import InvalidValueError, PcaimitError
from pcaimit.evolution.config import EvolutionConfig
from pcaimit.evolution.offspring_problem import (
    OffspringProblem,
    OffspringTask,
    _offspring_kernels,
)
from pcaimit.evolution.population import Primitive
from pcaimit.evolution.thesis_offspring import thesis_problem
from pcaimit.human_likeness import peak_mean_speed, wrist_speed
from pcaimit.reconstruction.boundary_conditions import boundary_functional
from pcaimit.reconstruction.curve_fitting import correction_operator
from pcaimit.reconstruction.lowpass import lowpass_operator, smooth_along_time
from pcaimit.reconstruction.operators import boundary_matrix
from pcaimit.reconstruction.pca_basis import pca_per_dimension
from pcaimit.reconstruction.ridge_regression import ridge_gain
from pcaimit.robot.arm import Arm
from pcaimit.robot.compiled_kernels import backend

__all__ = [
    "OffspringProblem",
    "OffspringResult",
    "OffspringTask",
    "load_offspring_kernels",
    "make_offspring",
    "offspring_problem",
]

#: Relative objective returned at trial points the inverse kinematics cannot reach.
_PENALTY = 1e3


@dataclass(frozen=True)
class OffspringResult:
    """Outcome of :func:`make_offspring`.

    Attributes:
        index: the condition set.
        primitive: the optimised offspring, or ``None`` when rejected.
        reason: why it was rejected (``""`` when not).
        initial_cost: torque cost at ``gamma_0`` (NaN if infeasible).
        n_evaluations: objective evaluations of the optimiser.
        fallback: dimensions whose boundary conditions Eq. 3.2 could not meet within
            Eq. 3.6 (``method="thesis"`` only; see
            :mod:`pcaimit.evolution.thesis_offspring`), ``{dimension: reason}``.
    """

    index: int
    primitive: Primitive | None
    reason: str
    initial_cost: float
    n_evaluations: int
    fallback: dict[int, str] = field(default_factory=dict)


@dataclass
class _Best:
    """The cheapest feasible trial point seen by the optimiser."""

    cost: float
    p: NDArray[np.float64]
    q: NDArray[np.float64]


def _reject(
    task: OffspringTask, reason: str, initial: float = float("nan"), n: int = 0
) -> OffspringResult:
    return OffspringResult(task.index, None, reason, initial, n)


def offspring_problem(
    task: OffspringTask, config: EvolutionConfig, *, dt: float | None = None
) -> OffspringProblem:
    """Set up Eq. 3.2-3.6 for a task (PCA of the parents, ridge start, bounds).

    Args:
        task: condition set, start and parents.
        config: the evolution settings.
        dt: sampling period in [s]; needed when ``config.component_cutoff`` is set.

    Raises:
        DegenerateDataError: the parents carry no variance in some dimension.
    """
    parents = np.asarray(task.parents, dtype=np.float64)
    _, n_steps, n_dims = parents.shape
    m = config.n_components
    fit = pca_per_dimension(parents, m)
    mean, C = fit.mean, fit.components  # (n_steps, n_dims), (n_dims, m, n_steps)
    if config.start_cutoff is not None:
        if dt is None:
            raise InvalidValueError("dt: needed with EvolutionConfig.start_cutoff")
        C = smooth_along_time(lowpass_operator(n_steps, dt, config.start_cutoff), C, axis=2)
    L = boundary_functional(n_steps)
    K = correction_operator("hermite", n_steps)
    b = np.stack([task.start, task.target, np.zeros(n_dims), np.zeros(n_dims)], axis=1)
    # initial coefficients: ridge solution, Eq. 2.10 (the offset gamma_5 starts at 0)
    G = ridge_gain(boundary_matrix(C, m), config.lam)  # (n_dims, m + 1, 4)
    # C-contiguous, as the thesis construction's: the layout load_offspring_kernels loads
    gamma0 = np.ascontiguousarray(np.einsum("kij,kj->ki", G, b - (L @ mean).T)[:, :m])
    CT = np.swapaxes(C, 1, 2)  # (n_dims, n_steps, m)
    B = CT - K @ (L @ CT)  # Hermite-corrected: L @ B = 0, boundary values unaffected
    p_base = mean + K @ (b.T - L @ mean)  # L @ p_base = b
    if config.component_cutoff is not None:
        # the start p(gamma0) stays as is; the optimiser moves only along the low-pass part
        # of the components: p = p(gamma0) + B_s (gamma - gamma0), L @ B_s = 0
        if dt is None:
            raise InvalidValueError("dt: needed with EvolutionConfig.component_cutoff")
        CS = smooth_along_time(lowpass_operator(n_steps, dt, config.component_cutoff), CT, axis=1)
        BS = CS - K @ (L @ CS)
        p_base = p_base + np.einsum("kti,ki->tk", B - BS, gamma0)
        B = BS
    sigma = np.array([config.sigma_position] * 3 + [config.sigma_angle], dtype=np.float64)
    sigma = np.where(fit.explained_variance_ratio > 0, sigma[:n_dims], 0.0)
    return OffspringProblem(gamma0=gamma0, sigma=sigma, B=B, p_base=p_base)


def load_offspring_kernels(arm: Arm) -> bool:
    """Load the compiled kernels :func:`make_offspring` uses on ``arm``, before the first
    offspring needs them: those of :func:`pcaimit.robot.load_kernels.load_kernels`, the
    fused objective (:func:`pcaimit.evolution.offspring_kernels.offspring_cost_gradient`)
    and the wrist-speed guard, each called once on a trajectory of five samples resting at
    ``arm``'s rest posture. numba loads a kernel from its on-disk cache on its first call
    (0.6-0.9 s for all of them on the 2-core machine, the fused objective 0.1 s of it), so
    a caller with a core to spare, e.g. a thread while the demonstrations are read and
    retargeted, takes that out of the evolution.

    Returns:
        ``True`` if the compiled kernels are in use
        (:func:`pcaimit.robot.compiled_kernels.backend`), ``False`` (nothing loaded) if the
        numpy path is.
    """
    from pcaimit.robot.load_kernels import load_kernels

    if not load_kernels(arm):
        return False
    dt = 0.01
    p_base = np.tile(arm.augmented(arm.rest_posture), (5, 1))  # (5, 4): at rest
    n_dims = p_base.shape[1]
    problem = OffspringProblem(
        gamma0=np.zeros((n_dims, 1)),
        sigma=np.ones((n_dims, 1)),
        B=np.zeros((n_dims, p_base.shape[0], 1)),
        p_base=p_base,
    )
    with contextlib.suppress(PcaimitError):  # a rest posture out of reach: still loaded
        problem.cost_and_gradient(np.zeros(n_dims), arm, dt)
    _peak_mean(p_base, dt)
    return True


def _peak_mean(p: NDArray[np.float64], dt: float) -> float:
    """Peak / mean wrist speed of ``p`` (n_steps, 4) (:mod:`pcaimit.human_likeness`; with the
    compiled kernels in use, its compiled twin, the same bits)."""
    if backend() == "numba":
        return float(_offspring_kernels().peak_mean_wrist_speed(p, dt))
    return peak_mean_speed(wrist_speed(p, dt))


def _peak_mean_limit(task: OffspringTask, config: EvolutionConfig, dt: float) -> float | None:
    """``config.peak_mean_tolerance`` times the parents' median peak / mean speed, or None."""
    if config.peak_mean_tolerance is None:
        return None
    ratios = [_peak_mean(x, dt) for x in np.asarray(task.parents, dtype=np.float64)]
    return config.peak_mean_tolerance * float(np.median(ratios))


def make_offspring(
    task: OffspringTask, *, config: EvolutionConfig, arm: Arm, dt: float
) -> OffspringResult:
    """Generate and optimise one offspring (Eq. 3.2-3.6); see the module docstring.

    Args:
        task: condition set, start and parents.
        config: the evolution settings (components, ``lam``, bounds, iterations).
        arm: the robot (inverse kinematics, torque cost and its gradient).
        dt: sampling period of the primitives in [s].

    Returns:
        :class:`OffspringResult`; deterministic for the same inputs.
    """
    fallback: dict[int, str] = {}
    try:
        if config.method == "thesis":
            problem, fallback, _ = thesis_problem(task, config)
        else:
            problem = offspring_problem(task, config, dt=dt)
    except PcaimitError as exc:
        return _reject(task, f"parents degenerate: {exc}")
    free = problem.free
    z0 = np.zeros(free.size) if problem.z_start is None else np.array(problem.z_start)
    start = problem.cost_and_gradient(z0, arm, dt)
    if start is None:
        p0 = problem.trajectory(z0)
        ok = arm.reachable(p0, arm.rest_posture)
        frame = int(np.argmin(ok))
        return _reject(
            task,
            f"initial trajectory (Eq. 2.10) unreachable at frame {frame} of {len(p0)} "
            f"({int((~ok).sum())} frames outside the reach or joint limits)",
        )
    f0, _, p0, q0 = start
    scale = 1.0 / max(f0, 1e-12)
    best = _Best(f0, p0, q0)
    limit = _peak_mean_limit(task, config, dt)
    evaluations = 0

    def objective(zf: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        nonlocal evaluations
        evaluations += 1
        z = np.zeros(free.size)
        z[free] = zf
        # L-BFGS-B starts where the start was evaluated (unless z0 is clipped to the
        # bounds or has fixed entries): the same point gives the same evaluation
        out = (
            start
            if evaluations == 1 and np.array_equal(z, z0)
            else problem.cost_and_gradient(z, arm, dt)
        )
        if out is None:  # outside the reach or limits: steer back towards z = 0
            return _PENALTY * (1.0 + float(zf @ zf)), 2.0 * _PENALTY * zf
        f, grad, p, q = out
        if f < best.cost and (limit is None or _peak_mean(p, dt) <= limit):
            best.cost, best.p, best.q = f, p, q
        return f * scale, grad[free] * scale

    if free.any():
        minimize(
            objective,
            z0[free],
            jac=True,
            method="L-BFGS-B",
            bounds=[(-1.0, 1.0)] * int(free.sum()),
            options={
                "maxiter": config.max_iterations,
                "maxls": config.max_line_search,
                "ftol": 1e-9,
                "gtol": 1e-8,
            },
        )
    primitive = Primitive(
        p=np.array(best.p),
        q=np.array(best.q),
        cost=best.cost,
        origin="offspring",
        generation=task.generation,
        label=f"cs{task.index}",
    )
    return OffspringResult(task.index, primitive, "", f0, evaluations, fallback)
