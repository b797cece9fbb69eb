"""The experiment of the comparison (thesis Fig. 2.3/2.4) on one LASA shape.

For every held-out demonstration ``i`` (leave-one-out), every method is fitted on the
other demonstrations and asked for

(a) the held-out demonstration from its own boundary conditions: start and goal position
    of demonstration ``i``, zero start and goal velocity;
(b) motions to far targets (:data:`FAR_TARGETS`): start and goal moved by amounts of the
    order of the motion's own size ``L = ||start - goal||`` from demonstration ``i``'s.

Errors (:mod:`pcaimit.comparison.metrics`) are taken against demonstration ``i``: RMSE
and endpoint errors for (a); endpoint errors and the two shape errors for (b); for both,
the end velocities against the requested zero. The time
per generated motion is the median over ``n_repeat`` calls of ``generate`` (after one
warm-up call) for the first held-out demonstration, every method in the same process.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, NamedTuple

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

__all__ = [
    "FAR_TARGETS",
    "LOO_TARGET",
    "Endpoints",
    "FarTarget",
    "ShapeRun",
    "median_time",
    "run_shape",
]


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
        rows: one dict per (method, held-out demo, target) with keys ``method``,
            ``shape``, ``fold``, ``target``, ``rmse``, ``start_error``, ``goal_error``,
            ``ramp_shape_error``, ``similarity_shape_error`` (in [m]; ``rmse`` only for
            the held-out target, NaN otherwise), ``start_vel_error``, ``goal_vel_error``
            (in [m/s], against zero).
        times: method label -> median time of one ``generate`` in [s].
        fit_times: method label -> mean time of one ``fit`` in [s].
        motions: ``(method, fold, target)`` -> generated motion ``(n_steps, 2)`` in [m].
        targets: ``(fold, target)`` -> requested ``(start, goal)``, each ``(2,)`` in [m].
    """

    shape: LasaShape
    rows: tuple[dict[str, Any], ...]
    times: MappingProxyType[str, float]
    fit_times: MappingProxyType[str, float]
    motions: MappingProxyType[tuple[str, int, str], NDArray[np.float64]] = field(repr=False)
    targets: MappingProxyType[tuple[int, str], tuple[NDArray[np.float64], NDArray[np.float64]]] = (
        field(repr=False)
    )


def median_time(generator: Generator, start: ArrayLike, goal: ArrayLike, n_repeat: int) -> float:
    """Median wall time in [s] of ``generator.generate(start, goal)`` over ``n_repeat`` calls.

    One warm-up call comes first (caches, lazy imports); ``time.perf_counter`` per call.
    """
    generator.generate(start, goal)
    samples = np.empty(n_repeat)
    for k in range(n_repeat):
        t0 = time.perf_counter()
        generator.generate(start, goal)
        samples[k] = time.perf_counter() - t0
    return float(np.median(samples))


def run_shape(
    shape: LasaShape,
    methods: Sequence[Method],
    *,
    folds: Sequence[int] | None = None,
    far_targets: Sequence[FarTarget] = FAR_TARGETS,
    n_repeat: int = 20,
) -> ShapeRun:
    """Leave-one-out and far-target generation on one shape, for every method.

    Args:
        shape: the demonstrations, ``shape.Y`` of shape ``(n_demos, n_steps, 2)`` in [m].
        methods: the methods to compare (labels must be distinct).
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
                y = generator.generate(s, g)
                motions[(label, i, target_name)] = y
                start_error, goal_error = endpoint_errors(y, s, g)
                start_vel_error, goal_vel_error = velocity_errors(y, shape.dt)
                rows.append(
                    {
                        "method": label,
                        "shape": shape.name,
                        "fold": i,
                        "target": target_name,
                        "rmse": rmse(y, ref) if target_name == LOO_TARGET else np.nan,
                        "start_error": start_error,
                        "goal_error": goal_error,
                        "start_vel_error": start_vel_error,
                        "goal_vel_error": goal_vel_error,
                        "ramp_shape_error": ramp_shape_error(y, ref),
                        "similarity_shape_error": similarity_shape_error(y, ref, s, g),
                    }
                )
            if n_fold == 0:
                times[label] = median_time(generator, *targets[(i, LOO_TARGET)], n_repeat)
        fit_times[label] = fit_total / len(folds)
    return ShapeRun(
        shape=shape,
        rows=tuple(rows),
        times=MappingProxyType(times),
        fit_times=MappingProxyType(fit_times),
        motions=MappingProxyType(motions),
        targets=MappingProxyType(targets),
    )
