"""The online-generation check of a case (Chapter 4): motions to targets the evolution has not
seen, from the final database and from the database of generation 1.

Reports endpoint error, joint-limit feasibility, torque cost and the time of one
generation ("generated reaching motions to arbitrarily given targets").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pcaimit.case_study.result import CaseStudyResult
from pcaimit.database import MotionDatabase
from pcaimit.human_likeness import HumanLikenessSummary, human_likeness

__all__ = ["OnlineCheck", "online_check", "random_targets"]


@dataclass(frozen=True)
class OnlineCheck:
    """Online generation over random targets, final database against generation 1.

    Attributes:
        n_targets: targets tried.
        feasible_final, feasible_gen1: targets whose whole motion is within reach and limits.
        max_endpoint_error: largest wrist error at the end over feasible motions, [m].
        torque_final, torque_gen1: median torque cost over targets feasible in both, [N^2 m^2 s].
        median_ms: median time of one target-to-joint-trajectory generation (no cost), [ms].
        human_likeness: medians of the human-likeness measures over the feasible motions of
            the final database (compare with the demonstrations').
    """

    n_targets: int
    feasible_final: int
    feasible_gen1: int
    max_endpoint_error: float
    torque_final: float
    torque_gen1: float
    median_ms: float
    human_likeness: HumanLikenessSummary


def random_targets(
    result: CaseStudyResult, n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """``n`` targets spread uniformly over the workspace box that lie within the arm's reach
    (less 2 cm), shape ``(n, 3)`` in [m]."""
    ws = result.workspace
    lo, hi = np.asarray(ws.lower), np.asarray(ws.upper)
    out: list[NDArray[np.float64]] = []
    arm = result.database.arm
    r_max = arm.reach[1] - 0.02
    while len(out) < n:
        p = lo + (hi - lo) * rng.random(3)
        if np.linalg.norm(p) < r_max:
            out.append(p)
    return np.array(out)


def online_check(result: CaseStudyResult, n: int = 200, seed: int = 0) -> OnlineCheck:
    """See the module docstring; ``n`` targets from :func:`random_targets` with ``seed``."""
    db = result.database
    history = result.evolution.history
    gen1 = history[1] if len(history) > 1 else history[0]
    db1 = MotionDatabase.from_primitives(
        np.stack([p.p for p in gen1.primitives]),
        result.workspace,
        start=db.start,
        dt=db.dt,
        arm=db.arm,
        online=db.online,
    )
    targets = random_targets(result, n, np.random.default_rng(seed))
    feas_f = feas_1 = 0
    err = 0.0
    both: list[tuple[float, float]] = []
    times = []
    feasible_paths = []
    for x in targets:
        t0 = time.perf_counter()
        db.generate(x, with_cost=False)
        times.append(time.perf_counter() - t0)
        mf = db.generate(x)
        m1 = db1.generate(x)
        if mf.feasible:
            feas_f += 1
            feasible_paths.append(mf.p)
            w = db.arm.augmented(mf.q[-1])[:3]
            err = max(err, float(np.linalg.norm(w - x)))
        feas_1 += m1.feasible
        if mf.feasible and m1.feasible:
            both.append((mf.torque_cost, m1.torque_cost))
    arr = np.array(both) if both else np.full((1, 2), np.nan)
    return OnlineCheck(
        n_targets=len(targets),
        feasible_final=feas_f,
        feasible_gen1=int(feas_1),
        max_endpoint_error=err,
        torque_final=float(np.median(arr[:, 0])),
        torque_gen1=float(np.median(arr[:, 1])),
        median_ms=float(np.median(times) * 1e3),
        human_likeness=human_likeness(
            np.stack(feasible_paths) if feasible_paths else np.empty((0, db.n_steps, 4)),
            db.dt,
            demonstrations=result.demonstration_trajectories,
        ).summary(),
    )
