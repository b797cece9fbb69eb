"""Workspace regions, closed-box lookup and condition sets (Sections 3.2-3.3)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pcaimit import (
    InvalidValueError,
    NameNotFoundError,
    TargetOutsideWorkspaceError,
    WorkspaceFormatError,
)
from pcaimit.workspace import Workspace, case_names, find_condition_sets, load_workspace


class SphereArm:
    """Reaches every q_E between 0.2 m and 0.5 m from the shoulder, and q_E >= 0 only."""

    reach = (0.2, 0.5)

    def reachable(self, p, q_ref=None, *, continuous=True):
        p = np.asarray(p)
        d = np.linalg.norm(p[..., :3], axis=-1)
        return (d >= 0.2) & (d <= 0.5) & (p[..., 3] >= 0)


def test_region_grid_of_a_box_and_of_a_plane():
    box = Workspace("box", (0.0, 0.0, 0.0), (0.2, 0.3, 0.1))
    assert box.shape == (2, 3, 1) and box.n_regions == 6
    b = box.region_bounds
    np.testing.assert_allclose(b[0], [[0, 0, 0], [0.1, 0.1, 0.1]])
    np.testing.assert_allclose(b[-1], [[0.1, 0.2, 0], [0.2, 0.3, 0.1]])
    plane = load_workspace("table")
    assert plane.shape == (3, 4, 1) and plane.n_regions == 12
    assert np.all(plane.region_bounds[:, 0, 2] == plane.region_bounds[:, 1, 2])
    assert load_workspace("shelf").shape == (2, 9, 5)
    assert case_names() == ("shelf", "table", "table_panda")


def test_shared_faces_belong_to_every_region_around_them():
    ws = Workspace("box", (0.0, 0.0, 0.0), (0.2, 0.2, 0.2))
    assert ws.regions_containing([0.05, 0.05, 0.05]) == (0,)
    assert len(ws.regions_containing([0.1, 0.05, 0.05])) == 2  # a face
    assert len(ws.regions_containing([0.1, 0.1, 0.05])) == 4  # an edge
    assert ws.regions_containing([0.1, 0.1, 0.1]) == tuple(range(8))  # the centre corner
    assert ws.regions_containing([0.2, 0.2, 0.2]) == (7,)  # closed: the far corner is inside
    assert ws.regions_containing([0.2001, 0.1, 0.1]) == ()


def test_flat_axis_regions_are_slabs_for_membership():
    ws = load_workspace("table")
    z = ws.lower[2]
    assert ws.regions_containing([0.25, -0.3, z + 0.004]) == (0,)
    assert ws.regions_containing([0.25, -0.3, z + 0.06]) == ()


def test_target_outside_the_workspace():
    ws = Workspace("box", (0.0, 0.0, 0.0), (0.2, 0.2, 0.2))
    with pytest.raises(
        TargetOutsideWorkspaceError,
        match=r"target \(0.3000, 0.0500, 0.0500\) m is outside workspace 'box'.*0.1000 m from the nearest region",
    ):
        ws.region_of([0.3, 0.05, 0.05])
    region, outside = ws.region_of([0.3, 0.05, 0.05], nearest=True)
    assert outside and region == ws.regions_containing([0.2, 0.05, 0.05])[0]
    inside = ws.region_of([0.05, 0.05, 0.05])
    assert inside == (0, False) and inside.region == 0 and inside.outside is False


def test_condition_points_are_the_unique_corners_and_centres():
    ws = Workspace("box", (0.0, 0.0, 0.0), (0.2, 0.3, 0.1))
    points = ws.condition_points()
    xyz, is_centre = points
    assert points.xyz is xyz and points.is_centre is is_centre
    assert len(xyz) == 3 * 4 * 2 + 6 and is_centre.sum() == 6
    assert len(np.unique(np.round(xyz, 9), axis=0)) == len(xyz)
    plane = load_workspace("table")
    xyz, is_centre = plane.condition_points()
    assert len(xyz) == 4 * 5 + 12


def test_condition_sets_drop_unreachable_points_with_reasons():
    ws = Workspace("box", (0.0, 0.0, 0.0), (0.4, 0.4, 0.0))
    cs = find_condition_sets(ws, SphereArm())
    d = np.linalg.norm(cs.xyz, axis=1)
    np.testing.assert_array_equal(cs.reachable, (d >= 0.2) & (d <= 0.5))
    i_far = int(np.argmax(d))
    assert cs.reasons[i_far] == f"too far: {d[i_far]:.3f} m from the shoulder, reach 0.500 m"
    i_close = int(np.argmin(d))
    assert cs.reasons[i_close].startswith("too close: 0.000 m")
    ok = int(np.flatnonzero(cs.reachable)[0])
    assert cs.reasons[ok] == ""
    # only q_E >= 0 is feasible for this arm: the nearest feasible to -1 rad is 0
    assert cs.nearest_feasible_q_E(ok, -1.0) == pytest.approx(0.0)
    assert cs.nearest_feasible_q_E(ok, 2.0) == pytest.approx(np.deg2rad(115.0))
    assert cs.nearest_feasible_q_E(i_far, 0.0) is None


def test_condition_sets_of_the_case_studies_with_the_default_arm():
    from pcaimit.robot import Arm

    arm = Arm.default()
    for case, expected in (("table", (32, 19)), ("shelf", (270, 114))):
        cs = find_condition_sets(load_workspace(case), arm)
        assert (len(cs.xyz), cs.n_reachable) == expected
        # every kept point really has a q_E that the inverse kinematics reaches
        for i in np.flatnonzero(cs.reachable)[:20]:
            q_E = cs.q_E_grid[np.flatnonzero(cs.feasible[i])[0]]
            q = arm.ik(np.append(cs.xyz[i], q_E))
            np.testing.assert_allclose(arm.augmented(q)[:3], cs.xyz[i], atol=1e-9)


def test_bad_workspaces_and_files(tmp_path):
    with pytest.raises(InvalidValueError, match="not whole multiples of the region size 0.1 m"):
        Workspace("w", (0, 0, 0), (0.25, 0.1, 0.1))
    with pytest.raises(InvalidValueError, match="is below lower"):
        Workspace("w", (0, 0, 0), (-0.1, 0.1, 0.1))
    with pytest.raises(NameNotFoundError) as info:
        load_workspace("desk")
    assert str(info.value) == "workspace case 'desk' not found; valid: shelf, table, table_panda"
    assert info.value.valid == ("shelf", "table", "table_panda")
    bad = tmp_path / "w.json"
    bad.write_text(json.dumps({"name": "w", "lower": [0, 0, 0]}))
    with pytest.raises(WorkspaceFormatError) as info:
        load_workspace(bad)
    assert str(info.value) == f"{bad}: missing field 'upper'"
    assert (info.value.path, info.value.field) == (bad, "upper")
    assert isinstance(info.value, ValueError)
    bad.write_text("{not json")
    with pytest.raises(WorkspaceFormatError, match="w.json: cannot read the workspace file"):
        load_workspace(bad)
