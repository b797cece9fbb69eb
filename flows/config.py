"""What a pipeline run depends on: the robot (:class:`RobotSpec`) and :class:`PipelineConfig`.

Both are frozen and validated on creation, so that a bad argument fails before the Prefect
server starts. Neither imports prefect, mlflow or rerun.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pcaimit.case_study import bundled_demo_folder, case_name, find_capture_files
from pcaimit.database import OnlineSettings
from pcaimit.errors import InvalidValueError
from pcaimit.evolution import EvolutionConfig
from pcaimit.mocap import DEFAULT_MARKER_MAP, MarkerMap
from pcaimit.retargeting import RetargetConfig
from pcaimit.robot import Arm, bundled_arms, load_robot
from pcaimit.robot.bundled_arms import bundled_arm

__all__ = ["PipelineConfig", "RobotSpec"]


@dataclass(frozen=True)
class RobotSpec:
    """Which arm a run uses: a bundled one by name, or a robot JSON file.

    Attributes:
        name: a bundled arm (:func:`pcaimit.robot.bundled_arms`: ``"hrp2"``, ``"panda"``).
        file: a robot JSON (:func:`pcaimit.robot.load_robot`: URDF, joints, frames, rest
            posture); when set, ``name`` is ignored.
    """

    name: str = "hrp2"
    file: Path | None = None

    def __post_init__(self) -> None:
        if self.file is None and self.name not in bundled_arms():
            raise InvalidValueError(
                f"robot {self.name!r}: expected a bundled arm ({', '.join(bundled_arms())}) "
                "or a robot JSON file"
            )

    @classmethod
    def parse(cls, value: str) -> RobotSpec:
        """``--robot``: a bundled arm's name, or a path ending in ``.json``."""
        if value.endswith(".json"):
            return cls(file=Path(value))
        return cls(name=value)

    def build(self) -> Arm:
        """The :class:`Arm`."""
        return load_robot(self.file) if self.file is not None else Arm.bundled(self.name)

    @property
    def retarget_iterations(self) -> int:
        """Retargeting iterations per frame the arm needs (the bundled arm's registry
        entry; ``RetargetConfig``'s default for a robot JSON)."""
        if self.file is not None:
            return RetargetConfig().iterations
        return bundled_arm(self.name).retarget_iterations


@dataclass(frozen=True)
class PipelineConfig:
    """Everything a pipeline run depends on (validated on creation).

    Attributes:
        case: ``"table"``, ``"shelf"`` or a workspace JSON file
            (:func:`pcaimit.workspace.load_workspace`).
        demos_dir: folder of capture files; default the bundled demonstrations of the case.
        pattern: glob of the capture files in ``demos_dir``.
        evolution: settings of the evolution (Chapter 3).
        retargeting: settings of the retargeting (Section 3.1).
        lab_axes: ``"auto"``, ``"identity"`` or a JSON file: the lab axes of each capture
            (:func:`pcaimit.case_study.retarget_recording`); ``None``: as
            ``retargeting.base_from_lab`` says.
        online: settings of the exported database's online generation (Chapter 4).
        marker_map: labels of the five arm points in the capture files.
        robot: the arm.
        out: outputs go to ``out/<case name>/`` (database, figures, report, recording).
        store: Prefect's result store (the cache); default ``.pcaimit/prefect/results``
            under the working directory.
        seed: seed of the random targets of the motions in the recording.
        n_check: targets of the online check (:func:`pcaimit.case_study.online_check`).
        track: log the run to MLflow (:mod:`pcaimit_flows.tracking`).
        tracking_uri: MLflow tracking URI; default ``MLFLOW_TRACKING_URI`` or
            ``sqlite:///mlflow.db`` in the working directory.
        record: write the Rerun recording ``review.rrd``.
        system_metrics: also log MLflow's system metrics (CPU, memory, every 10 s).
        refresh_cache: recompute every task and overwrite its cached result (Prefect's
            ``refresh_cache``), e.g. after a change the code version does not see.
        offspring_batches: task runs per generation, each a batch of offspring on one
            thread; default ``None``: one on as many threads as the runner has workers
            for the threads runner, one per worker for the others
            (:func:`pcaimit_flows.tasks.offspring_layout`). The database does not depend
            on it; the cache does (a run resumes from the cache with the same layout).
    """

    case: str = "table"
    demos_dir: Path | None = None
    pattern: str = "*.c3d"
    evolution: EvolutionConfig = field(default_factory=EvolutionConfig)
    retargeting: RetargetConfig = field(default_factory=RetargetConfig)
    lab_axes: str | None = None
    online: OnlineSettings = field(default_factory=OnlineSettings)
    marker_map: MarkerMap = DEFAULT_MARKER_MAP
    robot: RobotSpec = field(default_factory=RobotSpec)
    out: Path = Path("runs")
    store: Path | None = None
    seed: int = 0
    n_check: int = 200
    track: bool = True
    tracking_uri: str | None = None
    record: bool = True
    system_metrics: bool = False
    refresh_cache: bool = False
    offspring_batches: int | None = None

    def __post_init__(self) -> None:
        if not self.case:
            raise InvalidValueError("case: expected 'table', 'shelf' or a workspace JSON file")
        if self.n_check < 1:
            raise InvalidValueError(f"n_check: expected >= 1, got {self.n_check!r}")
        if self.offspring_batches is not None and self.offspring_batches < 1:
            raise InvalidValueError(
                f"offspring_batches: expected >= 1 or None, got {self.offspring_batches!r}"
            )

    @property
    def name(self) -> str:
        """The case's name: ``case`` itself, or the stem of a workspace file."""
        return case_name(self.case)

    @property
    def demo_folder(self) -> Path:
        """``demos_dir`` or the bundled demonstrations of the case."""
        return self.demos_dir if self.demos_dir is not None else bundled_demo_folder(self.name)

    def demo_files(self) -> list[Path]:
        """The capture files, sorted by name (absolute paths; see
        :func:`pcaimit.case_study.find_capture_files`)."""
        return find_capture_files(self.demo_folder, self.pattern)

    @property
    def outputs(self) -> Path:
        """``out/<name>``."""
        return self.out / self.name
