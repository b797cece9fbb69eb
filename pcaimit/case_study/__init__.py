"""The two case studies of Chapter 4 end to end: demonstrations to clustered database.

| module | what |
|---|---|
| ``demonstrations`` | capture files to demonstration primitives (Section 3.1) |
| ``result`` | :class:`CaseSetup` (what the evolution starts from), :class:`CaseStudyResult` |
| ``steps`` | the steps of a case (set up, evolve, export) and :func:`run_case`, which chains them |
| ``preflight`` | every input checked before a run, every problem listed |
| ``online_check`` | motions to random targets from the final and the generation-1 database |
| ``outputs`` | database files, figures and ``report.json`` of a case |
| ``chapter4`` | the reproduction table beside the thesis's numbers |

``python -m pcaimit.case_study --case table shelf`` runs both cases without Prefect; the
flow of ``pcaimit_flows`` calls the same steps as cached tasks.
"""

from pcaimit.case_study.chapter4 import THESIS, chapter4_table
from pcaimit.case_study.demonstrations import (
    bundled_demo_folder,
    common_start,
    demonstration_primitives,
    find_capture_files,
    read_demonstrations,
    retarget_demonstrations,
)
from pcaimit.case_study.online_check import OnlineCheck, online_check, random_targets
from pcaimit.case_study.outputs import CaseOutputs, case_report, write_case_outputs
from pcaimit.case_study.preflight import FileCheck, PreflightReport, Problem, preflight
from pcaimit.case_study.result import CaseSetup, CaseStudyResult
from pcaimit.case_study.steps import (
    case_name,
    database_metadata,
    evolve_case,
    export_database,
    run_case,
    set_up_case,
)

__all__ = [
    "THESIS",
    "CaseOutputs",
    "CaseSetup",
    "CaseStudyResult",
    "FileCheck",
    "OnlineCheck",
    "PreflightReport",
    "Problem",
    "bundled_demo_folder",
    "case_name",
    "case_report",
    "chapter4_table",
    "common_start",
    "database_metadata",
    "demonstration_primitives",
    "evolve_case",
    "export_database",
    "find_capture_files",
    "online_check",
    "preflight",
    "random_targets",
    "read_demonstrations",
    "retarget_demonstrations",
    "run_case",
    "set_up_case",
    "write_case_outputs",
]
