"""The summary table: one row per (shape, method), errors in [mm] and [mm/s], times in [us]/[ms]."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from pcaimit.comparison.experiment import LOO_TARGET, ShapeRun

__all__ = ["COLUMNS", "cases_frame", "summary_frame"]

#: Columns of :func:`summary_frame` and what each one aggregates.
COLUMNS: dict[str, str] = {
    "loo_rmse_mm": "held-out demo: RMSE to it, mean over folds",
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
    """Aggregate the cases of every run into :data:`COLUMNS`, index ``(shape, method)``.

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
                    "shape": run.shape.name,
                    "method": method,
                    "loo_rmse_mm": _M_TO_MM * loo["rmse"].mean(),
                    "loo_start_err_mm": _M_TO_MM * loo["start_error"].max(),
                    "loo_goal_err_mm": _M_TO_MM * loo["goal_error"].max(),
                    "loo_vel_err_mm_s": _M_TO_MM
                    * loo[["start_vel_error", "goal_vel_error"]].to_numpy().max(),
                    "far_start_err_mm": _M_TO_MM * far["start_error"].max(),
                    "far_goal_err_mm": _M_TO_MM * far["goal_error"].max(),
                    "far_ramp_shape_mm": _M_TO_MM * far["ramp_shape_error"].mean(),
                    "far_sim_shape_mm": _M_TO_MM * far["similarity_shape_error"].mean(),
                    "gen_time_us": 1e6 * run.times[method],
                    "fit_time_ms": 1e3 * run.fit_times[method],
                }
            )
    frame = pd.DataFrame(records).set_index(["shape", "method"])
    return frame.astype(np.float64)
