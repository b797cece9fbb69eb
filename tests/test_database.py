"""The clustered database: round trip, every corruption case, online generation (Chapter 4)."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from test_evolution import DT, robot_demos

from pcaimit import DatabaseFormatError, TargetOutsideWorkspaceError
from pcaimit.database import MotionDatabase, build_clusters, storage
from pcaimit.robot import Arm
from pcaimit.workspace import Workspace


@pytest.fixture(scope="module")
def arm():
    return Arm.default()


@pytest.fixture(scope="module")
def database(arm):
    demos = robot_demos(arm, np.random.default_rng(11), n=12)
    P = np.stack([d.p for d in demos])
    ws = Workspace("two", (0.2, -0.2, -0.25), (0.4, -0.1, -0.25))
    return MotionDatabase.from_primitives(
        P, ws, start=arm.augmented(arm.rest_posture), dt=DT, arm=arm, metadata={"case": "test"}
    )


@pytest.fixture
def saved(database, tmp_path):
    path = tmp_path / "database.npz"
    database.save(path)
    return path


def test_clusters_hold_the_primitives_of_their_closed_region(database):
    ws = database.workspace
    assert [c.region for c in database.clusters] == sorted(c.region for c in database.clusters)
    for c in database.clusters:
        lo, hi = ws.membership_bounds[c.region]
        assert np.all((c.targets[:, :3] >= lo - 1e-9) & (c.targets[:, :3] <= hi + 1e-9))
        assert c.basis.n_components == min(5, len(c.targets))


def test_a_target_on_a_shared_face_joins_both_clusters():
    ws = Workspace("two", (0.0, 0.0, 0.0), (0.2, 0.1, 0.0))
    s = np.linspace(0, 1, 20)[:, None]
    goals = [[0.05, 0.05, 0], [0.07, 0.02, 0], [0.1, 0.05, 0], [0.15, 0.05, 0], [0.12, 0.08, 0]]
    bump = np.sin(np.pi * s)
    P = np.stack(
        [
            np.concatenate([np.asarray(g) * s + 0.01 * (i + 1) * bump, 0.1 * s * (i + 1)], axis=1)
            for i, g in enumerate(goals)
        ]
    )
    clusters = build_clusters(P, ws, 0.1)
    assert [len(c.targets) for c in clusters] == [3, 3]  # the face point is in both


def test_round_trip_is_exact(database, saved, arm):
    loaded = MotionDatabase.load(saved, arm)
    assert len(loaded.clusters) == len(database.clusters)
    for a, b in zip(database.clusters, loaded.clusters, strict=True):
        assert a.region == b.region
        np.testing.assert_array_equal(a.basis.mean, b.basis.mean)
        np.testing.assert_array_equal(a.basis.components, b.basis.components)
        np.testing.assert_array_equal(a.targets, b.targets)
    target = [0.3, -0.15, -0.25]
    np.testing.assert_array_equal(database.generate(target).q, loaded.generate(target).q)
    manifest = json.loads(saved.with_suffix(".json").read_text())
    assert manifest["schema_version"] == storage.SCHEMA_VERSION
    assert manifest["metadata"] == {"case": "test"}
    assert manifest["robot"]["joints"] == list(arm.joint_names)
    assert not list(saved.parent.glob("*.tmp"))


def test_truncated_file(saved):
    data = saved.read_bytes()
    saved.write_bytes(data[: len(data) // 2])
    with pytest.raises(
        DatabaseFormatError,
        match=r"database.npz: not a readable .npz database \(truncated or corrupted",
    ):
        MotionDatabase.load(saved)


def test_random_bytes_and_missing_file(tmp_path):
    bad = tmp_path / "database.npz"
    bad.write_bytes(np.random.default_rng(0).bytes(1000))
    with pytest.raises(DatabaseFormatError, match="not a readable .npz database"):
        MotionDatabase.load(bad)
    with pytest.raises(DatabaseFormatError, match="nothere.npz: no such database file"):
        MotionDatabase.load(tmp_path / "nothere.npz")


def _rewrite(path, change_arrays=None, change_manifest=None, sign=True):
    """Rewrite a database with changed arrays or manifest; ``sign`` re-computes the
    manifest's checksum (a deliberate forger), so that the checks behind it are reached."""
    with np.load(path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    manifest = json.loads(arrays["__manifest__"].tobytes().decode())
    if change_arrays:
        change_arrays(arrays)
    if change_manifest:
        change_manifest(manifest)
    if sign and isinstance(manifest, dict):
        manifest = storage.sign_manifest(manifest)
    arrays["__manifest__"] = np.frombuffer(json.dumps(manifest).encode(), dtype=np.uint8)
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


def test_tampered_array_fails_its_checksum(saved):
    def tamper(arrays):
        key = next(k for k in arrays if k.endswith("/mean"))
        arrays[key] = arrays[key] + 1e-12

    _rewrite(saved, change_arrays=tamper)
    with pytest.raises(DatabaseFormatError) as info:
        MotionDatabase.load(saved)
    key = info.value.field
    assert key is not None and key.endswith("/mean") and info.value.path == saved
    assert str(info.value) == f"{saved}: array {key!r} fails its checksum (tampered?)"


def test_newer_schema_is_refused(saved):
    _rewrite(saved, change_manifest=lambda m: m.update(schema_version=storage.SCHEMA_VERSION + 1))
    v = storage.SCHEMA_VERSION
    with pytest.raises(
        DatabaseFormatError,
        match=rf"schema version {v + 1} is newer than this pcaimit reads \({v}\)",
    ):
        MotionDatabase.load(saved)


def test_missing_and_extra_arrays(saved):
    stored = storage.read_npz(saved)
    assert "start" in stored.arrays
    assert stored.manifest["schema_version"] == storage.SCHEMA_VERSION
    _rewrite(saved, change_arrays=lambda a: a.pop("start"))
    with pytest.raises(DatabaseFormatError, match=r"missing: \['start'\]") as info:
        MotionDatabase.load(saved)
    assert info.value.field == "start"


def test_missing_manifest_and_wrong_robot(saved, tmp_path, arm):
    with np.load(saved, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "__manifest__"}
    bare = tmp_path / "bare.npz"
    np.savez(bare, **arrays)
    with pytest.raises(DatabaseFormatError, match="no manifest"):
        MotionDatabase.load(bare)
    _rewrite(saved, change_manifest=lambda m: m["robot"].update(joints=["a"] * 7))
    # the checksums still hold, the robot does not
    with pytest.raises(DatabaseFormatError, match=r"written for joints \['a'") as info:
        MotionDatabase.load(saved, arm)
    assert info.value.field == "robot.joints"


def test_a_failed_write_leaves_the_old_file_intact(database, saved, monkeypatch):
    before = saved.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(storage.np, "savez", boom)
    with pytest.raises(OSError, match="disk full"):
        database.save(saved)
    assert saved.read_bytes() == before
    assert not list(saved.parent.glob(".*.tmp"))
    assert zipfile.is_zipfile(saved)


def test_online_generation_hits_the_target_and_respects_the_limits(database, arm):
    rng = np.random.default_rng(5)
    for _ in range(20):
        target = np.array([rng.uniform(0.22, 0.38), rng.uniform(-0.19, -0.11), -0.25])
        m = database.generate(target)
        assert m.feasible and not m.outside_workspace and m.unreachable_frames == ()
        np.testing.assert_allclose(m.p[-1, :3], target, atol=1e-12)
        np.testing.assert_allclose(arm.augmented(m.q)[-1, :3], target, atol=1e-9)
        np.testing.assert_allclose(m.p[0], database.start, atol=1e-12)
        assert np.all(m.q >= arm.lower - 1e-12) and np.all(m.q <= arm.upper + 1e-12)
        assert np.isfinite(m.torque_cost) and m.torque_cost > 0
        assert m.region in database.workspace.regions_containing(target)


def test_outside_the_workspace(database):
    with pytest.raises(
        TargetOutsideWorkspaceError,
        match=r"target \(0.5000, -0.1500, -0.2500\) m is outside workspace 'two'",
    ):
        database.generate([0.5, -0.15, -0.25])
    m = database.generate([0.19, -0.15, -0.25], nearest=True)
    assert m.outside_workspace and m.feasible
    lookup = database.cluster_for([0.19, -0.15, -0.25], nearest=True)
    assert lookup.outside and lookup.cluster.region == m.region
    inside = database.cluster_for([0.3, -0.15, -0.25])
    assert not inside.outside and inside == (inside.cluster, False)


def test_unreachable_frames_are_reported_not_hidden(database):
    # an elbow elevation the joint limits cannot give at this target
    m = database.generate([0.3, -0.15, -0.25], q_E=2.5)
    assert not m.feasible and m.unreachable_frames
    assert np.all(np.isnan(m.q[list(m.unreachable_frames)]))
    assert np.isnan(m.torque_cost)


def test_unreachable_frames_come_from_the_error_not_a_new_solve(database, arm, monkeypatch):
    target, q_E = [0.3, -0.15, -0.25], 2.5
    rest = arm.rest_posture
    reference = database.generate(target, q_E=q_E)
    # what the frames must be: the frames of the one continuous IK solve that fail
    expected = np.flatnonzero(~arm.reachable(reference.p, rest))
    assert expected.size and reference.unreachable_frames == tuple(expected.tolist())
    good = np.setdiff1d(np.arange(reference.p.shape[0]), expected)
    np.testing.assert_array_equal(
        reference.q[good], arm.ik(reference.p[good], rest, continuous=False)
    )

    def no_second_solve(*args, **kwargs):
        raise AssertionError("MotionDatabase re-solved the IK to find the failing frames")

    monkeypatch.setattr(type(arm), "reachable", no_second_solve)
    m = database.generate(target, q_E=q_E)
    assert m.unreachable_frames == reference.unreachable_frames
    np.testing.assert_array_equal(m.q, reference.q)


def test_replan_continues_to_the_new_target(database, arm):
    m = database.generate([0.3, -0.12, -0.25])
    m2 = database.replan(m, 1.2, [0.34, -0.18, -0.25])
    c = round(1.2 / DT)
    np.testing.assert_array_equal(m2.p[: c + 1], m.p[: c + 1])
    np.testing.assert_allclose(m2.p[-1, :3], [0.34, -0.18, -0.25], atol=1e-12)
    assert m2.feasible


# ---------------------------------------------------------------- online settings
def test_online_settings_are_recorded_and_used(database, saved, arm):
    from pcaimit.database import OnlineSettings

    manifest = json.loads(saved.with_suffix(".json").read_text())
    assert manifest["online"]["n_components"] == 3 and manifest["online"]["prior"] == "ridge"
    target = np.array([0.3, -0.15, -0.25])
    cluster, _ = database.cluster_for(target)
    assert cluster.basis.n_components > 3  # stored 5 (or the members), 3 used online
    m = database.generate(target)
    goal = m.p[-1]
    three = cluster.basis.generate(database.start, goal, lam=1e-2, n_components=3)
    np.testing.assert_allclose(m.p, three, atol=1e-12)
    five = cluster.basis.generate(database.start, goal, lam=1e-2)
    assert np.abs(five - three).max() > 1e-4  # can fail: all components give another motion
    wide = MotionDatabase(
        database.clusters, database.workspace, database.start, DT, arm, online=OnlineSettings(5)
    )
    np.testing.assert_allclose(wide.generate(target).p, five, atol=1e-12)


def test_gaussian_database_round_trip(arm, tmp_path):
    from pcaimit.database import OnlineSettings

    demos = robot_demos(arm, np.random.default_rng(11), n=12)
    P = np.stack([d.p for d in demos])
    ws = Workspace("two", (0.2, -0.2, -0.25), (0.4, -0.1, -0.25))
    db = MotionDatabase.from_primitives(
        P,
        ws,
        start=arm.augmented(arm.rest_posture),
        dt=DT,
        arm=arm,
        online=OnlineSettings(prior="gaussian"),
    )
    assert all(c.basis.gaussian is not None for c in db.clusters)
    path = db.save(tmp_path / "g.npz")
    loaded = MotionDatabase.load(path, arm)
    assert loaded.online.prior == "gaussian"
    target = [0.3, -0.15, -0.25]
    a, b = db.generate(target), loaded.generate(target)
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_allclose(a.p[0], db.start, atol=1e-9)
    np.testing.assert_allclose(a.p[-1, :3], target, atol=1e-9)
    record = json.loads(path.with_suffix(".json").read_text())["clusters"][0]["gaussian"]
    assert record["criterion"] in ("loo-weighted", "fixed") and record["v_bar"] > 0
    hypers = [
        (c.basis.gaussian.hyper, d.basis.gaussian.hyper)
        for c, d in zip(db.clusters, loaded.clusters, strict=True)
    ]
    assert all(h == k for h, k in hypers)  # the conformal weights too
    hyper = db.clusters[0].basis.gaussian.hyper
    assert (record["scale_weight"], record["rotation_weight"]) == (
        hyper.scale_weight,
        hyper.rotation_weight,
    )


def test_online_q_E_rule_is_the_evolutions(rng, arm):
    from pcaimit.database import snap_q_E
    from pcaimit.workspace.condition_sets import distance_weighted_q_E

    targets = np.column_stack([rng.uniform(0.2, 0.4, (6, 3)), rng.uniform(-1, 1, 6)])
    xyz = np.array([0.3, -0.15, -0.25])
    w = 1.0 / np.linalg.norm(targets[:, :3] - xyz, axis=1)  # 1/d, not 1/d^2
    expected = np.arctan2(w @ np.sin(targets[:, 3]), w @ np.cos(targets[:, 3]))
    assert distance_weighted_q_E(targets, xyz) == pytest.approx(float(expected), abs=1e-12)
    w2 = w**2
    assert distance_weighted_q_E(targets, xyz) != pytest.approx(
        float(np.arctan2(w2 @ np.sin(targets[:, 3]), w2 @ np.cos(targets[:, 3]))), abs=1e-6
    )
    # snapping: an unreachable q_E moves to the nearest reachable grid value
    q_bad = next(q for q in np.linspace(-np.pi, np.pi, 73) if not arm.reachable(np.append(xyz, q)))
    q = snap_q_E(arm, xyz, float(q_bad))
    assert q != q_bad and bool(arm.reachable(np.append(xyz, q)))
    q_ok = next(q for q in np.linspace(-np.pi, np.pi, 73) if arm.reachable(np.append(xyz, q)))
    assert snap_q_E(arm, xyz, float(q_ok)) == q_ok
