"""The experiment of the comparison (thesis Fig. 2.3/2.4) on one LASA shape.

For every held-out demonstration ``i`` (leave-one-out), every method is fitted on the
other demonstrations and asked for

(a) the held-out demonstration from its own boundary conditions. Protocol
    ``"positions"``: start and goal position of demonstration ``i`` (velocities: the
    method's default, :mod:`pcaimit.comparison.methods`). Protocol ``"velocities"``: also
    its start and goal velocities (of :mod:`pcaimit.derivative`);
(b) motions to far targets (:data:`FAR_TARGETS`): start and goal moved by amounts of the
    order of the motion's own size ``L = ||start - goal||`` from demonstration ``i``'s.

Errors (:mod:`pcaimit.comparison.metrics`) are taken against demonstration ``i``: RMSE
and endpoint errors for (a); endpoint errors and the two shape errors for (b); for both,
the end velocities against the requested ones (zero in protocol ``"positions"``). For
methods with a predictive distribution (the gaussian prior, ProMP) ``coverage_2sigma`` is
the fraction of the held-out demonstration's interior samples ``(t, k)``, ``0 < t < T``,
within ``mean +- 2 std`` (0.954 for a calibrated Gaussian). The time
per generated motion is the median over ``n_repeat`` calls of ``generate`` (after one
warm-up call) for the first held-out demonstration, every method in the same process.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.comparison.lasa import LasaShape
from pcaimit.comparison.methods import Generator, Method
from pcaimit.comparison.metrics import (
    endpoint_errors,
    ramp_shape_error,
    rmse,
    similarity_shape_error,
    velocity_errors,
)
from pcaimit.derivative import end_velocity, start_velocity

__all__ = [
    "FAR_TARGETS",
    "LOO_TARGET",
    "PROTOCOLS",
    "Endpoints",
    "FarTarget",
    "Protocol",
    "ShapeRun",
    "coverage",
    "median_time",
    "run_shape",
]

Protocol = Literal["positions", "velocities"]
#: The two protocols of the leave-one-out case.
PROTOCOLS: tuple[Protocol, ...] = ("positions", "velocities")


class Endpoints(NamedTuple):
    """A start and a goal, each shape ``(n_dims,)`` in [m]."""

    start: NDArray[np.float64]
    goal: NDArray[np.float64]


#: Name of the leave-one-out case in :attr:`ShapeRun.rows` and :attr:`ShapeRun.motions`.
LOO_TARGET = "held-out"


@dataclass(frozen=True)
class FarTarget:
    """A start and goal moved away from a demonstration's, in units of its size.

    With the demonstration's start ``s``, goal ``g``, size ``L = ||s - g||``, direction
    ``u = (s - g) / L`` and its left normal ``n = (-u_2, u_1)``, the new start is
    ``s + L (a_s u + p_s n)`` and the new goal ``g + L (a_g u + p_g n)``.

    Attributes:
        name: label in tables and figures.
        start_offset: ``(a_s, p_s)``, unitless.
        goal_offset: ``(a_g, p_g)``, unitless.
    """

    name: str
    start_offset: tuple[float, float] = (0.0, 0.0)
    goal_offset: tuple[float, float] = (0.0, 0.0)

    def apply(self, start: NDArray[np.float64], goal: NDArray[np.float64]) -> Endpoints:
        """New ``Endpoints(start, goal)``, each shape ``(2,)`` in [m], from a demonstration's."""
        d = start - goal
        size = float(np.linalg.norm(d))
        u = d / size
        n = np.array([-u[1], u[0]])
        new_start = start + size * (self.start_offset[0] * u + self.start_offset[1] * n)
        new_goal = goal + size * (self.goal_offset[0] * u + self.goal_offset[1] * n)
        return Endpoints(new_start, new_goal)


#: The far targets of case (b).
FAR_TARGETS: tuple[FarTarget, ...] = (
    FarTarget("start x2 away", start_offset=(1.0, 0.0)),
    FarTarget("start +0.6L side", start_offset=(0.0, 0.6)),
    FarTarget("goal -0.6L side", goal_offset=(0.0, -0.6)),
    FarTarget("goal 0.5L beyond", goal_offset=(-0.5, 0.0)),
    FarTarget("shifted 0.8L", start_offset=(0.0, 0.8), goal_offset=(0.0, 0.8)),
)


@dataclass(frozen=True)
class ShapeRun:
    """Everything one shape's experiment measured.

    Attributes:
        shape: the data.
        protocol: ``"positions"`` or ``"velocities"``.
        rows: one dict per (method, held-out demo, target) with keys ``protocol``,
            ``method``, ``shape``, ``fold``, ``target``, ``coverage_2sigma`` (NaN without a
            distribution), ``rmse``, ``start_error``, ``goal_error``,
            ``ramp_shape_error``, ``similarity_shape_error`` (in [m]; ``rmse`` only for
            the held-out target, NaN otherwise), ``start_vel_error``, ``goal_vel_error``
            (in [m/s], against the requested velocities).
        times: method label -> median time of one ``generate`` in [s].
        fit_times: method label -> mean time of one ``fit`` in [s].
        motions: ``(method, fold, target)`` -> generated motion ``(n_steps, 2)`` in [m].
        targets: ``(fold, target)`` -> requested ``(start, goal)``, each ``(2,)`` in [m].
    """

    shape: LasaShape
    protocol: Protocol
    rows: tuple[dict[str, Any], ...]
    times: MappingProxyType[str, float]
    fit_times: MappingProxyType[str, float]
    motions: MappingProxyType[tuple[str, int, str], NDArray[np.float64]] = field(repr=False)
    targets: MappingProxyType[tuple[int, str], tuple[NDArray[np.float64], NDArray[np.float64]]] = (
        field(repr=False)
    )


def coverage(
    generator: Generator,
    y: NDArray[np.float64],
    start: NDArray[np.float64],
    goal: NDArray[np.float64],
    start_vel: NDArray[np.float64] | None,
    goal_vel: NDArray[np.float64] | None,
) -> float:
    """Fraction of ``y[1:-1]`` within the generator's ``mean +- 2 std``; NaN without one.

    The gaussian prior gives its posterior (``distribution``); ProMP its conditioned
    variance (``conditioned``, positions only).
    """
    if hasattr(generator, "distribution"):
        dist = generator.distribution(start, goal, start_vel, goal_vel)
        mean, std = np.asarray(dist.mean), np.asarray(dist.std)
    elif hasattr(generator, "conditioned"):
        cond = generator.conditioned(start, goal)
        s = np.linspace(0.0, 1.0, y.shape[0])
        mean = np.asarray(cond.mean_trajectory(s.copy()))
        std = np.sqrt(np.maximum(np.asarray(cond.var_trajectory(s.copy())), 0.0))
    else:
        return float("nan")
    inside = np.abs(y[1:-1] - mean[1:-1]) <= 2.0 * std[1:-1]
    return float(np.mean(inside))


def median_time(
    generator: Generator,
    start: ArrayLike,
    goal: ArrayLike,
    n_repeat: int,
    start_vel: ArrayLike | None = None,
    goal_vel: ArrayLike | None = None,
) -> float:
    """Median wall time in [s] of ``generator.generate(start, goal, ...)`` over ``n_repeat``
    calls.

    One warm-up call comes first (caches, lazy imports); ``time.perf_counter`` per call.
    """
    generator.generate(start, goal, start_vel, goal_vel)
    samples = np.empty(n_repeat)
    for k in range(n_repeat):
        t0 = time.perf_counter()
        generator.generate(start, goal, start_vel, goal_vel)
        samples[k] = time.perf_counter() - t0
    return float(np.median(samples))


def run_shape(
    shape: LasaShape,
    methods: Sequence[Method],
    *,
    protocol: Protocol = "positions",
    folds: Sequence[int] | None = None,
    far_targets: Sequence[FarTarget] = FAR_TARGETS,
    n_repeat: int = 20,
) -> ShapeRun:
    """Leave-one-out and far-target generation on one shape, for every method.

    Args:
        shape: the demonstrations, ``shape.Y`` of shape ``(n_demos, n_steps, 2)`` in [m].
        methods: the methods to compare (labels must be distinct).
        protocol: the boundary conditions of the held-out case (module docstring); far
            targets always use positions only.
        folds: indices of the held-out demonstrations; default all.
        far_targets: the targets of case (b).
        n_repeat: timed calls per method.

    Returns:
        :class:`ShapeRun`.
    """
    Y = shape.Y
    folds = list(range(Y.shape[0])) if folds is None else list(folds)
    rows: list[dict[str, Any]] = []
    times: dict[str, float] = {}
    fit_times: dict[str, float] = {}
    motions: dict[tuple[str, int, str], NDArray[np.float64]] = {}
    targets: dict[tuple[int, str], tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
    for i in folds:
        start, goal = Y[i, 0].copy(), Y[i, -1].copy()
        targets[(i, LOO_TARGET)] = (start, goal)
        for far in far_targets:
            targets[(i, far.name)] = far.apply(start, goal)
    for method in methods:
        label = method.label
        fit_total = 0.0
        for n_fold, i in enumerate(folds):
            train = np.delete(Y, i, axis=0)
            t0 = time.perf_counter()
            generator = method.fit(train, shape.dt)
            fit_total += time.perf_counter() - t0
            ref = Y[i]
            for target_name, (s, g) in ((k[1], v) for k, v in targets.items() if k[0] == i):
                loo = target_name == LOO_TARGET
                sv = gv = None
                if loo and protocol == "velocities":
                    sv, gv = start_velocity(ref, shape.dt), end_velocity(ref, shape.dt)
                y = generator.generate(s, g, sv, gv)
                motions[(label, i, target_name)] = y
                start_error, goal_error = endpoint_errors(y, s, g)
                start_vel_error, goal_vel_error = velocity_errors(y, shape.dt, sv, gv)
                rows.append(
                    {
                        "protocol": protocol,
                        "method": label,
                        "shape": shape.name,
                        "fold": i,
                        "target": target_name,
                        "rmse": rmse(y, ref) if loo else np.nan,
                        "coverage_2sigma": coverage(generator, ref, s, g, sv, gv)
                        if loo
                        else np.nan,
                        "start_error": start_error,
                        "goal_error": goal_error,
                        "start_vel_error": start_vel_error,
                        "goal_vel_error": goal_vel_error,
                        "ramp_shape_error": ramp_shape_error(y, ref),
                        "similarity_shape_error": similarity_shape_error(y, ref, s, g),
                    }
                )
            if n_fold == 0:
                s, g = targets[(i, LOO_TARGET)]
                sv = gv = None
                if protocol == "velocities":
                    sv, gv = start_velocity(ref, shape.dt), end_velocity(ref, shape.dt)
                times[label] = median_time(generator, s, g, n_repeat, sv, gv)
        fit_times[label] = fit_total / len(folds)
    return ShapeRun(
        shape=shape,
        protocol=protocol,
        rows=tuple(rows),
        times=MappingProxyType(times),
        fit_times=MappingProxyType(fit_times),
        motions=MappingProxyType(motions),
        targets=MappingProxyType(targets),
    )
