"""Rerun recordings: the review of a pipeline run, and a single generated motion.

``rerun runs/<case>/review.rrd`` replays a run: the workspace (region boxes, the table or
shelf) in the arm's z-up base frame, the condition sets coloured by state on the
``generation`` timeline (red unreachable, grey empty, green filled, orange filled or
improved in that generation), the demonstrations, each generation's primitives, the torque
curve (Fig. 4.3), and generated motions on the ``time`` timeline: the arm drawn from its
URDF (its ``<visual>`` geometry, through :mod:`rerun.urdf`, loaded once) performs them one
after another, animated with each motion's joint trajectory; their wrist paths and targets
stay drawn. Whole trajectories are sent as columns (:func:`rerun.send_columns`,
one call per joint), not frame by frame. Files are written to a temporary name and renamed
when the stream is closed (the footer is written on close), so a reader never sees half a
recording.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray
from rerun.urdf import UrdfJoint, UrdfTree
from scipy.spatial.transform import Rotation

from pcaimit.atomic_write import write_atomic_path
from pcaimit.case_study import CaseStudyResult, random_targets
from pcaimit.database import MotionDatabase
from pcaimit.database.motion_database import Motion
from pcaimit.errors import InvalidValueError
from pcaimit.robot import Arm
from pcaimit.workspace.regions import Workspace

__all__ = [
    "APP_ID",
    "arm_chain",
    "blueprint",
    "joint_quaternions",
    "joint_transform_columns",
    "log_arm_motion",
    "log_motion_path",
    "log_urdf",
    "record_motion",
    "record_run",
    "send_joint_trajectory",
]

APP_ID = "pcaimit"

_RED = (220, 50, 47)
_GREY = (150, 150, 150)
_GREEN = (40, 160, 60)
_ORANGE = (255, 140, 0)
_BLUE = (38, 110, 220)
_BROWN = (139, 90, 43)

#: Seconds between two motions of the review on the ``time`` timeline.
_PAUSE = 0.5

#: The transform frame of the ``world`` entity (Rerun's implicit, entity-derived frame).
_WORLD_FRAME = "tf#/world"


def blueprint(*, motion: bool = False) -> rrb.Blueprint:
    """The layout: the 3D scene beside the plots.

    Args:
        motion: the layout of one generated motion (3D scene and the elbow elevation angle
            q_E) instead of a run's review (3D scene, the torque curve of Fig. 4.3 and the
            coverage).
    """
    plots = (
        [rrb.TimeSeriesView(origin="plots/elbow", name="elbow elevation angle q_E [rad]")]
        if motion
        else [
            rrb.TimeSeriesView(origin="plots/torque", name="average torque cost (Fig. 4.3)"),
            rrb.TimeSeriesView(origin="plots/coverage", name="coverage of the condition sets"),
        ]
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="workspace and motions"),
            rrb.Vertical(*plots),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


def arm_chain(arm: Arm, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Shoulder, elbow, wrist and hand (mid thumb-pinky, else the wrist) per frame,
    shape ``(n_frames, 4, 3)`` in [m]; NaN frames of ``q`` give NaN points."""
    good = np.isfinite(q).all(axis=1)
    out = np.full((q.shape[0], 4, 3), np.nan)
    if good.any():
        pts = arm.positions(q[good])
        hand = (
            pts.wrist if pts.thumb is None or pts.pinky is None else 0.5 * (pts.thumb + pts.pinky)
        )
        out[good] = np.stack([pts.shoulder, pts.elbow, pts.wrist, hand], axis=1)
    return out


def _log_workspace(rec: rr.RecordingStream, workspace: Workspace) -> None:
    # the arm's base frame: x forward, y left, z up (data/robots/README.md)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    b = workspace.region_bounds
    half = np.maximum(0.5 * (b[:, 1] - b[:, 0]), 1e-3)
    rec.log(
        "world/workspace/regions",
        rr.Boxes3D(
            centers=0.5 * (b[:, 0] + b[:, 1]),
            half_sizes=half,
            colors=[_GREY] * len(b),
            labels=[f"region {i}" for i in range(len(b))],
            show_labels=False,
        ),
        static=True,
    )
    if workspace.furniture:
        lo = np.array([f.lower for f in workspace.furniture])
        hi = np.array([f.upper for f in workspace.furniture])
        rec.log(
            "world/furniture",
            rr.Boxes3D(
                centers=0.5 * (lo + hi),
                half_sizes=np.maximum(0.5 * (hi - lo), 1e-3),
                colors=[_BROWN] * len(lo),
                labels=[f.name for f in workspace.furniture],
                fill_mode="solid",
            ),
            static=True,
        )


def log_urdf(rec: rr.RecordingStream, urdf: Path, entity: str) -> UrdfTree:
    """The arm's URDF under ``entity`` (static), its root link attached to ``world``.

    Each arm gets its own frame names (``<entity>/<link>``) and its own static-transform
    entity, so that several arms can move independently in one recording.
    """
    prefix = f"{entity}/"
    tree = UrdfTree.from_file_path(
        urdf,
        entity_path_prefix=entity,
        frame_prefix=prefix,
        static_transform_entity_path=f"/{entity}/urdf_static",
    )
    tree.log_to_recording(rec)
    rec.log(
        f"{entity}/base",
        rr.Transform3D(parent_frame=_WORLD_FRAME, child_frame=prefix + tree.root_link().name),
        static=True,
    )
    return tree


def log_motion_path(
    rec: rr.RecordingStream, entity: str, motion: Motion, color: Sequence[int]
) -> None:
    """The wrist path and the target of a motion (static), in ``color`` (RGB)."""
    rec.log(
        f"{entity}/wrist_path",
        rr.LineStrips3D([motion.p[:, :3]], colors=[color], radii=0.003),
        static=True,
    )
    rec.log(
        f"{entity}/target",
        rr.Points3D([motion.p[-1, :3]], radii=0.015, colors=[color]),
        static=True,
    )


def log_arm_motion(
    rec: rr.RecordingStream,
    entity: str,
    motion: Motion,
    joint_names: Sequence[str],
    urdf: Path,
    color: Sequence[int],
) -> None:
    """One motion: the wrist path and target (static), and the arm of ``urdf`` animated with
    ``motion.q`` on the ``time`` timeline, one :func:`rerun.send_columns` call per joint.

    Args:
        rec: the recording.
        entity: entity path of the motion (``world/...``).
        motion: the motion, ``t`` shape ``(n_steps,)`` in [s], ``q`` shape ``(n_steps, 7)``
            in [rad] (NaN rows, frames the arm cannot reach, are left out: the arm holds
            its last pose).
        joint_names: the URDF joints of the 7 columns of ``motion.q``.
        urdf: the arm's URDF, with ``<visual>`` geometry.
        color: RGB of the wrist path and target.
    """
    log_motion_path(rec, entity, motion, color)
    prefix = f"{entity}/arm"
    tree = log_urdf(rec, urdf, prefix)
    send_joint_trajectory(rec, tree, prefix, motion.t, motion.q, joint_names)


def send_joint_trajectory(
    rec: rr.RecordingStream,
    tree: UrdfTree,
    prefix: str,
    t: NDArray[np.float64],
    q: NDArray[np.float64],
    joint_names: Sequence[str],
) -> None:
    """Animate a URDF arm loaded under ``prefix`` (frames ``<prefix>/<link>``) with a joint
    trajectory on the ``time`` timeline: one :func:`rerun.send_columns` call per joint.

    Args:
        rec: the recording.
        tree: the URDF, as :func:`rerun.urdf.UrdfTree.from_file_path` loaded it.
        prefix: its entity path and frame prefix.
        t: times, shape ``(n_steps,)`` in [s].
        q: joint angles, shape ``(n_steps, n_joints)`` in [rad]; rows with NaN (frames the
            arm cannot reach) are left out, so the arm holds its last pose.
        joint_names: the URDF joints of the columns of ``q`` (names the URDF lacks are
            skipped).
    """
    good = np.isfinite(q).all(axis=1)
    if not good.any():
        return
    time = rr.TimeColumn("time", duration=np.asarray(t, dtype=np.float64)[good])
    found = [(k, tree.get_joint_by_name(name)) for k, name in enumerate(joint_names)]
    joints = [(k, j) for k, j in found if j is not None]
    quats = joint_quaternions([j for _, j in joints], q[good][:, [k for k, _ in joints]])
    for i, (_, joint) in enumerate(joints):
        rec.send_columns(
            f"{prefix}/joints/{joint.name}",
            indexes=[time],
            columns=joint_transform_columns(joint, quats[:, i], f"{prefix}/"),
        )


def joint_quaternions(joints: Sequence[UrdfJoint], q: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation of each revolute URDF joint's child frame in its parent frame, per step:
    ``R(origin rpy) Rot(axis, q)``.

    With ``Q0`` the quaternion of the origin and ``Q1 = Q0 (axis, 0)`` (the origin followed
    by a half turn about the axis), the rotation by ``q`` about the axis gives
    ``Q(q) = cos(q/2) Q0 + sin(q/2) Q1``: two constant quaternions per joint (one
    :mod:`scipy.spatial.transform` call for all joints), then a sine and a cosine per step
    (2.2 ms through scipy per 201-step, 7-joint trajectory; 0.1 ms this way).

    Args:
        joints: revolute joints, ``n_joints`` of them.
        q: their angles, shape ``(n_steps, n_joints)`` in [rad].

    Returns:
        quaternions ``(x, y, z, w)``, shape ``(n_steps, n_joints, 4)`` (what
        :meth:`rerun.urdf.UrdfJoint.compute_transform` gives one value at a time).
    """
    q = np.asarray(q, dtype=np.float64)
    q0, q1 = _joint_quaternion_pair(
        tuple(tuple(float(v) for v in j.axis) for j in joints),
        tuple(tuple(float(v) for v in j.origin_rpy) for j in joints),
    )
    half = 0.5 * q
    return np.cos(half)[..., None] * q0 + np.sin(half)[..., None] * q1


@lru_cache(maxsize=64)
def _joint_quaternion_pair(
    axes: tuple[tuple[float, ...], ...], rpy: tuple[tuple[float, ...], ...]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``Q0`` and ``Q1`` of :func:`joint_quaternions` for joints with these axes and origin
    angles, shape ``(n_joints, 4)`` each (cached: an arm's are the same for every motion)."""
    n_joints = len(axes)
    unit = np.array(axes, dtype=np.float64).reshape(n_joints, 3)
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    # URDF rpy: fixed-axis roll, pitch, yaw = extrinsic x-y-z
    origin = Rotation.from_euler("xyz", np.array(rpy, dtype=np.float64).reshape(n_joints, 3))
    half_turn = Rotation.from_quat(np.hstack([unit, np.zeros((n_joints, 1))]))
    q0 = origin.as_quat(canonical=False)
    q1 = (origin * half_turn).as_quat(canonical=False)
    q0.setflags(write=False)
    q1.setflags(write=False)
    return q0, q1


def joint_transform_columns(joint: UrdfJoint, quaternions: NDArray[np.float64], prefix: str) -> Any:
    """The :class:`rerun.Transform3D` columns of one joint over a trajectory, for
    :func:`rerun.send_columns`.

    Every row carries the whole transform (translation, quaternion, parent and child
    frame), so that each time point stands on its own in the viewer. Only the quaternions
    change from one motion to the next: the other three columns are built once per joint,
    frame prefix and number of steps (:func:`_constant_joint_columns`) and reused.
    :meth:`rerun.urdf.UrdfJoint.compute_transform_columns` gives the same transforms but
    builds them from Python lists: 0.75 ms per joint and 201 steps; building all four
    columns here took 134 us, the quaternion alone 20 us (``benchmarks/bench_recording.py``).

    Args:
        joint: a revolute joint of the arm's URDF.
        quaternions: its rotations ``(x, y, z, w)``, shape ``(n_steps, 4)``.
        prefix: the frame prefix the URDF was loaded with.
    """
    constant = _constant_joint_columns(
        tuple(float(v) for v in joint.origin_xyz),
        prefix + joint.parent_link,
        prefix + joint.child_link,
        len(quaternions),
    )
    return rr.ComponentColumnList([*constant, *rr.Transform3D.columns(quaternion=quaternions)])


@lru_cache(maxsize=512)
def _constant_joint_columns(
    origin_xyz: tuple[float, ...], parent_frame: str, child_frame: str, n_steps: int
) -> Any:
    """The translation, parent-frame and child-frame columns of a joint's transform over
    ``n_steps`` rows (the same on every row); cached, as they are the same for every motion
    of an arm."""
    return rr.Transform3D.columns(
        translation=np.tile(np.asarray(origin_xyz, dtype=np.float64), (n_steps, 1)),
        parent_frame=[parent_frame] * n_steps,
        child_frame=[child_frame] * n_steps,
    )


def _save(
    path: Path, recording_id: str, write: Callable[[rr.RecordingStream], None], *, motion: bool
) -> Path:
    def to_path(tmp: Path) -> None:
        # the file footer is written when the stream closes, so close it before the rename
        with rr.RecordingStream(APP_ID, recording_id=recording_id) as rec:
            rec.save(tmp, default_blueprint=blueprint(motion=motion))
            write(rec)

    return write_atomic_path(path, to_path)


def _urdf_of(arm: Arm, urdf: Path | None) -> Path:
    """``urdf``, else the URDF ``arm`` was loaded from."""
    path = urdf if urdf is not None else arm.urdf_path
    if path is None:
        raise InvalidValueError(
            f"arm {arm.name!r} was not loaded from a URDF: pass the URDF to draw it (urdf=)"
        )
    return path


def record_run(
    result: CaseStudyResult,
    path: Path,
    *,
    seed: int = 0,
    n_motions: int = 3,
    urdf: Path | None = None,
) -> Path:
    """Write the review recording of a pipeline run (see the module docstring).

    Args:
        result: the run's demonstrations, condition sets, evolution and database.
        path: the ``.rrd`` file.
        seed: seed of the random targets of the generated motions.
        n_motions: generated motions to animate.
        urdf: the URDF of the run's arm (drawn in the viewer); default the one the
            database's arm was loaded from.
    """
    db = result.database
    urdf = _urdf_of(db.arm, urdf)
    cs = result.condition_sets
    kept = np.flatnonzero(cs.reachable)

    def write(rec: rr.RecordingStream) -> None:
        _log_workspace(rec, result.workspace)
        rec.log(
            "world/demonstrations",
            rr.LineStrips3D(
                [d.p[:, :3] for d in result.demos],
                colors=[_BLUE] * len(result.demos),
                labels=[d.source.name for d in result.demos],
                radii=0.003,
            ),
            static=True,
        )
        for pop in result.evolution.history:
            rec.set_time("generation", sequence=pop.generation)
            colors = np.array([_RED] * len(cs.xyz), dtype=np.uint8)
            for j, i in enumerate(kept):
                slot = pop.slots[j]
                changed = slot is not None and slot.generation == pop.generation
                colors[i] = (
                    _ORANGE
                    if changed and pop.generation > 0
                    else (_GREEN if slot is not None else _GREY)
                )
            rec.log(
                "world/condition_sets",
                rr.Points3D(
                    cs.xyz, colors=colors, radii=0.01, labels=[f"cs{j}" for j in range(len(cs.xyz))]
                ),
            )
            offspring = [s for s in pop.slots if s is not None]
            if offspring:
                rec.log(
                    "world/primitives",
                    rr.LineStrips3D(
                        [s.p[:, :3] for s in offspring],
                        colors=[
                            _ORANGE if s.generation == pop.generation else _GREEN for s in offspring
                        ],
                        labels=[s.label for s in offspring],
                        radii=0.002,
                    ),
                )
            else:
                rec.log("world/primitives", rr.Clear(recursive=False))
        rec.reset_time()
        generations = rr.TimeColumn(
            "generation", sequence=[pop.generation for pop in result.evolution.history]
        )
        rec.send_columns(
            "plots/torque/average",
            indexes=[generations],
            columns=rr.Scalars.columns(
                scalars=[pop.average_cost for pop in result.evolution.history]
            ),
        )
        rec.send_columns(
            "plots/coverage/fraction",
            indexes=[generations],
            columns=rr.Scalars.columns(scalars=[pop.coverage for pop in result.evolution.history]),
        )
        rec.log(
            "plots/torque/average",
            rr.SeriesLines(names="average torque cost [N^2 m^2 s]"),
            static=True,
        )
        rec.log("plots/coverage/fraction", rr.SeriesLines(names="filled / reachable"), static=True)
        targets = random_targets(result, n_motions, np.random.default_rng(seed + 1))
        palette = [(200, 30, 30), (30, 130, 200), (120, 60, 180), (20, 150, 120)]
        # one arm, loaded once, performs the motions one after another on the time timeline
        tree = log_urdf(rec, urdf, "world/arm")
        start = 0.0
        for k, x in enumerate(targets):
            motion = db.generate(x)
            log_motion_path(rec, f"world/motions/m{k}", motion, palette[k % len(palette)])
            t = np.asarray(motion.t, dtype=np.float64) + start
            send_joint_trajectory(rec, tree, "world/arm", t, motion.q, db.arm.joint_names)
            start = float(t[-1]) + _PAUSE

    return _save(path, f"{result.case}-review", write, motion=False)


def record_motion(
    motion: Motion,
    db: MotionDatabase,
    path: Path,
    *,
    first: Motion | None = None,
    change_at: float | None = None,
    urdf: Path | None = None,
) -> Path:
    """Write one generated motion (and, after re-planning, the motion it replaced).

    Args:
        motion: the motion to animate.
        db: its database (workspace and arm).
        path: the ``.rrd`` file.
        first: the original motion when ``motion`` is a re-planned one (drawn faint).
        change_at: the re-planning instant in [s].
        urdf: the URDF of the database's arm (drawn in the viewer); default the one the
            arm was loaded from.
    """
    urdf = _urdf_of(db.arm, urdf)

    def write(rec: rr.RecordingStream) -> None:
        _log_workspace(rec, db.workspace)
        if first is not None:
            rec.log(
                "world/original/wrist_path",
                rr.LineStrips3D([first.p[:, :3]], colors=[_GREY]),
                static=True,
            )
            rec.log(
                "world/original/target",
                rr.Points3D([first.p[-1, :3]], radii=0.015, colors=[_GREY]),
                static=True,
            )
        if change_at is not None:
            k = int(np.argmin(np.abs(motion.t - change_at)))
            rec.log(
                "world/change",
                rr.Points3D(
                    [motion.p[k, :3]],
                    radii=0.012,
                    colors=[_ORANGE],
                    labels=[f"t_c = {change_at:g} s"],
                ),
                static=True,
            )
        log_arm_motion(rec, "world/motion", motion, db.arm.joint_names, urdf, _RED)
        rec.send_columns(
            "plots/elbow/q_E",
            indexes=[rr.TimeColumn("time", duration=np.asarray(motion.t, dtype=np.float64))],
            columns=rr.Scalars.columns(scalars=np.asarray(motion.p[:, 3], dtype=np.float64)),
        )
        rec.log("plots/elbow/q_E", rr.SeriesLines(names="q_E [rad]"), static=True)

    return _save(path, "generated-motion", write, motion=True)
