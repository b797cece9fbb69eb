"""Invariants of the evolutionary process (Chapter 3) on a tiny workspace."""

from __future__ import annotations

import itertools
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

from pcaimit import InvalidValueError
from pcaimit.derivative import derivative
from pcaimit.evolution import (
    EvolutionConfig,
    OffspringTask,
    Population,
    Primitive,
    evolve,
    evolve_generation,
    make_offspring,
    offspring_tasks,
)
from pcaimit.evolution.offspring import offspring_problem
from pcaimit.robot import Arm
from pcaimit.workspace import Workspace, find_condition_sets
from pcaimit.workspace.condition_sets import distance_weighted_q_E as condition_set_q_E

DT = 0.04
N_STEPS = 101


def robot_demos(arm: Arm, rng: np.random.Generator, n: int = 7) -> tuple[Primitive, ...]:
    """Reaches made on the robot itself: minimum-jerk wrist paths with a slight lift."""
    start = arm.augmented(arm.rest_posture)
    s = np.linspace(0, 1, N_STEPS)[:, None]
    mj = 10 * s**3 - 15 * s**4 + 6 * s**5
    out = []
    while len(out) < n:
        goal = np.array(
            [
                rng.uniform(0.24, 0.36),
                rng.uniform(-0.21, -0.09),
                -0.25 + rng.normal(0, 0.004),
                rng.uniform(-0.5, -0.2),
            ]
        )
        bump = np.array([0, 0, rng.uniform(0.02, 0.06), rng.normal(0, 0.05)]) * np.sin(np.pi * s)
        p = start + (goal - start) * mj + bump
        q = arm.ik(p)
        out.append(
            Primitive(
                p=p,
                q=q,
                cost=arm.torque_cost(q, DT),
                origin="demonstration",
                generation=0,
                label=f"demo{len(out)}",
            )
        )
    return tuple(out)


@pytest.fixture(scope="module")
def setup():
    arm = Arm.default()
    demos = robot_demos(arm, np.random.default_rng(7))
    ws = Workspace("tiny", (0.25, -0.2, -0.25), (0.35, -0.1, -0.25))
    cs = find_condition_sets(ws, arm)
    config = EvolutionConfig(max_generations=3, max_iterations=4)
    start = arm.augmented(arm.rest_posture)
    return arm, demos, cs, config, start


@pytest.fixture(scope="module")
def result(setup):
    arm, demos, cs, config, start = setup
    return evolve(demos, cs, config, arm, start=start, dt=DT)


def test_demonstrations_are_never_replaced(result, setup):
    _, demos, _, _, _ = setup
    assert len(result.history) == len(result.reports) + 1
    for pop in result.history:
        assert pop.demonstrations == demos
        for got, want in zip(pop.demonstrations, demos, strict=True):
            assert got is want


def test_accepted_offspring_are_always_cheaper(result):
    assert result.reports, "the evolution must run at least one generation"
    for before, after in zip(result.history, result.history[1:], strict=False):
        for old, new in zip(before.slots, after.slots, strict=True):
            if old is not None and new is not old:
                assert new is not None and new.cost < old.cost
            if old is not None:
                assert new is not None  # a filled slot never empties


def test_boundary_conditions_hold_exactly_in_every_offspring(result, setup):
    arm, _, cs, _, start = setup
    kept = cs.xyz[cs.reachable]
    filled = [(j, s) for j, s in enumerate(result.population.slots) if s is not None]
    assert filled
    for j, prim in filled:
        np.testing.assert_allclose(prim.p[0], start, atol=1e-9)
        np.testing.assert_allclose(prim.p[-1, :3], kept[j], atol=1e-9)
        v = derivative(prim.p, DT)
        np.testing.assert_allclose(v[[0, -1]], 0.0, atol=1e-9)
        # the joint trajectory is the inverse kinematics of p, within the limits
        np.testing.assert_allclose(arm.augmented(prim.q), prim.p, atol=1e-9)
        assert np.all(prim.q >= arm.lower - 1e-12) and np.all(prim.q <= arm.upper + 1e-12)


def test_coverage_grows_and_average_cost_falls(result):
    coverage = [r.coverage for r in result.reports]
    assert coverage[0] > 0.0
    assert all(b >= a for a, b in itertools.pairwise(coverage))
    # EvolutionConfig.average_never_rises (the default): the database average of Fig. 4.3
    # never rises, from the demonstrations' on (tests/test_evolution_average.py)
    curve = [result.history[0].average_cost] + [r.torque_avg for r in result.reports]
    assert all(b <= a for a, b in itertools.pairwise(curve)), curve
    for r in result.reports:
        assert r.tried == r.accepted + len(r.rejected)
        assert r.n_primitives == 7 + round(r.coverage * 5)


def test_deterministic_and_executor_independent(setup, result):
    arm, demos, cs, config, start = setup
    again = evolve(demos, cs, config, arm, start=start, dt=DT)
    with ThreadPoolExecutor(max_workers=2) as pool:
        threaded = evolve(demos, cs, config, arm, start=start, dt=DT, map_fn=pool.map)
    with ProcessPoolExecutor(max_workers=2) as procs:  # the Arm travels by pickle
        processes = evolve(demos, cs, config, arm, start=start, dt=DT, map_fn=procs.map)

    # reversed order of evaluation: the result must not depend on it
    def reversed_map(fn, tasks):
        tasks = list(tasks)
        return reversed([fn(t) for t in reversed(tasks)])

    backwards = evolve(demos, cs, config, arm, start=start, dt=DT, map_fn=reversed_map)
    for other in (again, threaded, processes, backwards):
        assert other.stop_reason == result.stop_reason
        for a, b in zip(result.population.slots, other.population.slots, strict=True):
            assert (a is None) == (b is None)
            if a is not None:
                np.testing.assert_array_equal(a.p, b.p)
                np.testing.assert_array_equal(a.q, b.q)
                assert a.cost == b.cost


def test_optimisation_lowers_the_cost_from_the_ridge_start(setup):
    arm, demos, cs, _config, start = setup
    pop = Population(demos, (None,) * cs.n_reachable, 0)
    # without the peak/mean constraint: these minimum-jerk parents leave it no room
    config = EvolutionConfig(max_iterations=10, peak_mean_tolerance=None)
    tasks, _ = offspring_tasks(pop, cs, config, arm, start)
    res = make_offspring(tasks[0], config=config, arm=arm, dt=DT)
    assert res.primitive is not None and res.reason == ""
    assert res.primitive.cost < res.initial_cost
    assert res.n_evaluations > 1


def test_the_start_is_evaluated_once(setup, monkeypatch):
    """L-BFGS-B's first point is the ridge start that make_offspring has just evaluated:
    it is not evaluated again (11 % fewer evaluations in the shelf case's evolution)."""
    from pcaimit.evolution.offspring_problem import OffspringProblem

    arm, demos, cs, _config, start = setup
    pop = Population(demos, (None,) * cs.n_reachable, 0)
    config = EvolutionConfig(max_iterations=10, peak_mean_tolerance=None)
    tasks, _ = offspring_tasks(pop, cs, config, arm, start)
    evaluate = OffspringProblem.cost_and_gradient
    points: list[np.ndarray] = []

    def counted(self, z, *args, **kwargs):
        points.append(np.array(z))
        return evaluate(self, z, *args, **kwargs)

    monkeypatch.setattr(OffspringProblem, "cost_and_gradient", counted)
    res = make_offspring(tasks[0], config=config, arm=arm, dt=DT)
    assert res.primitive is not None and res.n_evaluations > 1
    # the start, then one call per evaluation of the optimiser but its first
    assert len(points) == res.n_evaluations
    assert not any(np.array_equal(z, points[0]) for z in points[1:])

    # what makes skipping it exact: an evaluation is a pure function of the point
    monkeypatch.setattr(OffspringProblem, "cost_and_gradient", evaluate)
    problem = offspring_problem(tasks[0], config, dt=DT)
    first, second = (problem.cost_and_gradient(points[0], arm, DT) for _ in range(2))
    assert first is not None and second is not None
    assert first[0] == second[0]
    np.testing.assert_array_equal(first[1], second[1])


def test_offspring_gradient_matches_finite_differences(setup):
    arm, demos, cs, config, start = setup
    pop = Population(demos, (None,) * cs.n_reachable, 0)
    tasks, _ = offspring_tasks(pop, cs, config, arm, start)
    problem = offspring_problem(tasks[0], config, dt=DT)
    z = np.random.default_rng(1).uniform(-0.3, 0.3, problem.free.size) * problem.free
    f, grad, _, _ = problem.cost_and_gradient(z, arm, DT)
    h = 1e-6
    for i in np.flatnonzero(problem.free)[:6]:
        dz = np.zeros_like(z)
        dz[i] = h
        fp = problem.cost_and_gradient(z + dz, arm, DT)[0]
        fm = problem.cost_and_gradient(z - dz, arm, DT)[0]
        assert grad[i] == pytest.approx((fp - fm) / (2 * h), rel=1e-4, abs=1e-6 * abs(f))


def test_unreachable_offspring_is_rejected_with_a_reason(setup):
    arm, demos, _, config, start = setup
    parents = np.stack([d.p for d in demos[:4]])
    task = OffspringTask(
        index=0,
        target=np.array([0.6, -0.3, -0.25, 0.0]),
        start=start,
        parents=parents,
        generation=1,
    )
    res = make_offspring(task, config=config, arm=arm, dt=DT)
    assert res.primitive is None
    assert res.reason.startswith("initial trajectory (Eq. 2.10) unreachable at frame")


def test_condition_sets_wait_for_parents(setup):
    arm, demos, cs, _, start = setup
    pop = Population(demos[:2], (None,) * cs.n_reachable, 0)
    new, report = evolve_generation(pop, cs, EvolutionConfig(), arm, start=start, dt=DT)
    assert report.tried == 0 and report.waiting == cs.n_reachable and report.accepted == 0
    assert new.slots == pop.slots


def test_condition_set_elbow_angle_is_the_distance_weighted_mean():
    targets = np.array([[0.1, 0, 0, 0.2], [0.3, 0, 0, -0.4]])
    # distances 0.1 and 0.1 -> equal weights -> circular mean of 0.2 and -0.4
    assert condition_set_q_E(targets, np.array([0.2, 0, 0])) == pytest.approx(-0.1, abs=1e-12)
    # three times closer to the first parent
    q = condition_set_q_E(targets, np.array([0.15, 0, 0]))
    assert q == pytest.approx(
        np.arctan2(3 * np.sin(0.2) + np.sin(-0.4), 3 * np.cos(0.2) + np.cos(-0.4))
    )
    # wrap-around: the mean of +3.1 and -3.1 is pi, not 0
    wrap = np.array([[0.1, 0, 0, 3.1], [0.3, 0, 0, -3.1]])
    assert abs(condition_set_q_E(wrap, np.array([0.2, 0, 0]))) == pytest.approx(np.pi)


def test_config_is_validated():
    with pytest.raises(InvalidValueError, match="radius: expected > 0 m"):
        EvolutionConfig(radius=0)
    with pytest.raises(InvalidValueError, match="sigma_angle: expected 2 numbers >= 0"):
        EvolutionConfig(sigma_angle=(0.1, 0.1, 0.1))
    with pytest.raises(InvalidValueError, match=r"sigma_angle: expected 5 numbers >= 0 \(method"):
        EvolutionConfig(method="thesis", sigma_angle=(0.1, 0.1, 0.1, 0.1))
    with pytest.raises(InvalidValueError, match="method: expected one of pcaimit, thesis"):
        EvolutionConfig(method="matlab")  # type: ignore[arg-type]
    with pytest.raises(InvalidValueError, match="component_cutoff: expected None or > 0 Hz"):
        EvolutionConfig(component_cutoff=0.0)
    assert EvolutionConfig(method="thesis").n_components == 4
    assert EvolutionConfig(method="thesis").component_cutoff is None
    assert EvolutionConfig(**EvolutionConfig().to_dict()) == EvolutionConfig()


def _report(generation, coverage, costs, accepted=1):
    from pcaimit.evolution import GenerationReport

    return GenerationReport(
        generation=generation,
        tried=len(costs),
        accepted=accepted,
        rejected={},
        waiting=0,
        offspring_costs=costs,
        torque_avg=1.0,
        coverage=coverage,
        n_primitives=1,
    )


def test_termination_rule():
    from pcaimit.evolution import termination_reason

    config = EvolutionConfig(max_generations=5)
    first = _report(1, 0.5, {0: 10.0, 1: 20.0})
    assert termination_reason([first], config) is None
    # the offspring average rose, but the database still spread: go on
    spreading = _report(2, 0.8, {0: 11.0, 1: 21.0, 2: 5.0})
    assert termination_reason([first, spreading], config) is None
    # no new set filled and the like-for-like average rose: stop
    stalled = _report(3, 0.8, {0: 11.5, 1: 21.0, 2: 5.0})
    assert termination_reason([first, spreading, stalled], config).startswith(
        "generation 3: offspring average on the 3 condition sets of both generations rose"
    )
    assert (
        termination_reason(
            [first, spreading, stalled], EvolutionConfig(max_generations=5, stop_when_worse=False)
        )
        is None
    )
    better = _report(3, 0.8, {0: 10.5, 1: 21.0, 2: 5.0})
    assert termination_reason([first, spreading, better], config) is None
    assert (
        termination_reason([first, _report(2, 0.5, {}, accepted=0)], config)
        == "generation 2 changed nothing"
    )
    assert termination_reason([_report(5, 0.9, {0: 1.0})], config) == "generation cap (5)"


def test_low_pass_directions_keep_the_boundary_conditions_and_remove_jitter(setup):
    from pcaimit.reconstruction.boundary_conditions import boundary_functional

    arm, demos, cs, _config, start = setup
    rng = np.random.default_rng(5)
    noisy = [
        Primitive(
            d.p + np.r_[rng.normal(0, 1e-3, (N_STEPS, 3)).T, [np.zeros(N_STEPS)]].T,
            d.q,
            d.cost,
            d.origin,
            0,
            d.label,
        )
        for d in demos
    ]
    pop = Population(tuple(noisy), (None,) * cs.n_reachable, 0)
    tasks, _ = offspring_tasks(pop, cs, EvolutionConfig(), arm, start)
    task = tasks[0]
    b = np.stack([task.start, task.target, np.zeros(4), np.zeros(4)], axis=1)
    L = boundary_functional(N_STEPS)
    smooth = offspring_problem(task, EvolutionConfig(), dt=DT)
    raw = offspring_problem(task, EvolutionConfig(component_cutoff=None, start_cutoff=None), dt=DT)
    z = np.where(smooth.free, 1.0, 0.0)
    for problem in (smooth, raw):
        np.testing.assert_allclose(L @ problem.trajectory(z), b.T, atol=1e-9)

    def jitter(problem):  # third difference of the deviation the optimiser can add
        d = problem.trajectory(z) - problem.trajectory(np.zeros_like(z))
        return np.abs(np.diff(d[:, :3], 3, axis=0)).max()

    assert jitter(smooth) < 0.2 * jitter(raw)


def test_peak_mean_constraint_bounds_the_offspring(setup):
    from pcaimit.human_likeness import peak_mean_speed, wrist_speed

    arm, demos, cs, _config, start = setup
    pop = Population(demos, (None,) * cs.n_reachable, 0)
    config = EvolutionConfig(max_iterations=10)
    task = offspring_tasks(pop, cs, config, arm, start).tasks[0]
    res = make_offspring(task, config=config, arm=arm, dt=DT)
    limit = 1.05 * np.median([peak_mean_speed(v) for v in wrist_speed(task.parents, DT)])
    pm = peak_mean_speed(wrist_speed(res.primitive.p, DT))
    assert pm <= limit or res.primitive.cost == res.initial_cost
    free = make_offspring(
        task, config=EvolutionConfig(max_iterations=10, peak_mean_tolerance=None), arm=arm, dt=DT
    )
    assert free.primitive.cost < res.primitive.cost  # the constraint is what held it back
    assert peak_mean_speed(wrist_speed(free.primitive.p, DT)) > limit
