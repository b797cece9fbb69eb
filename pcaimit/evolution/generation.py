"""One generation of the evolution (Section 3.3) and the loop with its termination rule (3.2.5).

A generation computes an offspring for every reachable condition set that has at least
``min_parents`` primitives within ``radius``, all from the population as it stood at the
start of the generation: the offspring are independent, so any ``map`` (a thread or
process pool's, Prefect's, Dask's) may compute them, and the result does not depend on the
executor or the order. Survivor selection then fills empty slots and overwrites a slot only
with a cheaper offspring; demonstrations are never replaced.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from pcaimit.blas_threads import blas_threads
from pcaimit.errors import InvalidValueError
from pcaimit.evolution.config import EvolutionConfig
from pcaimit.evolution.offspring import OffspringResult, OffspringTask, make_offspring
from pcaimit.evolution.population import Population, Primitive
from pcaimit.robot.arm import Arm
from pcaimit.workspace.condition_sets import ConditionSets, distance_weighted_q_E

__all__ = [
    "CostRise",
    "EvolutionResult",
    "GenerationCallback",
    "GenerationOutcome",
    "GenerationReport",
    "MapFunction",
    "OffspringPlan",
    "evolve",
    "evolve_generation",
    "offspring_average_rose",
    "offspring_tasks",
    "select_survivors",
    "termination_reason",
]

#: A ``map``-like callable: ``map_fn(work, tasks)`` returns ``work(task)`` for every task, in
#: any order (results are matched to tasks by condition-set index). ``work`` is a picklable
#: :func:`functools.partial` of :func:`make_offspring`, so a process pool, Dask or a Prefect
#: task can run it.
MapFunction = Callable[
    [Callable[[OffspringTask], OffspringResult], Iterable[OffspringTask]], Iterable[OffspringResult]
]


@dataclass(frozen=True)
class GenerationReport:
    """What one generation did.

    Attributes:
        generation: its number (1 for the first).
        tried: condition sets that had enough parents.
        accepted: offspring that filled an empty slot or beat the incumbent.
        rejected: ``{condition set: reason}`` for offspring that were not kept
            (infeasible, or not cheaper than the incumbent).
        waiting: condition sets with fewer than ``min_parents`` parents.
        offspring_costs: ``{condition set: cost}`` of every feasible offspring of this
            generation (kept or not), [N^2 m^2 s].
        torque_avg: average torque cost of the database after the generation, [N^2 m^2 s].
        coverage: fraction of the reachable condition sets holding a primitive.
        n_primitives: demonstrations plus filled slots.
        n_fallback: feasible offspring for which Eq. 3.2 could not meet the boundary
            conditions within Eq. 3.6 in some dimension (``method="thesis"``; see
            :mod:`pcaimit.evolution.thesis_offspring`).
        deferred: offspring of empty condition sets left out because they would have
            raised the database average (:attr:`EvolutionConfig.average_never_rises`);
            they are also in ``rejected``.
    """

    generation: int
    tried: int
    accepted: int
    rejected: dict[int, str]
    waiting: int
    offspring_costs: dict[int, float]
    torque_avg: float
    coverage: float
    n_primitives: int
    n_fallback: int = 0
    deferred: int = 0


class OffspringPlan(NamedTuple):
    """The independent offspring tasks of a generation (:func:`offspring_tasks`).

    Attributes:
        tasks: one task per condition set that has enough parents.
        waiting: condition sets with fewer than ``min_parents`` parents.
    """

    tasks: list[OffspringTask]
    waiting: int


class GenerationOutcome(NamedTuple):
    """The database after a generation and what the generation did."""

    population: Population
    report: GenerationReport


class CostRise(NamedTuple):
    """The offspring average of two generations over the condition sets both produced
    (:func:`offspring_average_rose`), [N^2 m^2 s]."""

    previous: float
    current: float
    n_sets: int


#: Called after every generation, an idle one included, with its report and the database
#: as it stands after it (unchanged when the generation accepted nothing).
GenerationCallback = Callable[[GenerationReport, Population], None]


@dataclass(frozen=True)
class EvolutionResult:
    """The evolved population, one report per generation and why the loop stopped."""

    population: Population
    reports: tuple[GenerationReport, ...]
    stop_reason: str
    history: tuple[Population, ...] = field(default=(), repr=False)


def offspring_tasks(
    population: Population,
    condition_sets: ConditionSets,
    config: EvolutionConfig,
    arm: Arm,
    start: NDArray[np.float64],
) -> OffspringPlan:
    """The independent offspring tasks of the next generation, and how many sets wait.

    Condition sets are the reachable ones of ``condition_sets`` in order; slot ``j`` of the
    population belongs to the ``j``-th reachable set.
    """
    prims = population.primitives
    P = np.stack([p.p for p in prims])
    targets = P[:, -1, :]
    kept = np.flatnonzero(condition_sets.reachable)
    tasks: list[OffspringTask] = []
    waiting = 0
    generation = population.generation + 1
    for j, i in enumerate(kept):
        xyz = condition_sets.xyz[i]
        near = np.linalg.norm(targets[:, :3] - xyz, axis=1) <= config.radius + 1e-12
        if int(near.sum()) < config.min_parents:
            waiting += 1
            continue
        q_E = distance_weighted_q_E(targets[near], xyz)  # docs/method.md
        if not bool(arm.reachable(np.append(xyz, q_E))):
            snapped = condition_sets.nearest_feasible_q_E(int(i), q_E)
            if snapped is None:  # pragma: no cover - reachable sets have a feasible q_E
                continue
            q_E = snapped
        tasks.append(
            OffspringTask(
                index=j,
                target=np.append(xyz, q_E),
                start=np.asarray(start, dtype=np.float64),
                parents=P[near],
                generation=generation,
            )
        )
    return OffspringPlan(tasks, waiting)


def select_survivors(
    population: Population,
    tasks: Sequence[OffspringTask],
    results: Iterable[OffspringResult],
    *,
    waiting: int = 0,
    average_never_rises: bool = False,
) -> GenerationOutcome:
    """Survivor selection (Section 3.2.4) and the generation's report.

    An offspring fills an empty slot or replaces an incumbent only if it is cheaper;
    demonstrations are never touched. Results are matched to tasks by condition-set index,
    so their order does not matter.

    With ``average_never_rises`` the improvements of incumbents are kept first, then the
    offspring of empty slots are admitted cheapest first (ties by condition-set index) as
    long as the database average (:attr:`Population.average_cost`) stays at or below the
    one at the start of the generation; the rest are deferred (reported in ``rejected``
    and counted in :attr:`GenerationReport.deferred`) and computed again in the next
    generation. A generation that would then accept nothing admits all of them, so that
    the database still spreads.

    Args:
        population: the database at the start of the generation.
        tasks: the generation's tasks (:func:`offspring_tasks`).
        results: one :class:`OffspringResult` per task, in any order.
        waiting: condition sets that had too few parents (for the report).
        average_never_rises: keep the database average from rising (see above;
            :attr:`EvolutionConfig.average_never_rises`).
    """
    by_index: dict[int, OffspringResult] = {r.index: r for r in results}
    missing = [t.index for t in tasks if t.index not in by_index]
    if missing:
        raise InvalidValueError(f"results: no offspring result for condition sets {missing}")
    slots = list(population.slots)
    accepted = 0
    rejected: dict[int, str] = {}
    costs: dict[int, float] = {}
    newcomers: list[tuple[float, int, Primitive]] = []
    for task in tasks:
        res = by_index[task.index]
        incumbent = slots[task.index]
        if res.primitive is None:
            rejected[task.index] = res.reason
            continue
        costs[task.index] = res.primitive.cost
        if incumbent is not None and not res.primitive.cost < incumbent.cost:
            rejected[task.index] = (
                f"not cheaper: {res.primitive.cost:.6g} >= incumbent {incumbent.cost:.6g}"
            )
        elif incumbent is None and average_never_rises:
            newcomers.append((res.primitive.cost, task.index, res.primitive))
        else:
            slots[task.index] = res.primitive
            accepted += 1
    newcomers.sort(key=lambda c: c[:2])
    n_in = 0
    ceiling = population.average_cost
    while n_in < len(newcomers):
        trial = list(slots)
        for _, index, prim in newcomers[: n_in + 1]:
            trial[index] = prim
        if population.with_slots(tuple(trial), population.generation).average_cost > ceiling:
            break
        n_in += 1
    if accepted == 0 and n_in == 0:
        n_in = len(newcomers)  # nothing else would change: spreading comes first
    for _, index, prim in newcomers[:n_in]:
        slots[index] = prim
    for cost, index, _ in newcomers[n_in:]:
        rejected[index] = (
            f"deferred: {cost:.6g} would raise the database average above {ceiling:.6g}"
        )
    accepted += n_in
    deferred = len(newcomers) - n_in
    new = population.with_slots(tuple(slots), population.generation + 1)
    report = GenerationReport(
        generation=new.generation,
        tried=len(tasks),
        accepted=accepted,
        rejected=rejected,
        waiting=waiting,
        offspring_costs=costs,
        torque_avg=new.average_cost,
        coverage=new.coverage,
        n_primitives=len(new.primitives),
        n_fallback=sum(bool(by_index[t.index].fallback) for t in tasks if t.index in costs),
        deferred=deferred,
    )
    return GenerationOutcome(new, report)


def evolve_generation(
    population: Population,
    condition_sets: ConditionSets,
    config: EvolutionConfig,
    arm: Arm,
    *,
    start: NDArray[np.float64],
    dt: float,
    map_fn: MapFunction | None = None,
) -> GenerationOutcome:
    """One generation: ``(database, config, arm) -> (database, GenerationReport)``.

    :func:`offspring_tasks`, then ``map_fn(make_offspring, tasks)``, then
    :func:`select_survivors`.

    Args:
        population: the database at the start of the generation.
        condition_sets: all condition sets of the workspace (reachable ones have slots).
        config: evolution settings.
        arm: the robot.
        start: the common start position ``[x, y, z, q_E]``, shape ``(4,)``.
        dt: sampling period of the primitives in [s].
        map_fn: a ``map``-like callable (``executor.map``); default the builtin ``map``.
            Results are matched to tasks by index, so the order does not matter.
    """
    tasks, waiting = offspring_tasks(population, condition_sets, config, arm, start)
    work = partial(make_offspring, config=config, arm=arm, dt=dt)
    mapper: Any = map if map_fn is None else map_fn
    return select_survivors(
        population,
        tasks,
        list(mapper(work, tasks)),
        waiting=waiting,
        average_never_rises=config.average_never_rises,
    )


def offspring_average_rose(
    previous: GenerationReport, current: GenerationReport
) -> CostRise | None:
    """The termination test of Section 3.2.5, like for like.

    Compares the mean cost of the offspring of two consecutive generations over the
    condition sets that produced a feasible offspring in both.

    Returns:
        the two means and the number of sets if the current one is worse, else ``None``.
    """
    common = sorted(set(previous.offspring_costs) & set(current.offspring_costs))
    if not common:
        return None
    before = float(np.mean([previous.offspring_costs[i] for i in common]))
    now = float(np.mean([current.offspring_costs[i] for i in common]))
    return CostRise(before, now, len(common)) if now > before else None


def termination_reason(reports: Sequence[GenerationReport], config: EvolutionConfig) -> str | None:
    """Why the evolution stops after the last of ``reports``, or ``None`` to go on.

    The rule of Section 3.2.5 as pcaimit reads it (see :func:`evolve`): a generation that
    accepted nothing; once the database no longer spreads (the generation filled no new
    condition set), the offspring average rising like for like
    (:func:`offspring_average_rose`, if ``config.stop_when_worse``); the generation cap.
    With ``config.method == "thesis"`` the literal rule instead: the average torque cost
    of the database (``torque_avg``) worse than after the previous generation.
    """
    if not reports:
        return None
    last = reports[-1]
    if last.accepted == 0:
        return f"generation {last.generation} changed nothing"
    if config.method == "thesis":
        if config.stop_when_worse and len(reports) >= 2:
            before = reports[-2].torque_avg
            if last.torque_avg > before:
                return (
                    f"generation {last.generation}: database average torque cost rose from "
                    f"{before:.6g} to {last.torque_avg:.6g} (Section 3.2.5)"
                )
        if last.generation >= config.max_generations:
            return f"generation cap ({config.max_generations})"
        return None
    spreading = len(reports) < 2 or last.coverage > reports[-2].coverage or last.deferred > 0
    rose = offspring_average_rose(reports[-2], last) if not spreading else None
    if config.stop_when_worse and rose is not None:
        return (
            f"generation {last.generation}: offspring average on the {rose.n_sets} condition "
            f"sets of both generations rose from {rose.previous:.6g} to {rose.current:.6g}"
        )
    if last.generation >= config.max_generations:
        return f"generation cap ({config.max_generations})"
    return None


def evolve(
    demonstrations: tuple[Primitive, ...],
    condition_sets: ConditionSets,
    config: EvolutionConfig,
    arm: Arm,
    *,
    start: NDArray[np.float64],
    dt: float,
    map_fn: MapFunction | None = None,
    on_generation: GenerationCallback | None = None,
) -> EvolutionResult:
    """Run generations until the termination rule of Section 3.2.5 stops them.

    This is the one driver of the evolution: the command line's process pool, the Prefect
    flow (each offspring a cached task) and Dask only supply ``map_fn``.

    Section 3.2.5: "if the average of the current generation is worse than that of the
    previous generation ... the evolutionary learning process is terminated". The average
    of the whole database is not a usable test (filling a new, farther condition set
    raises it even when every offspring improves), so pcaimit compares the offspring of
    two consecutive generations over the condition sets both produced
    (:func:`offspring_average_rose`), and only once a generation fills no new condition
    set: while the database still spreads, the offspring of a set are re-optimised from a
    changing parent set and their average moves by a few 0.01 % either way (measured), which
    stopped the shelf case at 57 % coverage. A generation whose offspring of empty sets
    were deferred (:attr:`EvolutionConfig.average_never_rises`) counts as spreading. The
    generation that fails the test is kept
    (its accepted offspring are improvements) and the loop stops. It also stops when a
    generation changes nothing, and after ``config.max_generations``.

    The generations run with numpy's and scipy's BLAS on one thread
    (:func:`pcaimit.blas_threads.blas_threads`; the problems are tiny, and a second BLAS
    thread only takes a core from the other worker); the threads there were are restored
    at the end. Worker processes limit their own
    (:func:`~pcaimit.blas_threads.limit_worker_blas_threads`).

    Args:
        demonstrations: the demonstrations as primitives (generation 0).
        condition_sets: all condition sets of the workspace (reachable ones get slots).
        config: evolution settings.
        arm: the robot.
        start: the common start position ``[x, y, z, q_E]``, shape ``(4,)``.
        dt: sampling period of the primitives in [s].
        map_fn: computes the offspring of a generation (:data:`MapFunction`); default the
            builtin ``map``.
        on_generation: called after every generation (:data:`GenerationCallback`).

    Returns:
        the final population, the reports of the generations that accepted an offspring,
        the stop reason and the population after generation 0 and every kept generation.
    """
    population = Population(demonstrations, (None,) * condition_sets.n_reachable, 0)
    reports: list[GenerationReport] = []
    history = [population]
    with blas_threads(1):  # tiny problems: a second BLAS thread only takes a core
        while True:
            new, report = evolve_generation(
                population, condition_sets, config, arm, start=start, dt=dt, map_fn=map_fn
            )
            if report.accepted > 0:  # a generation that changed nothing is not kept
                population = new
                history.append(population)
            reports.append(report)
            if on_generation is not None:
                on_generation(report, population)
            stop = termination_reason(reports, config)
            if stop is not None:
                break
    kept = tuple(r for r in reports if r.accepted > 0)
    return EvolutionResult(population, kept, stop, tuple(history))
