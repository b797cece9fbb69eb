"""Survivor selection that keeps the database average from rising (issue 15).

``EvolutionConfig.average_never_rises``: improvements first, then newcomers cheapest first
while the average of Fig. 4.3 stays at or below the previous generation's; the rest wait.
"""

from __future__ import annotations

import numpy as np
import pytest

from pcaimit.evolution import EvolutionConfig, Population, Primitive, select_survivors
from pcaimit.evolution.generation import termination_reason
from pcaimit.evolution.offspring import OffspringResult
from pcaimit.evolution.offspring_problem import OffspringTask


def _prim(cost: float, label: str, origin: str = "offspring") -> Primitive:
    return Primitive(np.zeros((3, 4)), np.zeros((3, 7)), cost, origin, 1, label)


def _task(index: int) -> OffspringTask:
    return OffspringTask(index, np.zeros(4), np.zeros(4), np.zeros((3, 3, 4)), 1)


def _result(index: int, cost: float | None) -> OffspringResult:
    prim = None if cost is None else _prim(cost, f"cs{index}")
    return OffspringResult(index, prim, "" if prim else "infeasible", 0.0, 1)


def _population(slot_costs: list[float | None], demo_costs=(10.0, 10.0)) -> Population:
    demos = tuple(_prim(c, f"demo{i}", "demonstration") for i, c in enumerate(demo_costs))
    slots = tuple(None if c is None else _prim(c, f"cs{i}") for i, c in enumerate(slot_costs))
    return Population(demos, slots, 1)


def _select(population, offspring: dict[int, float | None], average_never_rises: bool):
    tasks = [_task(i) for i in offspring]
    results = [_result(i, c) for i, c in offspring.items()]
    return select_survivors(population, tasks, results, average_never_rises=average_never_rises)


def test_newcomers_that_would_raise_the_average_wait():
    # demos 10, 10; slot 0 holds 10 (average 10). Slot 0 improves to 8; newcomers 11
    # (slot 1) and 30 (slot 2). With 8 and 11 the average is 39 / 4 = 9.75 <= 10; adding
    # 30 would give 13.8: slot 2 waits.
    population = _population([10.0, None, None, None])
    new, report = _select(population, {0: 8.0, 1: 11.0, 2: 30.0, 3: None}, True)
    assert [None if s is None else s.cost for s in new.slots] == [8.0, 11.0, None, None]
    assert report.accepted == 2 and report.deferred == 1
    assert report.rejected[2].startswith("deferred: 30 would raise the database average")
    assert report.rejected[3] == "infeasible"
    assert report.torque_avg == pytest.approx(9.75)
    assert report.torque_avg <= population.average_cost
    assert report.offspring_costs == {0: 8.0, 1: 11.0, 2: 30.0}


def test_without_the_rule_every_newcomer_enters_and_the_average_rises():
    population = _population([10.0, None, None, None])
    new, report = _select(population, {0: 8.0, 1: 11.0, 2: 30.0}, False)
    assert [None if s is None else s.cost for s in new.slots] == [8.0, 11.0, 30.0, None]
    assert report.deferred == 0
    assert report.torque_avg > population.average_cost


def test_cheapest_newcomers_first_and_ties_by_index():
    # average 10 over demos only; newcomers 12 (slot 0), 7 (slot 1), 12 (slot 2), 13 (3):
    # 7 enters (9), then 12 of slot 0 (9.75), then 12 of slot 2 (10.2 > 10) waits.
    population = _population([None, None, None, None])
    new, report = _select(population, {0: 12.0, 1: 7.0, 2: 12.0, 3: 13.0}, True)
    assert [None if s is None else s.cost for s in new.slots] == [12.0, 7.0, None, None]
    assert report.deferred == 2 and set(report.rejected) == {2, 3}


def test_a_generation_that_would_change_nothing_admits_all_newcomers():
    # no incumbent to improve and every newcomer above the average: spreading comes first
    population = _population([None, None], demo_costs=(5.0, 5.0))
    new, report = _select(population, {0: 9.0, 1: 20.0}, True)
    assert all(s is not None for s in new.slots)
    assert report.accepted == 2 and report.deferred == 0
    assert report.torque_avg > population.average_cost


def test_deferred_sets_count_as_spreading_for_the_termination_rule():
    from pcaimit.evolution import GenerationReport

    def report(generation, costs, deferred):
        return GenerationReport(generation, 3, 1, {}, 0, costs, 1.0, 0.5, 5, deferred=deferred)

    config = EvolutionConfig()
    first = report(1, {0: 10.0}, 0)
    rose = report(2, {0: 11.0}, 1)
    assert termination_reason([first, rose], config) is None
    assert termination_reason([first, report(2, {0: 11.0}, 0)], config) is not None


def test_the_setting_is_the_pcaimit_default_and_off_in_the_thesis_mode():
    assert EvolutionConfig().average_never_rises is True
    assert EvolutionConfig(method="thesis").average_never_rises is False
    with pytest.raises(Exception, match="average_never_rises: expected True or False"):
        EvolutionConfig(average_never_rises="yes")  # type: ignore[arg-type]
