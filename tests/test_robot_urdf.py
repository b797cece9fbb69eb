"""Loading arms from URDF: a second arm, name checks, forward kinematics, Jacobians."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import pcaimit.robot
from pcaimit.errors import InvalidValueError, NameNotFoundError
from pcaimit.robot import Arm
from pcaimit.robot.arm import DEFAULT_URDF, HRP2_JOINTS

SECOND_JOINTS = ["sa", "sb", "sc", "elb", "wa", "wb", "wc"]


def _link(name: str, mass: float, z: float) -> str:
    return (
        f'<link name="{name}"><inertial><origin xyz="0 0 {z}"/><mass value="{mass}"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial></link>'
    )


def _joint(name: str, parent: str, child: str, xyz: str, axis: str, lo: float, hi: float) -> str:
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>'
        f'<limit lower="{lo}" upper="{hi}" effort="10" velocity="3"/></joint>'
    )


def _fixed(parent: str, child: str, xyz: str, rpy: str = "0 0 0") -> str:
    return (
        f'<joint name="{child}_fixed" type="fixed"><parent link="{parent}"/>'
        f'<child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/></joint><link name="{child}"/>'
    )


def second_arm_urdf() -> str:
    """A different 7-DOF arm on a small robot: torso and left-shoulder joints to lock, a
    rotated shoulder mount, roll-pitch-yaw shoulder, upper arm 0.30 m, an elbow offset along
    its axis, elbow bending the other way, forearm 0.22 m with a lateral wrist offset."""
    parts = [
        '<?xml version="1.0"?><robot name="second_arm">',
        '<link name="world_base"/>',
        _link("torso", 5.0, 0.2),
        _joint("torso_yaw", "world_base", "torso", "0 0 0.8", "0 0 1", -1, 1),
        _link("left_upper", 1.0, -0.1),
        _joint("left_shoulder", "torso", "left_upper", "0 0.2 0.35", "0 1 0", -2, 2),
        '<link name="mount"/>',
        '<joint name="mount_fixed" type="fixed"><parent link="torso"/><child link="mount"/>'
        '<origin xyz="0.05 -0.22 0.35" rpy="0.3 0 0"/></joint>',
        _link("s1", 0.4, 0.0),
        _joint("sa", "mount", "s1", "0 0 0", "1 0 0", -1.6, 0.3),
        _link("s2", 0.4, 0.0),
        _joint("sb", "s1", "s2", "0 0 0", "0 1 0", -3.0, 1.0),
        _link("upper", 1.8, -0.15),
        _joint("sc", "s2", "upper", "0 0 0", "0 0 1", -1.5, 1.5),
        _link("fore", 1.0, -0.11),
        _joint("elb", "upper", "fore", "0 0.02 -0.30", "0 1 0", 0.05, 2.5),
        _link("w1", 0.1, 0.0),
        _joint("wa", "fore", "w1", "0.01 0 -0.22", "0 0 1", -1.5, 1.5),
        _link("w2", 0.1, 0.0),
        _joint("wb", "w1", "w2", "0 0 0", "0 1 0", -1.5, 1.5),
        _link("palm", 0.4, -0.05),
        _joint("wc", "w2", "palm", "0 0 0", "1 0 0", -1.5, 1.5),
        _fixed("mount", "sh_c", "0 0 0"),
        _fixed("upper", "el_c", "0 0.02 -0.30"),
        _fixed("fore", "wr_c", "0.01 0 -0.22"),
        _fixed("palm", "hand_a", "0.03 0 -0.08"),
        _fixed("palm", "hand_b", "-0.03 0 -0.08"),
        "</robot>",
    ]
    return "\n".join(parts)


@pytest.fixture(scope="module")
def second_arm_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("robots") / "second_arm.urdf"
    path.write_text(second_arm_urdf())
    return path


@pytest.fixture(scope="module")
def second_arm(second_arm_path: Path) -> Arm:
    return Arm.from_urdf(
        second_arm_path,
        joints=SECOND_JOINTS,
        shoulder="sh_c",
        elbow="el_c",
        wrist="wr_c",
        thumb="hand_a",
        pinky="hand_b",
        rest_posture=[0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0],
    )


def test_public_api_sorted_and_resolves() -> None:
    assert pcaimit.robot.__all__ == sorted(pcaimit.robot.__all__)
    for name in pcaimit.robot.__all__:
        assert getattr(pcaimit.robot, name) is not None


def test_default_urdf_is_bundled() -> None:
    assert DEFAULT_URDF.is_file()
    arm = Arm.default()
    assert arm.joint_names == HRP2_JOINTS
    assert arm.reach == pytest.approx((2 * 0.25 * np.sin(np.deg2rad(22.5)), 0.5))
    with pytest.raises(ValueError):
        arm.rest_posture[0] = 1.0  # read-only


def test_second_arm_round_trip(second_arm: Arm) -> None:
    assert second_arm.model.nq == 7  # torso and left shoulder are locked
    # reach against brute force over the elbow's range
    q = np.zeros((20001, 7))
    q[:, 3] = np.linspace(second_arm.lower[3], second_arm.upper[3], 20001)
    r = np.linalg.norm(second_arm.position(q, "wrist"), axis=1)
    assert second_arm.reach == pytest.approx((r.min(), r.max()), abs=1e-8)
    rng = np.random.default_rng(12)
    q = rng.uniform(second_arm.lower, second_arm.upper, size=(3000, 7))
    p = second_arm.augmented(q)
    q_back = second_arm.ik(p, continuous=False)
    assert np.all(q_back >= second_arm.lower) and np.all(q_back <= second_arm.upper)
    p_back = second_arm.augmented(q_back)
    np.testing.assert_allclose(p_back[:, :3], p[:, :3], atol=1e-9, rtol=0)
    np.testing.assert_allclose(np.angle(np.exp(1j * (p_back[:, 3] - p[:, 3]))), 0.0, atol=1e-9)


@pytest.mark.parametrize("which", ["default", "second"])
def test_forward_kinematics_matches_pinocchio(second_arm: Arm, which: str) -> None:
    arm = Arm.default() if which == "default" else second_arm
    frames = {
        "default": ["shoulder", "elbow", "wrist", "thumb", "pinky"],
        "second": ["sh_c", "el_c", "wr_c", "hand_a", "hand_b"],
    }[which]
    rng = np.random.default_rng(13)
    q = rng.uniform(arm.lower, arm.upper, size=(20, 7))
    points = arm.positions(q)
    model, data = arm.model, arm.model.createData()
    for i in range(20):
        pin.forwardKinematics(model, data, q[i])
        pin.updateFramePlacements(model, data)
        origin = data.oMf[model.getFrameId(frames[0])].translation
        for role, frame in zip(
            ["shoulder", "elbow", "wrist", "thumb", "pinky"], frames, strict=True
        ):
            expected = data.oMf[model.getFrameId(frame)].translation - origin
            np.testing.assert_allclose(getattr(points, role)[i], expected, atol=1e-12)
            np.testing.assert_allclose(arm.position(q[i], role), expected, atol=1e-12)


@pytest.mark.parametrize("point", ["elbow", "wrist", "thumb", "pinky"])
def test_jacobian_against_finite_differences(second_arm: Arm, point: str) -> None:
    rng = np.random.default_rng(14)
    q = rng.uniform(second_arm.lower, second_arm.upper, size=(3, 7))
    jac = second_arm.jacobian(q, point)
    assert jac.shape == (3, 3, 7)
    h = 1e-6
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = h
        numeric = (second_arm.position(q + dq, point) - second_arm.position(q - dq, point)) / (
            2 * h
        )
        np.testing.assert_allclose(jac[:, :, j], numeric, atol=1e-8)


def test_misspelt_joint_lists_valid_names() -> None:
    joints = list(HRP2_JOINTS)
    joints[3] = "r_elbow_pich"
    with pytest.raises(NameNotFoundError) as info:
        Arm.from_urdf(
            DEFAULT_URDF, joints=joints, shoulder="shoulder", elbow="elbow", wrist="wrist"
        )
    assert str(info.value) == (
        "joint 'r_elbow_pich' not found in the model; valid: r_elbow_pitch, "
        "r_shoulder_pitch, r_shoulder_roll, r_shoulder_yaw, r_wrist_pitch, r_wrist_roll, "
        "r_wrist_yaw"
    )
    err = info.value
    assert (err.kind, err.name, err.where) == ("joint", "r_elbow_pich", "the model")
    assert "r_elbow_pitch" in err.valid and "r_elbow_pich" not in err.valid


def test_misspelt_frame_lists_valid_names(second_arm_path: Path) -> None:
    with pytest.raises(NameNotFoundError) as info:
        Arm.from_urdf(
            second_arm_path, joints=SECOND_JOINTS, shoulder="sh_c", elbow="el_c", wrist="wr_C"
        )
    message = str(info.value)
    assert message.startswith("wrist frame 'wr_C' not found in the model; valid: ")
    assert ", wr_c," in message and "el_c" in message
    assert info.value.kind == "wrist frame" and "wr_c" in info.value.valid


def test_unknown_point() -> None:
    arm = Arm.from_urdf(
        DEFAULT_URDF, joints=HRP2_JOINTS, shoulder="shoulder", elbow="elbow", wrist="wrist"
    )
    with pytest.raises(NameNotFoundError) as info:
        arm.position(np.zeros(7), "thumb")
    assert str(info.value) == (
        "point 'thumb' not found in arm 'hrp2_right_arm'; valid: shoulder, elbow, wrist"
    )
    assert info.value.valid == ("shoulder", "elbow", "wrist")


def test_structure_errors() -> None:
    with pytest.raises(InvalidValueError) as info:
        Arm.from_urdf(
            DEFAULT_URDF, joints=HRP2_JOINTS, shoulder="elbow", elbow="elbow", wrist="wrist"
        )
    assert str(info.value) == (
        "shoulder frame is 0.25 m from the axis of joint 'r_shoulder_pitch', more than half the "
        "upper arm (0 m from the shoulder frame to the elbow frame); put the shoulder frame at "
        "the shoulder (on or near the three shoulder axes)"
    )
    swapped = list(HRP2_JOINTS)
    swapped[0], swapped[1] = swapped[1], swapped[0]
    with pytest.raises(InvalidValueError, match="must form one serial chain in this order"):
        Arm.from_urdf(
            DEFAULT_URDF, joints=swapped, shoulder="shoulder", elbow="elbow", wrist="wrist"
        )
    with pytest.raises(InvalidValueError, match="expected 7 distinct joint names"):
        Arm.from_urdf(
            DEFAULT_URDF, joints=HRP2_JOINTS[:6], shoulder="shoulder", elbow="elbow", wrist="wrist"
        )
    with pytest.raises(InvalidValueError, match="urdf: no such file"):
        Arm.from_urdf(
            "/nonexistent/arm.urdf",
            joints=HRP2_JOINTS,
            shoulder="shoulder",
            elbow="elbow",
            wrist="wrist",
        )
    with pytest.raises(InvalidValueError, match="rest_posture: joint 'r_elbow_pitch'"):
        Arm.from_urdf(
            DEFAULT_URDF,
            joints=HRP2_JOINTS,
            shoulder="shoulder",
            elbow="elbow",
            wrist="wrist",
            rest_posture=[0, 0, 0, 0.5, 0, 0, 0],
        )


def test_arm_pickles_for_process_pools():
    import pickle

    arm = Arm.default()
    clone = pickle.loads(pickle.dumps(arm))
    q = np.tile(arm.rest_posture, (5, 1))
    q[:, 0] = np.linspace(0.0, -0.8, 5)
    np.testing.assert_array_equal(clone.augmented(q), arm.augmented(q))
    assert clone.torque_cost(q, 0.02) == arm.torque_cost(q, 0.02)
    assert clone.joint_names == arm.joint_names and clone.name == arm.name


def test_digest_identifies_the_arm(second_arm: Arm, second_arm_path: Path) -> None:
    import pickle
    import subprocess
    import sys

    arm = Arm.default()
    digest = arm.digest()
    assert len(digest) == 64 and int(digest, 16) >= 0
    assert Arm.default().digest() == digest
    assert pickle.loads(pickle.dumps(arm)).digest() == digest
    # the same in a fresh process (a cache key must not depend on memory addresses)
    code = "from pcaimit.robot import Arm; print(Arm.default().digest())"
    fresh = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert fresh.stdout.strip() == digest
    # every defining part changes it
    _, frame_ids, rest, name, _ = arm.__reduce__()[1]
    model = arm.model
    moved = rest.copy()
    moved[3] -= 0.1
    assert Arm(model, frame_ids, rest_posture=moved, name=name).digest() != digest
    assert Arm(model, frame_ids, rest_posture=rest, name=name).digest() == digest
    assert Arm(model, frame_ids, rest_posture=rest, name="other").digest() != digest
    fewer = {k: v for k, v in frame_ids.items() if k != "thumb"}
    assert Arm(model, fewer, rest_posture=rest, name=name).digest() != digest
    limited = model.copy()
    limited.upperPositionLimit[0] -= 0.01
    assert Arm(limited, frame_ids, rest_posture=rest, name=name).digest() != digest
    assert second_arm.digest() != digest


def test_an_arm_unpickled_again_in_a_process_is_the_one_built_first(second_arm: Arm) -> None:
    """A process pool unpickles the arm once per offspring task: the second and later
    times are a lookup (the arm is immutable; its data buffers are per thread)."""
    import pickle

    arm = Arm.default()
    data = pickle.dumps(arm)
    first = pickle.loads(data)
    assert first is not arm and first.digest() == arm.digest()
    assert pickle.loads(data) is first
    assert pickle.loads(pickle.dumps(first)) is first
    other = pickle.loads(pickle.dumps(second_arm))
    assert other is not first and other.digest() == second_arm.digest()
    assert other.urdf_path == second_arm.urdf_path
    # the rest posture is part of what is looked up
    moved = Arm(arm.model, arm._frame_ids, rest_posture=arm.rest_posture * 0.5, name=arm.name)
    clone = pickle.loads(pickle.dumps(moved))
    assert clone is not first
    np.testing.assert_array_equal(clone.rest_posture, moved.rest_posture)


def test_arm_from_archive_refuses_what_is_not_a_model_archive() -> None:
    from pcaimit.robot.arm import arm_from_archive

    arm = Arm.default()
    with pytest.raises(RuntimeError):
        arm_from_archive("not an archive", arm._frame_ids, arm.rest_posture, arm.name)
    with pytest.raises(InvalidValueError, match="rest_posture"):
        arm_from_archive(arm.model_archive(), arm._frame_ids, arm.upper + 1.0, arm.name)
