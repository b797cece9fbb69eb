"""What a pipeline run depends on: the robot (:class:`RobotSpec`) and :class:`PipelineConfig`.

Both are frozen and validated on creation, so that a bad argument fails before the Prefect
server starts. Neither imports prefect, mlflow or rerun.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pcaimit.case_study import bundled_demo_folder, case_name, find_capture_files
from pcaimit.database import OnlineSettings
from pcaimit.errors import InvalidValueError
from pcaimit.evolution import EvolutionConfig
from pcaimit.mocap import DEFAULT_MARKER_MAP, MarkerMap
from pcaimit.retargeting import RetargetConfig
from pcaimit.robot import Arm

__all__ = ["PipelineConfig", "RobotSpec"]


@dataclass(frozen=True)
class RobotSpec:
    """A 7-DOF arm from a URDF (:meth:`pcaimit.robot.Arm.from_urdf`); ``urdf=None`` is the
    bundled HRP-2-like arm (:meth:`Arm.default`).

    Attributes:
        urdf: the URDF file.
        joints: the 7 revolute joints, shoulder to wrist.
        shoulder, elbow, wrist: frames at the shoulder centre, on the elbow axis, at the
            wrist centre.
        thumb, pinky: frames on the hand (needed by the retargeting, Eq. A.2).
        rest_posture: 7 angles in [rad], or ``None`` for zeros clipped into the limits.
    """

    urdf: Path | None = None
    joints: tuple[str, ...] = ()
    shoulder: str = "shoulder"
    elbow: str = "elbow"
    wrist: str = "wrist"
    thumb: str | None = "thumb"
    pinky: str | None = "pinky"
    rest_posture: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.urdf is not None and len(self.joints) != 7:
            raise InvalidValueError(
                f"robot {self.urdf}: expected 7 arm joints, got {len(self.joints)}"
            )

    @classmethod
    def from_dict(cls, raw: Any, base: Path = Path(), source: str = "robot") -> RobotSpec:
        """From a JSON object (``urdf`` relative to ``base``); ``source`` names it in errors.

        Raises:
            InvalidValueError: not an object, an unknown field, no ``urdf``, or a field of
                the wrong type (the message names the source and the field).
        """
        if not isinstance(raw, dict):
            raise InvalidValueError(f"{source}: expected a JSON object, got {type(raw).__name__}")
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(raw) - known)
        if unknown:
            raise InvalidValueError(f"{source}: unknown fields {unknown}; expected {sorted(known)}")
        urdf = raw.get("urdf")
        if not isinstance(urdf, str) or not urdf:
            raise InvalidValueError(f"{source}: field 'urdf' must name the URDF file")
        joints = raw.get("joints")
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
            raise InvalidValueError(f"{source}: field 'joints' must be a list of 7 joint names")
        if len(joints) != 7:
            raise InvalidValueError(
                f"{source}: field 'joints': expected 7 arm joints, got {len(joints)}"
            )
        frames: dict[str, str | None] = {}
        for name in ("shoulder", "elbow", "wrist", "thumb", "pinky"):
            value = raw.get(name, name)
            optional = name in ("thumb", "pinky")
            if not (isinstance(value, str) and value) and not (optional and value is None):
                raise InvalidValueError(
                    f"{source}: field {name!r} must be a frame name"
                    + (" or null" if optional else "")
                    + f", got {value!r}"
                )
            frames[name] = value
        rest = raw.get("rest_posture")
        if rest is not None and (
            not isinstance(rest, list)
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in rest)
        ):
            raise InvalidValueError(
                f"{source}: field 'rest_posture' must be a list of 7 angles in rad, got {rest!r}"
            )
        return cls(
            urdf=base / urdf,
            joints=tuple(joints),
            shoulder=str(frames["shoulder"]),
            elbow=str(frames["elbow"]),
            wrist=str(frames["wrist"]),
            thumb=frames["thumb"],
            pinky=frames["pinky"],
            rest_posture=None if rest is None else tuple(float(v) for v in rest),
        )

    def build(self) -> Arm:
        """The :class:`Arm`."""
        if self.urdf is None:
            return Arm.default()
        return Arm.from_urdf(
            self.urdf,
            joints=self.joints,
            shoulder=self.shoulder,
            elbow=self.elbow,
            wrist=self.wrist,
            thumb=self.thumb,
            pinky=self.pinky,
            rest_posture=self.rest_posture,
        )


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
    """

    case: str = "table"
    demos_dir: Path | None = None
    pattern: str = "*.c3d"
    evolution: EvolutionConfig = field(default_factory=EvolutionConfig)
    retargeting: RetargetConfig = field(default_factory=RetargetConfig)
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

    def __post_init__(self) -> None:
        if not self.case:
            raise InvalidValueError("case: expected 'table', 'shelf' or a workspace JSON file")
        if self.n_check < 1:
            raise InvalidValueError(f"n_check: expected >= 1, got {self.n_check!r}")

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
