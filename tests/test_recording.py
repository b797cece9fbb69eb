"""The Rerun recording of a motion: the arm from its URDF, animated by columns, z-up, q_E
under its own plot (no Prefect: :mod:`pcaimit_flows.recording` directly)."""

from __future__ import annotations

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

from pcaimit_flows.recording import joint_quaternions, record_motion  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402
from rerun.urdf import UrdfTree  # noqa: E402

from pcaimit.case_study import bundled_demo_folder, common_start  # noqa: E402
from pcaimit.database import MotionDatabase  # noqa: E402
from pcaimit.retargeting import retarget_folder  # noqa: E402
from pcaimit.robot import Arm  # noqa: E402
from pcaimit.robot.arm import DEFAULT_URDF  # noqa: E402
from pcaimit.workspace import load_workspace  # noqa: E402


@pytest.fixture(scope="module")
def database() -> MotionDatabase:
    arm = Arm.default()
    demos = retarget_folder(bundled_demo_folder("table"), arm)
    return MotionDatabase.from_primitives(
        np.stack([d.p for d in demos]),
        load_workspace("table"),
        start=common_start(demos),
        dt=demos[0].dt,
        arm=arm,
    )


def _rerun_quaternion(joint, value: float) -> np.ndarray:
    tr = joint.compute_transform(value, clamp=False)
    return np.array(tr.quaternion.as_arrow_array().to_pylist()[0])


def test_joint_quaternions_equal_reruns_own_joint_transforms():
    tree = UrdfTree.from_file_path(DEFAULT_URDF)
    joints = [j for j in tree.joints() if j.joint_type == "revolute"]
    assert len(joints) == 7
    q = np.random.default_rng(3).uniform(-1.5, 1.5, (6, 7))
    quats = joint_quaternions(joints, q)
    assert quats.shape == (6, 7, 4)
    for k, joint in enumerate(joints):
        for i in range(len(q)):
            ref = _rerun_quaternion(joint, q[i, k])
            sign = np.sign(ref @ quats[i, k])  # q and -q are the same rotation
            # rerun computes in float32
            assert np.abs(ref - sign * quats[i, k]).max() < 1e-6, (joint.name, i)
    # and the check can fail: the angle of the wrong joint gives another rotation
    wrong = joint_quaternions(joints, q[:, ::-1])
    ref = _rerun_quaternion(joints[0], q[0, 0])
    sign = np.sign(ref @ wrong[0, 0])
    assert np.abs(ref - sign * wrong[0, 0]).max() > 1e-3


def test_motion_recording_draws_the_urdf_arm_animated_by_columns(database, tmp_path):
    motion = database.generate(np.array([0.35, -0.15, -0.25]))
    path = record_motion(motion, database, tmp_path / "m.rrd")
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    lines = reader.store().summary().splitlines()
    entities = {line.split()[0]: line for line in lines}
    visuals = {e for e in entities if "/visual_geometries/" in e}
    links = {e.split("/visual_geometries/")[1].split("/")[0] for e in visuals}
    assert links == {
        "r_shoulder_pitch_link",
        "r_shoulder_roll_link",
        "r_upper_arm",
        "r_forearm",
        "r_wrist_yaw_link",
        "r_wrist_pitch_link",
        "r_hand",
    }
    assert "ViewCoordinates" in entities["/world"]
    joints = [e for e in entities if e.startswith("/world/motion/arm/joints/")]
    assert sorted(j.rsplit("/", 1)[1] for j in joints) == sorted(database.arm.joint_names)
    for joint in joints:
        line = next(ln for ln in lines if ln.startswith(joint + " ") and "'time'" in ln)
        assert f"rows={len(motion.t)}" in line, line
    # q_E has its own plot, not the torque curve's
    assert any(ln.startswith("/plots/elbow/q_E ") and "'time'" in ln for ln in lines)
    assert not any(ln.startswith("/plots/torque") for ln in lines)
