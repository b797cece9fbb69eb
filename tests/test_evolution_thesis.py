"""The literal thesis method: Eq. 3.2-3.6 as written and the termination rule of 3.2.5."""

from __future__ import annotations

import numpy as np

from pcaimit.evolution import EvolutionConfig, GenerationReport, Primitive, make_offspring
from pcaimit.evolution.generation import termination_reason
from pcaimit.evolution.offspring import OffspringTask
from pcaimit.evolution.thesis_offspring import BoundaryLine, boundary_line, thesis_problem
from pcaimit.reconstruction.boundary_conditions import boundary_functional
from pcaimit.reconstruction.pca_basis import pca_per_dimension
from pcaimit.robot import Arm

DT = 0.04
N_STEPS = 101


def smooth_parents(rng: np.random.Generator, n: int) -> np.ndarray:
    """Reaches with random shape terms whose end values and slopes differ between parents, so
    that ``L Phi`` has rank 4 (rest-to-rest parents with one start have rank 2: the rows of
    the start position and the velocities are zero for every component)."""
    s = np.linspace(0, 1, N_STEPS)[:, None]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    start = np.array([0.1, -0.2, -0.4, -0.3])
    out = []
    for _ in range(n):
        goal = np.array([0.3, -0.15, -0.25, -0.35]) + rng.normal(0, 0.02, 4)
        shape = rng.normal(0, 0.01, 4) * (1 - s) + sum(
            rng.normal(0, 0.01, 4) * np.sin(j * np.pi * s / 2) for j in range(1, 5)
        )
        out.append(start + (goal - start) * mj + shape)
    return np.array(out)


def task_from(parents: np.ndarray) -> OffspringTask:
    start = parents[:, 0].mean(axis=0)
    target = parents[:, -1].mean(axis=0) + np.array([0.01, -0.01, 0.005, 0.02])
    return OffspringTask(0, target, start, parents, 1)


CONFIG = EvolutionConfig(method="thesis")


def test_literal_eq_3_2_meets_the_boundary_conditions_with_one_free_coefficient():
    task = task_from(smooth_parents(np.random.default_rng(0), 8))
    problem, fallback, lines = thesis_problem(task, CONFIG)
    assert fallback == {}
    assert sorted(lines) == [0, 1, 2, 3]
    L = boundary_functional(N_STEPS)
    b = np.stack([task.start, task.target, np.zeros(4), np.zeros(4)], axis=1)
    fit = pca_per_dimension(task.parents, 4)
    assert problem.free.reshape(4, -1).sum(axis=1).tolist() == [1, 1, 1, 1]
    for z in (-1.0, 0.0, 0.37, 1.0):
        p = problem.trajectory(np.full(problem.free.size, z) * problem.free)
        np.testing.assert_allclose(L @ p, b.T, atol=1e-9)  # Eq. 2.5 exactly, no curve fitting
        for k, line in lines.items():
            s = problem.gamma0[k, 0] + problem.sigma[k, 0] * z
            gamma = line.point + s * line.direction  # the 5 coefficients of Eq. 3.2
            literal = fit.mean[:, k] + fit.components[k].T @ gamma[:4] + gamma[4]
            np.testing.assert_allclose(p[:, k], literal, atol=1e-12)


def test_coefficients_stay_within_eq_3_6_and_fail_just_outside():
    task = task_from(smooth_parents(np.random.default_rng(1), 8))
    fit = pca_per_dimension(task.parents, 4)
    L = boundary_functional(N_STEPS)
    phi = np.column_stack([fit.components[0].T, np.ones(N_STEPS)])
    A = L @ phi
    r = np.array([task.start[0], task.target[0], 0, 0]) - L @ fit.mean[:, 0]
    g0 = np.append(np.linalg.lstsq(A[:, :4], r, rcond=None)[0], 0.0)
    sigma = np.array([0.05, 0.05, 0.01, 0.01, 0.01])
    line = boundary_line(A, r, g0, sigma)
    assert isinstance(line, BoundaryLine) and line.lower < line.upper
    for s in np.linspace(line.lower, line.upper, 7):
        gamma = line.point + s * line.direction
        np.testing.assert_allclose(A @ gamma, r, atol=1e-9)
        assert np.all(np.abs(gamma - g0) <= sigma + 1e-12)
    outside = line.point + (line.upper + 1e-3) * line.direction
    assert np.any(np.abs(outside - g0) > sigma)  # the interval is tight


def test_no_line_when_rank_deficient_or_the_bounds_are_missed():
    A = np.zeros((4, 5))
    A[:, :3] = np.random.default_rng(2).normal(size=(4, 3))
    assert boundary_line(A, np.ones(4), np.zeros(5), np.ones(5)) == "rank 3 < 4"
    A = np.random.default_rng(3).normal(size=(4, 5))
    r = A @ np.full(5, 10.0)  # exact solutions far from gamma0 = 0
    assert boundary_line(A, r, np.zeros(5), np.full(5, 1e-3)) == (
        "the exact solutions miss the bounds of Eq. 3.6"
    )


def test_few_parents_use_the_documented_fallback_and_still_meet_the_conditions():
    arm = Arm.default()
    start = arm.augmented(arm.rest_posture)
    s = np.linspace(0, 1, N_STEPS)[:, None]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    goals = [
        np.array([0.3 + 0.01 * i, -0.15 + 0.02 * i, -0.25 - 0.01 * i**2, -0.3 + 0.05 * i])
        for i in range(3)
    ]
    parents = np.array([start + (g - start) * mj for g in goals])
    task = OffspringTask(0, np.array([0.31, -0.13, -0.25, -0.3]), start, parents, 1)
    problem, fallback, _ = thesis_problem(task, CONFIG)
    assert set(fallback) == {0, 1, 2, 3} and all(v.startswith("rank") for v in fallback.values())
    p = problem.trajectory(np.zeros(problem.free.size))
    L = boundary_functional(N_STEPS)
    b = np.stack([task.start, task.target, np.zeros(4), np.zeros(4)], axis=1)
    np.testing.assert_allclose(L @ p, b.T, atol=1e-9)
    res = make_offspring(task, config=EvolutionConfig(method="thesis", max_iterations=3), arm=arm,
                         dt=DT)  # fmt: skip
    assert res.primitive is not None and set(res.fallback) == {0, 1, 2, 3}


def _report(generation: int, torque_avg: float, coverage: float) -> GenerationReport:
    return GenerationReport(generation, 3, 1, {}, 0, {0: torque_avg}, torque_avg, coverage, 5)


def test_literal_termination_rule_stops_when_the_database_average_gets_worse():
    falling = [_report(1, 50.0, 0.5), _report(2, 48.0, 0.8)]
    rising = [_report(1, 50.0, 0.5), _report(2, 50.5, 0.8)]  # worse while still spreading
    assert termination_reason(falling, CONFIG) is None
    assert termination_reason(rising, CONFIG) == (
        "generation 2: database average torque cost rose from 50 to 50.5 (Section 3.2.5)"
    )
    # pcaimit's reading goes on while the database spreads
    assert termination_reason(rising, EvolutionConfig()) is None
    assert (
        termination_reason(rising, EvolutionConfig(method="thesis", stop_when_worse=False)) is None
    )
    cap = EvolutionConfig(method="thesis", max_generations=2)
    assert termination_reason(falling, cap) == "generation cap (2)"


def test_thesis_method_runs_end_to_end_and_counts_the_fallback():
    from pcaimit.evolution import evolve
    from pcaimit.workspace import Workspace, find_condition_sets

    arm = Arm.default()
    start = arm.augmented(arm.rest_posture)
    s = np.linspace(0, 1, N_STEPS)[:, None]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    rng = np.random.default_rng(4)
    demos = []
    for i in range(6):
        goal = np.array([0.3, -0.15, -0.25, -0.35]) + rng.uniform(-0.04, 0.04, 4) * [1, 1, 0, 1]
        p = start + (goal - start) * mj + rng.normal(0, 0.01, 4) * np.sin(np.pi * s)
        q = arm.ik(p)
        demos.append(Primitive(p, q, arm.torque_cost(q, DT), "demonstration", 0, f"d{i}"))
    cs = find_condition_sets(Workspace("tiny", (0.25, -0.2, -0.25), (0.35, -0.1, -0.25)), arm)
    config = EvolutionConfig(method="thesis", max_generations=2, max_iterations=5)
    result = evolve(tuple(demos), cs, config, arm, start=start, dt=DT)
    first = result.reports[0]
    from pcaimit.evolution import Population, offspring_tasks

    tasks = offspring_tasks(Population(tuple(demos), (None,) * cs.n_reachable), cs, config, arm,
                            start).tasks  # fmt: skip
    expected = sum(
        bool(thesis_problem(t, config).fallback) for t in tasks if t.index in first.offspring_costs
    )
    assert first.n_fallback == expected
    assert expected > 0  # these smooth rest-to-rest parents give L Phi rank < 4
    assert result.stop_reason.startswith(("generation cap", "generation 2"))
