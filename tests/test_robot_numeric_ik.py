"""Bundled arms, the numeric IK on an offset-shoulder arm, and robot JSON files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pcaimit.errors import RobotFormatError, UnreachableTargetError
from pcaimit.robot import Arm, bundled_arms, load_robot
from pcaimit.robot.augmented_jacobian import augmented_jacobian
from pcaimit.robot.bundled_arms import BUNDLED_ARMS
from pcaimit.robot.numeric_ik import _evaluate, _pose

PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
OFFSET = 0.069  # [m] between the first two shoulder axes, as on Baxter/Sawyer-type arms


def wrapped(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def offset_urdf(tmp_path: Path, offset: float = OFFSET) -> Path:
    """The bundled Panda-like URDF with joint 2 moved ``offset`` off joint 1's axis."""
    text = Arm.bundled("panda").name and BUNDLED_ARMS[1].path.read_text()
    old = '<origin xyz="0 0 0" rpy="-1.5707963268 0 0"/>'
    assert text.count(old) == 1
    path = tmp_path / "offset_arm.urdf"
    path.write_text(text.replace(old, f'<origin xyz="{offset} 0 0" rpy="-1.5707963268 0 0"/>'))
    return path


@pytest.fixture(scope="module")
def offset_arm(tmp_path_factory: pytest.TempPathFactory) -> Arm:
    path = offset_urdf(tmp_path_factory.mktemp("offset"))
    return Arm.from_urdf(
        path,
        joints=PANDA_JOINTS,
        shoulder="shoulder",
        elbow="elbow",
        wrist="wrist",
        thumb="thumb",
        pinky="pinky",
        rest_posture=BUNDLED_ARMS[1].rest_posture,
    )


def random_postures(arm: Arm, rng: np.random.Generator, n: int) -> np.ndarray:
    q = np.empty((n, 7))
    q[:, :4] = rng.uniform(arm.lower[:4], arm.upper[:4], size=(n, 4))
    q[:, 4:] = arm.rest_posture[4:]
    return q


def round_trip_ok(arm: Arm, p: np.ndarray) -> np.ndarray:
    ok = arm.reachable(p, continuous=False)
    good = np.zeros(len(p), dtype=bool)
    q = arm.ik(p[ok], continuous=False)
    back = arm.augmented(q)
    good[ok] = (np.linalg.norm(back[:, :3] - p[ok, :3], axis=1) <= 1e-4) & (
        np.abs(wrapped(back[:, 3] - p[ok, 3])) <= 1e-3
    )
    return good


def test_registry_sorted_and_every_file_exists() -> None:
    names = bundled_arms()
    assert names == tuple(sorted(names)) and len(set(names)) == len(names)
    assert names == ("hrp2", "panda")
    for entry in BUNDLED_ARMS:
        assert entry.path.is_file(), entry.path
        arm = Arm.bundled(entry.name)
        assert arm.point_names == ("shoulder", "elbow", "wrist", "thumb", "pinky")
        assert arm.joint_names == entry.joints


def test_default_is_the_bundled_hrp2() -> None:
    assert Arm.default().digest() == Arm.bundled("hrp2").digest()
    assert Arm.default().digest() != Arm.bundled("panda").digest()


def test_panda_dh_geometry() -> None:
    # Franka's DH table: d1 = 0.333, d3 = 0.316, a4 = -a5 = 0.0825, d5 = 0.384, a7 = 0.088
    arm = Arm.bundled("panda")
    assert arm.ik_method == "analytic"
    q = np.zeros(7)
    pts = arm.positions(q)
    np.testing.assert_allclose(pts.shoulder, 0.0, atol=1e-12)
    # at q = 0 the arm points along joint 1's axis, to the right (-y): d3 + d5 along -y,
    # the elbow 0.0825 m (a4) off that line
    np.testing.assert_allclose(pts.elbow, [0.0, -0.316, -0.0825], atol=1e-9)
    np.testing.assert_allclose(pts.wrist, [0.0, -0.700, 0.0], atol=1e-9)  # 0.316 + 0.384
    # the rest posture hangs: upper arm straight down, forearm forward
    rest = arm.positions(arm.rest_posture)
    np.testing.assert_allclose(rest.elbow[:2], [0.0825, 0.0], atol=1e-9)
    assert rest.elbow[2] == pytest.approx(-0.316) and rest.wrist[0] > 0.3
    np.testing.assert_allclose(arm.lower[3], -3.0718) and np.testing.assert_allclose(
        arm.upper[3], -0.0698
    )


def test_panda_round_trip_and_other_elbow_solution() -> None:
    arm = Arm.bundled("panda")
    rng = np.random.default_rng(7)
    p = arm.augmented(random_postures(arm, rng, 300))
    good = round_trip_ok(arm, p)
    assert good.mean() >= 0.95, good.mean()


def test_offset_arm_uses_numeric_ik(offset_arm: Arm) -> None:
    assert offset_arm.ik_method == "numeric"
    # the shoulder point is carried by the first joint: it moves
    s = offset_arm.positions(np.array([1.0, 0, 0, -1.0, 0, 2.9, 0])).shoulder
    assert np.linalg.norm(s) > 0.05


def test_offset_arm_round_trip(offset_arm: Arm) -> None:
    rng = np.random.default_rng(11)
    p = offset_arm.augmented(random_postures(offset_arm, rng, 300))
    good = round_trip_ok(offset_arm, p)
    assert good.mean() >= 0.95, good.mean()


def test_round_trip_check_can_fail(offset_arm: Arm) -> None:
    rng = np.random.default_rng(11)
    p = offset_arm.augmented(random_postures(offset_arm, rng, 20))
    wrong = p.copy()
    wrong[:, 3] += 0.01  # targets that differ from the ones solved for
    ok = offset_arm.reachable(wrong, continuous=False)
    assert ok.sum() >= 10
    q = offset_arm.ik(wrong[ok], continuous=False)
    assert np.abs(wrapped(offset_arm.augmented(q)[:, 3] - p[ok, 3])).max() > 1e-3


def test_offset_arm_trajectory_continuous_and_within_limits(offset_arm: Arm) -> None:
    t = np.linspace(0.0, 1.0, 201)[:, None]
    s = 3 * t**2 - 2 * t**3
    goal = np.array([-0.9, 1.2, 1.57, -1.5, *offset_arm.rest_posture[4:]])
    q_true = offset_arm.rest_posture + s * (goal - offset_arm.rest_posture)
    p = offset_arm.augmented(q_true)
    q = offset_arm.ik(p)
    back = offset_arm.augmented(q)
    np.testing.assert_allclose(back[:, :3], p[:, :3], atol=1e-9)
    np.testing.assert_allclose(wrapped(back[:, 3] - p[:, 3]), 0.0, atol=1e-8)
    assert np.all(q >= offset_arm.lower - 1e-12) and np.all(q <= offset_arm.upper + 1e-12)
    # continuous: joint steps of the order of the true ones, the same branch as the truth
    assert np.abs(np.diff(q, axis=0)).max() < 2 * np.abs(np.diff(q_true, axis=0)).max()
    np.testing.assert_allclose(q, q_true, atol=1e-5)


def test_offset_arm_unreachable_frames_reported(offset_arm: Arm) -> None:
    p = np.array([[0.3, -0.1, -0.5, 0.0], [2.0, 0.0, 0.0, 0.0], [0.35, -0.1, -0.5, 0.0]])
    p[0] = offset_arm.augmented(offset_arm.rest_posture)
    with pytest.raises(UnreachableTargetError) as info:
        offset_arm.ik(p, continuous=False)
    assert list(info.value.frames) == [1]
    assert info.value.reasons[0].startswith("too far (shoulder-wrist distance 2.0000 m > reach")


def test_numeric_jacobian_matches_finite_differences(offset_arm: Arm) -> None:
    rng = np.random.default_rng(3)
    q = random_postures(offset_arm, rng, 5)
    J = augmented_jacobian(offset_arm, q)[..., :4]
    h = 1e-6
    for i in range(4):
        dq = np.zeros(7)
        dq[i] = h
        d = offset_arm.augmented(q + dq) - offset_arm.augmented(q - dq)
        d[:, 3] = wrapped(d[:, 3])
        np.testing.assert_allclose(J[:, :, i], d / (2 * h), atol=1e-6)
    ik = offset_arm._ik
    p_fast, J_fast = _evaluate(ik.held, ik.skew, q[:, :4], ik.bend_sign)  # type: ignore[union-attr]
    pose = _pose(ik.held, ik.skew, q[:, :4])  # type: ignore[union-attr]
    ref = ik.held.pose(q[:, :4], 4)  # type: ignore[union-attr]
    np.testing.assert_allclose(pose.rotations, ref.rotations, atol=1e-14)
    np.testing.assert_allclose(pose.translations, ref.translations, atol=1e-14)
    np.testing.assert_allclose(p_fast, offset_arm.augmented(q), atol=1e-12)
    np.testing.assert_allclose(J_fast, J, atol=1e-10)


def test_torque_cost_gradient_path_on_offset_arm(offset_arm: Arm) -> None:
    from pcaimit.robot.augmented_jacobian import inverse_augmented_jacobian

    t = np.linspace(0.0, 1.0, 201)[:, None]
    goal = np.array([-0.6, 1.0, 1.2, -1.3, *offset_arm.rest_posture[4:]])
    q = offset_arm.rest_posture + (3 * t**2 - 2 * t**3) * (goal - offset_arm.rest_posture)
    jinv = inverse_augmented_jacobian(offset_arm, q)
    J = augmented_jacobian(offset_arm, q)
    np.testing.assert_allclose(J @ jinv, np.broadcast_to(np.eye(4), (201, 4, 4)), atol=1e-8)
    assert np.isfinite(offset_arm.torque_cost_gradient(q, 0.02).value)


def write_robot(tmp_path: Path, urdf: Path, **fields: object) -> Path:
    raw = {"urdf": str(urdf), "joints": PANDA_JOINTS, **fields}
    path = tmp_path / "robot.json"
    path.write_text(json.dumps(raw))
    return path


def test_robot_json_with_offset_frames(tmp_path: Path) -> None:
    # a URDF without the retargeting frames: declare them as offsets
    text = BUNDLED_ARMS[1].path.read_text()
    cut = text.index('  <link name="shoulder"/>')
    urdf = tmp_path / "bare.urdf"
    urdf.write_text(text[:cut] + "</robot>\n")
    path = write_robot(
        tmp_path,
        urdf,
        shoulder={"offset_from": "panda_joint2", "xyz": [0, 0, 0]},
        elbow={"offset_from": "panda_link4"},
        wrist={"offset_from": "panda_joint6", "xyz": [0, 0, 0]},
        thumb={"offset_from": "panda_hand", "xyz": [0, 0.04, 0.07]},
        pinky={"offset_from": "panda_hand", "xyz": [0, -0.04, 0.07]},
        rest_posture=list(BUNDLED_ARMS[1].rest_posture),
    )
    arm = load_robot(path)
    ref = Arm.bundled("panda")
    q = random_postures(ref, np.random.default_rng(1), 10)
    for point in ref.point_names:
        np.testing.assert_allclose(arm.position(q, point), ref.position(q, point), atol=1e-12)
    assert arm.name == "bare"


def test_robot_json_bundled(tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    path.write_text('{"bundled": "panda"}')
    assert load_robot(path).digest() == Arm.bundled("panda").digest()


@pytest.mark.parametrize(
    ("fields", "field", "words"),
    [
        ({"elbow": {"offset_from": "nowhere"}}, "elbow.offset_from", "'nowhere' is neither"),
        ({"elbow": {"offset_from": "panda_link4", "xyz": [0, 1]}}, "elbow.xyz", "3 numbers"),
        ({"rest_posture": [0, 0]}, "rest_posture", "7 angles"),
        ({"colour": "red"}, "colour", "unknown field(s) ['colour']"),
    ],
)
def test_robot_json_errors_name_file_and_field(
    tmp_path: Path, fields: dict[str, object], field: str, words: str
) -> None:
    path = write_robot(tmp_path, BUNDLED_ARMS[1].path, **fields)
    with pytest.raises(RobotFormatError) as info:
        load_robot(path)
    assert info.value.field == field and info.value.path == path
    assert str(info.value).startswith(f"{path}: ") and words in str(info.value)


def test_closed_form_tries_the_other_elbow_solution() -> None:
    # Panda-like arm: the elbow angles of one shoulder-wrist distance are mid -+ e, with
    # mid = phi - pi the straightest elbow (-0.47 rad); the rest posture (-0.9) is on the
    # lower side. Postures on the upper side whose lower-side twin needs a shoulder angle
    # beyond its limit were refused as joint limits before the other solution was tried.
    arm = Arm.bundled("panda")
    mid = arm._ik.phi - np.pi  # type: ignore[union-attr]
    rng = np.random.default_rng(5)
    q = np.empty((2000, 7))
    q[:, :3] = rng.uniform(arm.lower[:3], arm.upper[:3], size=(2000, 3))
    q[:, 3] = rng.uniform(mid + 0.02, arm.upper[3], size=2000)
    q[:, 4:] = arm.rest_posture[4:]
    p = arm.augmented(q)
    assert arm.reachable(p, continuous=False).all()
    solved = arm.ik(p, continuous=False)
    other_side = solved[:, 3] > mid
    assert 0 < other_side.sum() < len(q)  # mostly the rest side, some need the other one
    back = arm.augmented(solved)
    np.testing.assert_allclose(back[:, :3], p[:, :3], atol=1e-8)
    np.testing.assert_allclose(wrapped(back[:, 3] - p[:, 3]), 0.0, atol=1e-8)
    # those need it: their rest-side elbow angle leaves no shoulder branch in the limits,
    # while it does for the targets solved on the rest side
    ik = arm._ik

    def any_shoulder_branch(rows: np.ndarray) -> np.ndarray:
        x, y, z, q_e = (np.ascontiguousarray(c) for c in p[rows].T)
        r = np.linalg.norm(p[rows, :3], axis=1)
        q3 = 2 * mid - solved[rows, 3] if rows is other_side else solved[rows, 3]
        branches = ik._shoulder_branches(  # type: ignore[union-attr]
            q3, x, y, z, q_e, r, np.array(arm.rest_posture), 1, int(rows.sum())
        )
        return branches[3].any(axis=-1)[0]

    assert not any_shoulder_branch(other_side).any()
    assert any_shoulder_branch(~other_side).all()
