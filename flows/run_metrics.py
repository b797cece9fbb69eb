"""What a pipeline run logs to MLflow, as plain values: parameters, metrics per generation,
final metrics and tags.

Pure functions of the run's results, without MLflow, so that the flow's process builds
them and sends them (small dictionaries, not the populations) to the process that talks to
the store (:mod:`pcaimit_flows.tracking_process`), and :class:`pcaimit_flows.tracking.
RunTracker` logs the same values when it runs in the flow's process.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pcaimit.case_study import CaseOutputs, CaseStudyResult
    from pcaimit.evolution import GenerationReport, Population
    from pcaimit.human_likeness import HumanLikenessSummary

    from .config import PipelineConfig

__all__ = [
    "failure",
    "final_metrics",
    "final_tags",
    "flat",
    "generation_metrics",
    "run_params",
    "start_metrics",
]


def flat(value: Any) -> str:
    """A parameter value as MLflow stores it: sequences comma-joined, floats ``%g``."""
    if isinstance(value, tuple | list):
        return ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
    return str(value)


def run_params(
    config: PipelineConfig, *, robot: str, n_demos: int, task_runner: str, code_version: str
) -> dict[str, str]:
    """The run's parameters: the evolution's settings, the seed, the robot's name, the code
    version, the demonstrations and the task runner's class name; values as strings
    (:func:`flat`)."""
    ev = config.evolution
    params = {
        "case": config.name,
        "method": ev.method,
        "lam": ev.lam,
        "radius": ev.radius,
        "sigma_position": ev.sigma_position,
        "sigma_angle": ev.sigma_angle,
        "components": ev.n_components,
        "min_parents": ev.min_parents,
        "max_generations": ev.max_generations,
        "max_iterations": ev.max_iterations,
        "stop_when_worse": ev.stop_when_worse,
        "seed": config.seed,
        "robot": robot,
        "code_version": code_version,
        "demos_dir": str(config.demo_folder),
        "n_demos": n_demos,
        "task_runner": task_runner,
    }
    return {k: flat(v) for k, v in params.items()}


def start_metrics(population: Population) -> dict[str, float]:
    """Generation 0 (the demonstrations): ``torque_avg`` [N^2 m^2 s], ``n_primitives``,
    ``coverage``, ``offspring_accepted`` (0)."""
    return {
        "torque_avg": float(population.average_cost),
        "n_primitives": float(len(population.primitives)),
        "coverage": float(population.coverage),
        "offspring_accepted": 0.0,
    }


def generation_metrics(
    report: GenerationReport, human_likeness: HumanLikenessSummary | None = None
) -> dict[str, float]:
    """``torque_avg`` (Fig. 4.3), ``n_primitives``, ``offspring_accepted``, ``coverage``,
    ``offspring_tried``, ``waiting``, ``deferred``, ``n_fallback`` and, when the generation
    kept offspring, their human-likeness medians (``sparc_median``, ``log_jerk_median``,
    ``speed_peaks_median``, ``peak_mean_speed_median``, ...; NaNs left out)."""
    values = {
        "torque_avg": report.torque_avg,
        "n_primitives": report.n_primitives,
        "offspring_accepted": report.accepted,
        "offspring_tried": report.tried,
        "coverage": report.coverage,
        "waiting": report.waiting,
        "deferred": report.deferred,
        "n_fallback": report.n_fallback,
    }
    if human_likeness is not None and human_likeness.n > 0:
        values |= {k: v for k, v in human_likeness.to_dict().items() if k != "n" and v == v}
    return {k: float(v) for k, v in values.items()}


def final_metrics(
    result: CaseStudyResult, outputs: CaseOutputs, states: Mapping[str, str]
) -> dict[str, float]:
    """The run's last metrics (logged at step = the number of generations): regions,
    primitives, generations, reachable condition sets, final average torque and coverage,
    the online check (median [ms], feasibility, endpoint error, human-likeness), the
    demonstrations' human-likeness, cached and total task runs, and the stage times
    ``seconds_<stage>`` [s]."""
    ev = result.evolution
    pop = ev.population
    check = outputs.online_check
    final: dict[str, Any] = {
        "regions": len(result.database.clusters),
        "primitives": len(pop.primitives),
        "generations": len(ev.reports),
        "condition_sets_reachable": result.condition_sets.n_reachable,
        "final_torque_avg": pop.average_cost,
        "final_coverage": pop.coverage,
        "online_generation_ms": check.median_ms,
        "online_feasible_final": check.feasible_final,
        "online_n_targets": check.n_targets,
        "online_max_endpoint_error": check.max_endpoint_error,
        **{
            f"online_{k}": v
            for k, v in check.human_likeness.to_dict().items()
            if k != "n" and v == v
        },
        **{
            f"demonstrations_{k}": v
            for k, v in outputs.report["demonstrations_human_likeness"].items()
            if k != "n" and v == v
        },
        "tasks_cached": sum(s == "Cached" for s in states.values()),
        "tasks_total": len(states),
    }
    for key, value in result.seconds.items():
        final[f"seconds_{key}"] = value
    return {k: float(v) for k, v in final.items()}


def final_tags(result: CaseStudyResult, files: Mapping[str, Path]) -> dict[str, str]:
    """``stop_reason`` (cut to MLflow's 5000 characters), ``database`` and ``recording``
    (the published files, ``""`` when there is none)."""
    return {
        "stop_reason": result.evolution.stop_reason[:5000],
        "database": str(files.get("database.npz", "")),
        "recording": str(files.get("review.rrd", "")),
    }


def failure(error: BaseException) -> tuple[str, str, str]:
    """``(status, error type, message)`` of a run that ended with ``error``: ``KILLED`` for
    Ctrl-C (:class:`KeyboardInterrupt`, or Prefect's ``TerminationSignal``: SIGTERM inside
    the flow, whose handler replaces the command's for the flow's duration), ``FAILED``
    otherwise; the message on one line (``"(no message)"`` when empty)."""
    from prefect.exceptions import TerminationSignal

    interrupted = isinstance(error, KeyboardInterrupt | TerminationSignal)
    message = " ".join(str(error).split()) or "(no message)"
    return ("KILLED" if interrupted else "FAILED"), type(error).__name__, message
