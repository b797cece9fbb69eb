"""Workspaces of the two case studies (Chapter 4), stored as data in ``data/workspaces/``.

Each case is a JSON file: ``name``, ``lower``/``upper`` corners [m] in the arm base frame,
``region_size`` [m], ``furniture`` (named boxes for plots), and a ``description`` of where
the numbers come from. :func:`load_workspace` accepts a case name or a path.
"""

from __future__ import annotations

import json
from pathlib import Path

from pcaimit.bundled_data import bundled_path
from pcaimit.errors import NameNotFoundError, WorkspaceFormatError
from pcaimit.workspace.regions import Box, Workspace

__all__ = ["CASES_DIR", "case_names", "load_workspace"]

CASES_DIR = bundled_path("workspaces")


def case_names() -> tuple[str, ...]:
    """Names of the bundled cases, sorted (``("shelf", "table", "table_panda")``; the last
    is the table case placed for ``Arm.bundled("panda")``)."""
    return tuple(sorted(p.stem for p in CASES_DIR.glob("*.json")))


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
    try:
        furniture = tuple(
            Box(name=str(b["name"]), lower=tuple(b["lower"]), upper=tuple(b["upper"]))
            for b in furniture_raw
        )
        return Workspace(
            name=str(raw["name"]),
            lower=tuple(raw["lower"]),
            upper=tuple(raw["upper"]),
            region_size=float(raw.get("region_size", 0.1)),
            furniture=furniture,
        )
    except KeyError as exc:
        field = str(exc.args[0])
        raise WorkspaceFormatError(path, field, f"missing field {field!r}") from None
    except (TypeError, ValueError) as exc:
        raise WorkspaceFormatError(path, None, str(exc)) from None
