"""The online hot path (issue 11): each shortcut gives the general path's numbers.

Online generation skips the array checks and copies of the general calls where its inputs
are already checked: the region by float comparisons (``Workspace.first_region``), the
``q_E`` rule with the cluster's sines and cosines taken once (``DistanceWeightedQE``) and
the compiled IK on the arrays it built (``Arm.compiled_trajectory_ik``). Each is compared
here with the general call it replaces, exactly (``==``, not a tolerance). With the ridge
prior, the rule, the target's check, Eq. 2.10-2.12 and the IK run in one compiled call
(:mod:`pcaimit.database.online_kernel`), compared with the general calls to rounding (it
sums in index order, where numpy's ``@`` leaves the order to BLAS).
"""

from __future__ import annotations

import numpy as np
import pytest
import test_database
from test_evolution import DT

from pcaimit import (
    InvalidValueError,
    ShapeError,
    TargetOutsideWorkspaceError,
    UnreachableTargetError,
)
from pcaimit.database import Cluster, MotionDatabase, OnlineSettings, snap_q_E
from pcaimit.robot import Arm
from pcaimit.workspace import Workspace
from pcaimit.workspace.condition_sets import (
    Q_E_GRID,
    DistanceWeightedQE,
    distance_weighted_q_E,
)
from pcaimit.workspace.regions import MEMBERSHIP_TOLERANCE

WORKSPACES = (
    Workspace("table-like", (0.2, -0.35, -0.25), (0.5, 0.05, -0.25)),
    Workspace("box", (0.1, -0.3, -0.3), (0.3, 0.1, 0.2)),
    Workspace("coarse", (-0.4, -0.4, -0.2), (0.4, 0.0, 0.2), region_size=0.2),
    Workspace("one", (0.0, 0.0, 0.0), (0.1, 0.1, 0.1)),
)


@pytest.fixture(scope="module")
def arm():
    return Arm.default()


#: the two-region database of tests/test_database.py (a fixture, by its name)
database = test_database.database


@pytest.mark.parametrize("ws", WORKSPACES, ids=lambda w: w.name)
def test_first_region_is_the_lowest_region_containing_the_point(ws, rng):
    lo, hi = np.array(ws.lower), np.array(ws.upper)
    points = list(lo + (hi - lo) * rng.uniform(-0.2, 1.2, (400, 3)))
    # on the region faces, edges and corners, and just inside and outside the tolerance
    grid = [np.arange(a - ws.region_size, b + 1.5 * ws.region_size, ws.region_size) for a, b in
            zip(lo, hi, strict=True)]  # fmt: skip
    for _ in range(1200):
        p = np.array([rng.choice(axis) for axis in grid])
        points.append(p + rng.choice([0.0, 5e-10, -5e-10, 2e-9, -2e-9], 3))
    # exactly on the bounds the tolerance gives (a point there is inside)
    bounds = ws.membership_bounds
    for _ in range(600):
        r, side = rng.integers(len(bounds)), rng.integers(2, size=3)
        edge = bounds[r, side, [0, 1, 2]] + np.where(side, 1, -1) * MEMBERSHIP_TOLERANCE
        points.append(np.where(rng.random(3) < 0.5, edge, bounds[r].mean(axis=0)))
    inside = 0
    for p in points:
        found = ws.regions_containing(p)
        assert ws.first_region(*p.tolist()) == (found[0] if found else -1), p
        inside += bool(found)
    assert 0 < inside < len(points)  # both cases were tried


def test_first_region_takes_the_lowest_index_on_a_shared_face():
    ws = WORKSPACES[0]
    face = [0.3, -0.25, -0.25]  # the corner of four regions
    assert len(ws.regions_containing(face)) == 4
    assert ws.first_region(*face) == min(ws.regions_containing(face))
    assert ws.region_of(face).region == min(ws.regions_containing(face))


def _reference_q_E(targets, xyz):
    """docs/method.md: the 1/d-weighted circular mean of the final q_E, written out."""
    d = np.linalg.norm(targets[:, :3] - xyz, axis=1)
    if np.any(d < 1e-9):
        return float(targets[int(np.argmin(d)), 3])
    w = 1.0 / d
    return float(np.arctan2(w @ np.sin(targets[:, 3]), w @ np.cos(targets[:, 3])))


def test_the_cached_q_E_rule_is_the_formula_bit_for_bit(rng):
    for k in range(300):
        n = int(rng.integers(1, 40))
        targets = np.column_stack([rng.uniform(0.1, 0.5, (n, 3)), rng.uniform(-3, 3, n)])
        rule = DistanceWeightedQE(targets)
        for xyz in (rng.uniform(0.1, 0.5, 3), targets[k % n, :3].copy()):
            assert rule(xyz) == _reference_q_E(targets, xyz)
            assert distance_weighted_q_E(targets, xyz) == rule(xyz)
    # a primitive ending at the target decides alone; the others would pull it away
    targets = np.array([[0.3, 0.0, 0.0, 1.0], [0.4, 0.0, 0.0, -1.0]])
    assert DistanceWeightedQE(targets)(np.array([0.3, 0.0, 0.0])) == 1.0
    assert DistanceWeightedQE(targets)(np.array([0.3001, 0.0, 0.0])) < 1.0


def _trajectories(arm, rng, n):
    """Augmented trajectories of smooth joint motions from the rest posture, ``(201, 4)``."""
    s = np.linspace(0, 1, 201)[:, None]
    for _ in range(n):
        goal = arm.rest_posture + np.r_[rng.uniform(-0.6, 0.6, 4), 0, 0, 0]
        goal = np.clip(goal, arm.lower + 0.05, arm.upper - 0.05)
        yield arm.augmented(arm.rest_posture + (goal - arm.rest_posture) * s)


def test_compiled_trajectory_ik_is_ik_bit_for_bit(arm, rng, monkeypatch):
    pytest.importorskip("numba")
    monkeypatch.delenv("PCAIMIT_KERNELS", raising=False)
    solve = arm.compiled_trajectory_ik()
    assert solve is not None
    for p in _trajectories(arm, rng, 20):
        q, reachable = solve(np.array(p))
        assert reachable.shape == (201,) and reachable.all()
        assert np.array_equal(q, arm.ik(p, arm.rest_posture))
        one = np.array(p[-1:])
        assert solve(one)[1].all() and np.array_equal(
            solve(one)[0], arm.ik(p[-1], arm.rest_posture)[None]
        )
    far = np.array(p)
    far[100:110, :3] *= 3.0  # beyond the reach
    assert not solve(far)[1].all()
    assert not arm.reachable(far).all()
    assert np.array_equal(solve(far)[1], arm.reachable(far))  # the same frames
    monkeypatch.setenv("PCAIMIT_KERNELS", "numpy")
    assert arm.compiled_trajectory_ik() is None  # the caller falls back to Arm.ik


def test_the_compiled_trajectory_ik_checks_what_it_is_given(arm, monkeypatch):
    pytest.importorskip("numba")
    monkeypatch.delenv("PCAIMIT_KERNELS", raising=False)
    solve = arm.compiled_trajectory_ik()
    p = np.tile(arm.augmented(arm.rest_posture), (5, 1))
    bad = p.copy()
    bad[2, 1] = np.nan
    with pytest.raises(
        InvalidValueError, match=r"p: 1 non-finite value\(s\), first at index \(2, 1\)"
    ):
        solve(bad)
    with pytest.raises(ShapeError, match=r"p: expected a float64 array \(n_steps, 4\)"):
        solve(p[:, :3].copy())
    with pytest.raises(ShapeError, match="float64"):
        solve(p.astype(np.float32))
    frozen, strided = p.copy(), np.asfortranarray(p)
    frozen.setflags(write=False)
    for q, ok in (solve(frozen), solve(strided)):  # copied, not refused
        assert ok.all() and np.array_equal(q, arm.ik(p, arm.rest_posture))


def _general(db, xyz, start=None, q_E=None, nearest=False):
    """Online generation composed of the public general calls (no hot path)."""
    xyz = np.asarray(xyz, dtype=float)
    cluster, outside = db.cluster_for(xyz, nearest=nearest)
    if q_E is None:
        q_E = snap_q_E(db.arm, xyz, distance_weighted_q_E(cluster.targets, xyz))
    basis = cluster.basis
    p = basis.generate(
        db.start if start is None else start,
        np.append(xyz, q_E),
        lam=db.online.lam,
        correction="linear",
        n_components=min(db.online.n_components, basis.n_components),
    )
    return cluster.region, outside, p, db.arm.ik(p, db.arm.rest_posture)


class _KernelSpy:
    """Wraps :func:`pcaimit.database.online_kernel.ridge_motion` and records its ``done``."""

    def __init__(self) -> None:
        from pcaimit.database.online_kernel import ridge_motion

        self.kernel = ridge_motion
        self.done: list[bool] = []

    def __call__(self, *args):
        out = self.kernel(*args)
        self.done.append(bool(out[1]))
        return out


@pytest.fixture
def spy(monkeypatch):
    pytest.importorskip("numba")
    monkeypatch.delenv("PCAIMIT_KERNELS", raising=False)
    from pcaimit.database import motion_database

    watch = _KernelSpy()
    monkeypatch.setattr(motion_database, "_online_kernel", lambda: watch)
    return watch


def _same_motion(m, region, outside, p, q, *, with_cost=False, arm=None):
    """The compiled motion against the general calls: equal to rounding (the kernel sums in
    index order where numpy's ``@`` leaves the order to BLAS)."""
    assert (m.region, m.outside_workspace, m.feasible) == (region, outside, True)
    np.testing.assert_allclose(m.p, p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(m.q, q, rtol=0, atol=1e-9)
    assert np.array_equal(m.t, np.arange(p.shape[0]) * DT)
    if with_cost:
        assert m.torque_cost == pytest.approx(arm.torque_cost(q, DT), rel=1e-9)


def test_online_motions_are_the_general_path(database, arm, rng, spy, monkeypatch):
    lo, hi = np.array(database.workspace.lower), np.array(database.workspace.upper)
    checked = 0
    for k in range(150):
        xyz = lo + (hi - lo) * rng.uniform(-0.3, 1.3, 3)
        kwargs = {}
        if k % 3 == 0:
            kwargs["start"] = database.start + rng.normal(0, 0.005, 4)
        if k % 4 == 0:
            kwargs["q_E"] = float(rng.uniform(-0.5, 0.5))
        nearest = k % 2 == 0
        try:
            region, outside, p, q = _general(database, xyz, nearest=nearest, **kwargs)
        except TargetOutsideWorkspaceError:
            with pytest.raises(TargetOutsideWorkspaceError):
                database.generate(xyz, nearest=nearest, **kwargs)
            continue
        except UnreachableTargetError:  # Motion reports such frames (tests/test_database.py)
            continue
        m = database.generate(xyz, nearest=nearest, with_cost=k % 5 == 0, **kwargs)
        _same_motion(m, region, outside, p, q, with_cost=k % 5 == 0, arm=arm)
        checked += 1
    assert checked > 50
    assert len(spy.done) >= checked  # every motion went through the compiled kernel
    # and the same motions with the compiled path switched off
    monkeypatch.setenv("PCAIMIT_KERNELS", "numpy")
    calls = len(spy.done)
    m = database.generate([0.3, -0.15, -0.25])
    assert len(spy.done) == calls
    np.testing.assert_allclose(m.q, _general(database, [0.3, -0.15, -0.25])[3], atol=1e-10)


def test_an_unreachable_rule_angle_is_snapped_as_snap_q_E_does(database, arm, spy):
    """The kernel reports the rule's angle unreachable; the motion then takes the grid value
    snap_q_E takes, as the general path does."""
    cluster = database.clusters[0]
    lo, hi = database.workspace.membership_bounds[cluster.region]
    xyz = (lo + hi) / 2
    grid = np.asarray(Q_E_GRID)
    ok = arm.reachable(np.column_stack([np.tile(xyz, (grid.size, 1)), grid]), continuous=False)
    assert ok.any() and not ok.all()
    bad = float(grid[np.flatnonzero(~ok)[0]])
    targets = cluster.targets.copy()
    targets[:, 3] = bad  # every primitive ends with it: the rule gives it back
    db = MotionDatabase(
        [Cluster(cluster.region, cluster.basis, targets)],
        database.workspace,
        database.start,
        DT,
        arm,
    )
    assert not arm.reachable(np.append(xyz, distance_weighted_q_E(targets, xyz)))
    region, outside, p, q = _general(db, xyz)
    m = db.generate(xyz, with_cost=False)
    assert spy.done == [False, True]  # rule's angle refused, then the snapped one
    _same_motion(m, region, outside, p, q)
    assert m.p[-1, 3] != pytest.approx(bad)


def test_the_hot_path_stays_off_for_the_gaussian_prior(arm, spy):
    demos = test_database.robot_demos(arm, np.random.default_rng(11), n=12)
    ws = Workspace("two", (0.2, -0.2, -0.25), (0.4, -0.1, -0.25))
    db = MotionDatabase.from_primitives(
        np.stack([d.p for d in demos]),
        ws,
        start=arm.augmented(arm.rest_posture),
        dt=DT,
        arm=arm,
        online=OnlineSettings(prior="gaussian"),
    )
    m = db.generate([0.3, -0.15, -0.25], with_cost=False)
    assert m.feasible and spy.done == []


def test_bad_targets_still_name_what_is_wrong(database):
    with pytest.raises(InvalidValueError, match="target_xyz"):
        database.generate([0.3, np.nan, -0.25])
    with pytest.raises(InvalidValueError, match="start"):
        database.generate([0.3, -0.15, -0.25], start=[0.0, np.inf, 0.0, 0.0])
    with pytest.raises(TargetOutsideWorkspaceError, match="outside workspace 'two'"):
        database.generate([0.3, -0.15, 0.5])
