"""The comparison's tables: errors in [mm] and [mm/s], times in [us]/[ms].

- :func:`summary_frame`: one row per (protocol, shape, method).
- :func:`per_shape_rmse`: the leave-one-out RMSE of one protocol as shape x method.
- :func:`win_counts`: per method, the number of shapes on which it has the lowest RMSE.
- :func:`means_frame`: per (protocol, method), the mean over shapes of the RMSE, the
  wins, the 2-sigma coverage and the timings (the README table).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from pcaimit.comparison.experiment import LOO_TARGET, ShapeRun

__all__ = ["COLUMNS", "cases_frame", "means_frame", "per_shape_rmse", "summary_frame", "win_counts"]

#: Columns of :func:`summary_frame` and what each one aggregates.
COLUMNS: dict[str, str] = {
    "loo_rmse_mm": "held-out demo: RMSE to it, mean over folds",
    "loo_coverage_2sigma": "held-out demo: fraction inside mean +- 2 std, mean over folds",
    "loo_start_err_mm": "held-out demo: start position error, max over folds",
    "loo_goal_err_mm": "held-out demo: goal position error, max over folds",
    "loo_vel_err_mm_s": "held-out demo: start/goal velocity error, max over both and folds",
    "far_start_err_mm": "far targets: start position error, max over folds and targets",
    "far_goal_err_mm": "far targets: goal position error, max over folds and targets",
    "far_ramp_shape_mm": "far targets: RMSE after removing the start-goal ramps, mean",
    "far_sim_shape_mm": "far targets: RMSE to the demo carried onto the targets, mean",
    "gen_time_us": "one generate call, median",
    "fit_time_ms": "one fit on the training demos, mean over folds",
}

_M_TO_MM = 1e3


def cases_frame(runs: Sequence[ShapeRun]) -> pd.DataFrame:
    """Every (shape, method, fold, target) case as one row, errors in [m]."""
    return pd.DataFrame([row for run in runs for row in run.rows])


def summary_frame(runs: Sequence[ShapeRun]) -> pd.DataFrame:
    """Aggregate the cases of every run into :data:`COLUMNS`, index
    ``(protocol, shape, method)``.

    Method order follows the runs; errors in [mm], ``gen_time_us`` in [us],
    ``fit_time_ms`` in [ms].
    """
    records = []
    for run in runs:
        cases = pd.DataFrame(list(run.rows))
        for method in dict.fromkeys(cases["method"]):
            mine = cases[cases["method"] == method]
            loo = mine[mine["target"] == LOO_TARGET]
            far = mine[mine["target"] != LOO_TARGET]
            records.append(
                {
                    "protocol": run.protocol,
                    "shape": run.shape.name,
                    "method": method,
                    "loo_rmse_mm": _M_TO_MM * loo["rmse"].mean(),
                    "loo_coverage_2sigma": loo["coverage_2sigma"].mean(),
                    "loo_start_err_mm": _M_TO_MM * loo["start_error"].max(),
                    "loo_goal_err_mm": _M_TO_MM * loo["goal_error"].max(),
                    "loo_vel_err_mm_s": _M_TO_MM
                    * loo[["start_vel_error", "goal_vel_error"]].to_numpy().max(),
                    "far_start_err_mm": _nan_or(far["start_error"].max()),
                    "far_goal_err_mm": _nan_or(far["goal_error"].max()),
                    "far_ramp_shape_mm": _nan_or(far["ramp_shape_error"].mean()),
                    "far_sim_shape_mm": _nan_or(far["similarity_shape_error"].mean()),
                    "gen_time_us": 1e6 * run.times[method],
                    "fit_time_ms": 1e3 * run.fit_times[method],
                }
            )
    frame = pd.DataFrame(records).set_index(["protocol", "shape", "method"])
    return frame.astype(np.float64)


def _nan_or(value: float) -> float:
    """``value`` in [m] as [mm]; NaN (no far targets) stays NaN."""
    return float(_M_TO_MM * value) if value == value else float("nan")


def per_shape_rmse(summary: pd.DataFrame, protocol: str) -> pd.DataFrame:
    """``loo_rmse_mm`` of one protocol as a table: index shape, one column per method."""
    part = summary.xs(protocol, level="protocol")["loo_rmse_mm"]
    table = part.unstack("method")
    methods = list(dict.fromkeys(part.index.get_level_values("method")))
    return table[methods]


def win_counts(per_shape: pd.DataFrame) -> pd.Series:
    """Per method (column), the number of shapes (rows) where it has the lowest value.

    A tie counts for every method that shares the minimum.
    """
    best = per_shape.min(axis=1)
    wins = per_shape.eq(best, axis=0).sum(axis=0)
    return wins.astype(int).rename("wins")


def means_frame(summary: pd.DataFrame) -> pd.DataFrame:
    """Per (protocol, method): mean over shapes of ``loo_rmse_mm`` and of
    ``loo_coverage_2sigma``, the win count, the largest endpoint error, the median
    generation time, in the order the methods were run."""
    frames = []
    for protocol in dict.fromkeys(summary.index.get_level_values("protocol")):
        part = summary.xs(protocol, level="protocol")
        per_shape = per_shape_rmse(summary, protocol)
        grouped = part.groupby(level="method", sort=False)
        frame = pd.DataFrame(
            {
                "mean_loo_rmse_mm": grouped["loo_rmse_mm"].mean(),
                "wins": win_counts(per_shape),
                "n_shapes": per_shape.notna().sum(axis=0),
                "max_endpoint_err_mm": grouped[["loo_start_err_mm", "loo_goal_err_mm"]]
                .max()
                .max(axis=1),
                "coverage_2sigma": grouped["loo_coverage_2sigma"].mean(),
                "gen_time_us": grouped["gen_time_us"].median(),
            }
        ).loc[list(per_shape.columns)]
        frame.index = pd.MultiIndex.from_product(
            [[protocol], frame.index], names=["protocol", "method"]
        )
        frames.append(frame)
    return pd.concat(frames)
