"""The compiled objective of one offspring (issue 11) gives the separate steps' numbers.

:mod:`pcaimit.evolution.offspring_kernels` runs Eq. 3.2 (``p = p_base + B gamma``), the IK,
the inverse augmented Jacobian, the torque cost with its adjoint and the chain rule to
``df/dz`` in one compiled call, and the offspring's human-likeness guard (peak / mean wrist
speed) compiled. Both take their sums in numpy's order, so they are compared here with the
separate numpy calls exactly (``==``): the evolution's databases must not change. BLAS runs
on one thread during an evolution (:mod:`pcaimit.blas_threads`).
"""

from __future__ import annotations

import threading
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numba
import numpy as np
import pytest
from test_evolution import DT, setup  # noqa: F401  (the fixture, by its name)
from threadpoolctl import threadpool_info

from pcaimit import InvalidValueError, ShapeError
from pcaimit.blas_threads import blas_threads, limit_worker_blas_threads
from pcaimit.evolution import (
    EvolutionConfig,
    Population,
    evolve,
    load_offspring_kernels,
    make_offspring,
    offspring_tasks,
)
from pcaimit.evolution import offspring_kernels as kernels
from pcaimit.evolution import offspring_problem as problem_module
from pcaimit.evolution.offspring import _peak_mean, offspring_problem
from pcaimit.evolution.thesis_offspring import thesis_problem
from pcaimit.human_likeness import peak_mean_speed, wrist_speed
from pcaimit.robot import Arm


def _two_lane_dot(a, b) -> float:
    """The order of numpy's vectorised contiguous dot product with two float64 lanes, in
    plain Python (independent of the kernel it checks)."""
    n, acc, i = len(a), [0.0, 0.0], 0
    while n - i >= 8:
        for lane in (0, 1):
            x = acc[lane]
            for j in (6, 4, 2, 0):
                x = float(a[i + j + lane]) * float(b[i + j + lane]) + x
            acc[lane] = x
        i += 8
    for j in range(i, n):
        acc[(j - i) % 2] = float(a[j]) * float(b[j]) + acc[(j - i) % 2]
    return (acc[0] + acc[1]) + 0.0


def _two_lane_einsum() -> bool:
    """Whether this numpy sums a contiguous contraction with two accumulators (x86-64 and
    ARM builds): the order :func:`kernels.einsum_dot` reproduces."""
    rng = np.random.default_rng(0)
    for m in (3, 4, 9, 17, 26):
        B, g = rng.normal(size=(4, 5, m)), rng.normal(size=(4, m))
        mine = np.array([[_two_lane_dot(B[k, t], g[k]) for k in range(4)] for t in range(5)])
        if not np.array_equal(mine, np.einsum("kti,ki->tk", B, g)):
            return False
    return True


needs_two_lanes = pytest.mark.skipif(
    not _two_lane_einsum(), reason="numpy's einsum sums in another order on this platform"
)

CONFIGS = {
    "default": EvolutionConfig(max_iterations=4),
    "3 components": EvolutionConfig(
        n_components=3, sigma_position=(0.05,) * 3, sigma_angle=(0.3,) * 3, max_iterations=4
    ),
    "4 components, no low-pass": EvolutionConfig(
        n_components=4,
        sigma_position=(0.05,) * 4,
        sigma_angle=(0.3,) * 4,
        component_cutoff=None,
        start_cutoff=None,
        max_iterations=4,
    ),
}


def _tasks(setup, config):  # noqa: F811
    arm, demos, cs, _, start = setup
    pop = Population(demos, (None,) * cs.n_reachable, 0)
    tasks, _ = offspring_tasks(pop, cs, config, arm, start)
    return arm, tasks


def _problems(setup, config):  # noqa: F811
    arm, tasks = _tasks(setup, config)
    if config.method == "thesis":
        return arm, [thesis_problem(t, config)[0] for t in tasks[:6]]
    return arm, [offspring_problem(t, config, dt=DT) for t in tasks[:6]]


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return (
        a[0] == b[0]
        and np.array_equal(a[1], b[1])
        and np.array_equal(a[2], b[2])
        and np.array_equal(a[3], b[3])
    )


@needs_two_lanes
@pytest.mark.parametrize("name", [*CONFIGS, "thesis"])
def test_fused_objective_is_the_separate_steps_bit_for_bit(setup, name):  # noqa: F811
    config = CONFIGS.get(name) or EvolutionConfig(method="thesis", max_iterations=4)
    arm, problems = _problems(setup, config)
    rng = np.random.default_rng(5)
    feasible = infeasible = 0
    for problem in problems:
        for scale in (0.0, 0.3, 1.0, 4.0, 40.0):  # 4 and 40: outside the bounds, unreachable
            z = rng.uniform(-1, 1, problem.free.size) * scale * problem.free
            fused = problem.cost_and_gradient(z, arm, DT)
            separate = problem.cost_and_gradient(z, arm, DT, fused=False)
            assert _same(fused, separate), (name, scale)
            feasible += fused is not None
            infeasible += fused is None
    assert feasible >= 6 and infeasible >= 1


def test_fused_objective_agrees_to_rounding_on_any_platform(setup):  # noqa: F811
    arm, problems = _problems(setup, CONFIGS["4 components, no low-pass"])
    z = np.random.default_rng(2).uniform(-0.5, 0.5, problems[0].free.size) * problems[0].free
    fused = problems[0].cost_and_gradient(z, arm, DT)
    separate = problems[0].cost_and_gradient(z, arm, DT, fused=False)
    assert fused is not None and separate is not None
    assert fused[0] == pytest.approx(separate[0], rel=1e-12)
    np.testing.assert_allclose(fused[1], separate[1], rtol=1e-9, atol=1e-12 * abs(fused[0]))
    np.testing.assert_allclose(fused[2], separate[2], rtol=0, atol=1e-13)


def _spy(monkeypatch):
    calls = []
    original = kernels.offspring_cost_gradient

    def spy(*args):
        out = original(*args)
        calls.append(out[0])
        return out

    monkeypatch.setattr(kernels, "offspring_cost_gradient", spy)
    return calls


@needs_two_lanes
def test_make_offspring_evaluates_through_the_kernel_with_the_same_result(
    setup,  # noqa: F811
    monkeypatch,
):
    config = CONFIGS["default"]
    arm, tasks = _tasks(setup, config)
    calls = _spy(monkeypatch)
    fused = [make_offspring(t, config=config, arm=arm, dt=DT) for t in tasks[:4]]
    # the start, then the optimiser's evaluations but its first (the start again, reused)
    assert len(calls) == sum(max(r.n_evaluations, 1) for r in fused if r.reason == "")
    # the separate steps: the kernel's call replaced by the general path
    monkeypatch.setattr(
        problem_module.OffspringProblem,
        "_fused",
        lambda self, z, arm, dt: (False, None),
    )
    separate = [make_offspring(t, config=config, arm=arm, dt=DT) for t in tasks[:4]]
    for a, b in zip(fused, separate, strict=True):
        assert a.n_evaluations == b.n_evaluations and a.reason == b.reason
        assert (a.primitive is None) == (b.primitive is None)
        if a.primitive is not None:
            assert a.primitive.cost == b.primitive.cost
            assert np.array_equal(a.primitive.q, b.primitive.q)


def _argument_types(monkeypatch, name):
    """The numba types of every call of the kernel ``name`` from now on."""
    seen: list[tuple] = []
    original = getattr(kernels, name)

    def spy(*args):
        seen.append(tuple(numba.typeof(a) for a in args))
        return original(*args)

    monkeypatch.setattr(kernels, name, spy)
    return seen


@pytest.mark.parametrize("name", ["default", "thesis"])
def test_load_offspring_kernels_loads_what_an_offspring_calls(
    setup,  # noqa: F811
    monkeypatch,
    name,
):
    """The kernels loaded ahead of time are called with the types (layouts included) a
    real offspring calls them with, so its first call loads nothing more."""
    config = CONFIGS.get(name) or EvolutionConfig(method="thesis", max_iterations=4)
    arm, tasks = _tasks(setup, config)
    objective = _argument_types(monkeypatch, "offspring_cost_gradient")
    speed = _argument_types(monkeypatch, "peak_mean_wrist_speed")
    assert load_offspring_kernels(arm) is True
    loaded = set(objective), set(speed)
    assert all(loaded)
    objective.clear()
    speed.clear()
    for task in tasks[:3]:
        make_offspring(task, config=config, arm=arm, dt=DT)
    assert objective and set(objective) <= loaded[0]
    assert set(speed) <= loaded[1]


def test_load_offspring_kernels_loads_nothing_on_the_numpy_path(monkeypatch):
    monkeypatch.setenv("PCAIMIT_KERNELS", "numpy")
    objective = _argument_types(monkeypatch, "offspring_cost_gradient")
    assert load_offspring_kernels(Arm.default()) is False
    assert objective == []


def test_numpy_kernels_never_call_the_compiled_objective(setup, monkeypatch):  # noqa: F811
    config = CONFIGS["default"]
    arm, tasks = _tasks(setup, config)
    calls = _spy(monkeypatch)
    monkeypatch.setenv("PCAIMIT_KERNELS", "numpy")
    res = make_offspring(tasks[0], config=config, arm=arm, dt=DT)
    assert res.n_evaluations > 0 and calls == []


@pytest.mark.parametrize("status", [kernels.IRREGULAR, kernels.NOT_FINITE])
def test_cases_the_kernel_leaves_to_the_separate_steps(setup, monkeypatch, status):  # noqa: F811
    arm, problems = _problems(setup, CONFIGS["default"])
    problem = problems[0]
    z = np.zeros(problem.free.size)
    expected = problem.cost_and_gradient(z, arm, DT, fused=False)
    original = kernels.offspring_cost_gradient

    def handing_over(*args):
        _, f, grad, p, q = original(*args)
        return status, f, grad, p, q

    monkeypatch.setattr(kernels, "offspring_cost_gradient", handing_over)
    assert _same(problem.cost_and_gradient(z, arm, DT), expected)


def test_a_nan_coefficient_is_named_as_the_separate_steps_name_it(setup):  # noqa: F811
    arm, problems = _problems(setup, CONFIGS["default"])
    z = np.zeros(problems[0].free.size)
    z[np.flatnonzero(problems[0].free)[0]] = np.nan
    with pytest.raises(InvalidValueError, match="p"):
        problems[0].cost_and_gradient(z, arm, DT, fused=False)
    with pytest.raises(InvalidValueError, match="p"):
        problems[0].cost_and_gradient(z, arm, DT)


def test_a_coefficient_vector_of_the_wrong_size_is_named(setup):  # noqa: F811
    arm, problems = _problems(setup, CONFIGS["default"])
    z = np.zeros(problems[0].free.size + 1)
    for fused in (False, True):
        with pytest.raises(ShapeError, match=rf"z: expected shape \({z.size - 1},\)"):
            problems[0].cost_and_gradient(z, arm, DT, fused=fused)


@needs_two_lanes
def test_einsum_dot_is_numpys_order_for_every_length():
    rng = np.random.default_rng(11)
    for m in range(0, 40):
        B, g = rng.normal(size=(3, 7, m)), rng.normal(size=(3, m))
        mine = np.array([[kernels.einsum_dot(B[k, t], g[k]) for k in range(3)] for t in range(7)])
        assert np.array_equal(mine, np.einsum("kti,ki->tk", B, g)), m


def test_pairwise_sum_is_numpys_sum_bit_for_bit():
    rng = np.random.default_rng(12)
    for n in [*range(0, 300), 511, 512, 1000, 1025, 4099]:
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-4, 4, n)
        assert kernels.pairwise_sum(a, 0, n) == np.sum(a), n
    a = rng.normal(size=700)
    assert kernels.pairwise_sum(a, 100, 450) == np.sum(a[100:550])


def test_compiled_peak_mean_speed_is_human_likeness_bit_for_bit(setup):  # noqa: F811
    rng = np.random.default_rng(13)
    _, demos, *_ = setup
    trajectories = [d.p for d in demos]
    trajectories += [np.cumsum(rng.normal(size=(n, 4)), axis=0) * 0.01 for n in range(4, 260, 3)]
    for p in trajectories:
        expected = peak_mean_speed(wrist_speed(p, DT))
        assert kernels.peak_mean_wrist_speed(np.ascontiguousarray(p), DT) == expected
        assert _peak_mean(p, DT) == expected


def _blas_threads() -> set[int]:
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_blas_threads_limits_inside_for_every_thread_and_restores_after():
    before = _blas_threads()
    seen = []
    with blas_threads(1):
        thread = threading.Thread(target=lambda: seen.append(_blas_threads()))
        thread.start()
        thread.join(10)
        assert _blas_threads() == {1}
    assert seen == [{1}]
    assert _blas_threads() == before


def test_evolve_runs_its_generations_on_one_blas_thread(setup):  # noqa: F811
    arm, demos, cs, config, start = setup
    seen = []

    def watching_map(work, tasks):
        seen.append(_blas_threads())
        return map(work, tasks)

    before = _blas_threads()
    evolve(demos, cs, replace(config, max_generations=1), arm, start=start, dt=DT,
           map_fn=watching_map)  # fmt: skip
    assert seen and all(s == {1} for s in seen)
    assert _blas_threads() == before


def _worker_threads() -> tuple[bool, set[int]]:
    return limit_worker_blas_threads(), _blas_threads()


def test_worker_processes_limit_their_blas_the_main_process_does_not():
    before = _blas_threads()
    assert limit_worker_blas_threads() is False and _blas_threads() == before
    with ProcessPoolExecutor(1) as pool:
        limited, threads = pool.submit(_worker_threads).result()
    assert limited is True and threads == {1}
