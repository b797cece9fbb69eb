"""Workspace files that are not what they claim: clear WorkspaceFormatErrors naming the file
and field; a region size that would exhaust memory is refused before anything is built."""

from __future__ import annotations

import json

import pytest

from pcaimit.errors import InvalidValueError, WorkspaceFormatError
from pcaimit.workspace import load_workspace
from pcaimit.workspace.regions import MAX_REGIONS, Workspace

GOOD = {"name": "room", "lower": [0.2, -0.2, -0.3], "upper": [0.4, 0.2, -0.3]}


def _write(tmp_path, raw) -> str:
    path = tmp_path / "room.json"
    path.write_text(json.dumps(raw))
    return str(path)


@pytest.mark.parametrize("raw", [[1, 2, 3], None, "table", 5])
def test_a_workspace_file_that_is_not_an_object(tmp_path, raw):
    with pytest.raises(WorkspaceFormatError, match=r"room\.json: expected a JSON object") as err:
        load_workspace(_write(tmp_path, raw))
    assert err.value.path.name == "room.json"


@pytest.mark.parametrize("furniture", [5, "table", [1, 2], {"name": "x"}])
def test_furniture_that_is_not_a_list_of_objects(tmp_path, furniture):
    with pytest.raises(WorkspaceFormatError, match="furniture must be a list of objects") as err:
        load_workspace(_write(tmp_path, GOOD | {"furniture": furniture}))
    assert err.value.field == "furniture"


def test_a_good_file_loads(tmp_path):
    ws = load_workspace(_write(tmp_path, GOOD | {"furniture": []}))
    assert ws.n_regions == 8


@pytest.mark.parametrize("size", [1e-7, 1e-4])
def test_a_tiny_region_size_is_refused_before_the_grid_is_built(size):
    with pytest.raises(InvalidValueError, match=f"more than {MAX_REGIONS}; use larger regions"):
        Workspace("room", (0.0, 0.0, 0.0), (0.2, 0.9, 0.5), region_size=size)


def test_the_cap_is_not_hit_by_a_fine_but_sane_grid():
    ws = Workspace("room", (0.0, 0.0, 0.0), (0.2, 0.9, 0.5), region_size=0.01)
    assert ws.n_regions == 20 * 90 * 50 <= MAX_REGIONS
