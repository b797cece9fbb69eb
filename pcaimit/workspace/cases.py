"""Workspaces of the two case studies (Chapter 4), stored as data in ``data/workspaces/``.

Each case is a JSON file: ``name``, ``lower``/``upper`` corners [m] in the arm base frame,
``region_size`` [m], ``furniture`` (named boxes for plots), and a ``description`` of where
the numbers come from. :func:`load_workspace` accepts a case name or a path.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pcaimit.bundled_data import bundled_path
from pcaimit.errors import NameNotFoundError, WorkspaceFormatError
from pcaimit.workspace.regions import Box, Workspace

__all__ = ["CASES_DIR", "case_for_arm", "case_names", "load_workspace"]

CASES_DIR = bundled_path("workspaces")


def case_names() -> tuple[str, ...]:
    """Names of the bundled cases, sorted (``("shelf", "table", "table_panda")``; the last
    is the table case placed for ``Arm.bundled("panda")``)."""
    return tuple(sorted(p.stem for p in CASES_DIR.glob("*.json")))


def case_for_arm(case: str, arm_name: str) -> str:
    """The bundled case placed for an arm: ``"<case>_<arm>"`` (``"table_panda"``) when it
    exists, else ``case`` (a workspace file, or a case in reach of the default arm).

    Args:
        case: a bundled case name or a workspace JSON file.
        arm_name: the bundled arm's registry name (``"hrp2"``, ``"panda"``).
    """
    placed = f"{case}_{arm_name}"
    return placed if placed in case_names() else case


def load_workspace(case: str | Path) -> Workspace:
    """Load a workspace from a bundled case name (``"table"``, ``"shelf"``) or a JSON path.

    Raises:
        NameNotFoundError: unknown case name (lists the bundled ones).
        WorkspaceFormatError: unreadable or malformed file (names the file and the field).
    """
    path = Path(case)
    if path.suffix != ".json":
        path = CASES_DIR / f"{case}.json"
        if not path.is_file():
            raise NameNotFoundError("workspace case", str(case), case_names())
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise WorkspaceFormatError(path, None, f"cannot read the workspace file ({exc})") from None
    if not isinstance(raw, dict):
        raise WorkspaceFormatError(
            path, None, f"expected a JSON object with name, lower, upper, got {type(raw).__name__}"
        )
    furniture_raw = raw.get("furniture", ())
    if not isinstance(furniture_raw, list | tuple) or not all(
        isinstance(b, dict) for b in furniture_raw
    ):
        raise WorkspaceFormatError(path, "furniture", "furniture must be a list of objects")
    for key in ("name", "lower", "upper"):
        if key not in raw:
            raise WorkspaceFormatError(path, key, f"missing field {key!r}")
    if not isinstance(raw["name"], str) or not raw["name"]:
        raise WorkspaceFormatError(path, "name", f"name: expected a string, got {raw['name']!r}")
    size = raw.get("region_size", 0.1)
    if isinstance(size, bool) or not isinstance(size, int | float):
        raise WorkspaceFormatError(
            path, "region_size", f"region_size: expected a length in [m], got {size!r}"
        )
    boxes = []
    for i, b in enumerate(furniture_raw):
        where = f"furniture[{i}]"
        if "name" not in b:
            raise WorkspaceFormatError(path, f"{where}.name", f"{where}: missing field 'name'")
        boxes.append(
            Box(
                name=str(b["name"]),
                lower=_corner(path, b, "lower", where),
                upper=_corner(path, b, "upper", where),
            )
        )
    lower, upper = _corner(path, raw, "lower"), _corner(path, raw, "upper")
    try:
        return Workspace(
            name=raw["name"],
            lower=lower,
            upper=upper,
            region_size=float(size),
            furniture=tuple(boxes),
        )
    except (TypeError, ValueError) as exc:
        raise WorkspaceFormatError(path, None, str(exc)) from None


def _corner(
    path: Path, raw: dict[str, Any], key: str, where: str = ""
) -> tuple[float, float, float]:
    """``raw[key]`` as three coordinates in [m]."""
    field = f"{where}.{key}" if where else key
    value = raw.get(key)
    if value is None:
        raise WorkspaceFormatError(path, field, f"missing field {field!r}")
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        raise WorkspaceFormatError(
            path, field, f"{field}: expected [x, y, z] in [m], got {value!r}"
        )
    return (float(value[0]), float(value[1]), float(value[2]))
