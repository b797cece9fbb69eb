"""Paths of the data that ship with pcaimit: the bundled robot, workspaces and demonstrations.

The files live in the repository's ``data/`` folder, which is installed as the package
``pcaimit_data`` (``pyproject.toml`` maps the folder to that name), and are found through
:mod:`importlib.resources`: from a checkout with an editable install and from an installed
wheel alike. Pinocchio, ezc3d and ``glob`` need real files, so a resource that is not a
file on disk (a zipped install) is extracted once for the life of the process.
"""

from __future__ import annotations

import atexit
from contextlib import ExitStack
from functools import cache
from importlib import resources
from pathlib import Path

from pcaimit.errors import PcaimitError

__all__ = ["DATA_PACKAGE", "bundled_path"]

#: Import name of the installed ``data/`` folder.
DATA_PACKAGE = "pcaimit_data"

_EXTRACTED = ExitStack()
atexit.register(_EXTRACTED.close)


@cache
def _root() -> Path:
    try:
        root = resources.files(DATA_PACKAGE)
    except ModuleNotFoundError:
        raise PcaimitError(
            f"the bundled data (package {DATA_PACKAGE!r}) is not installed; reinstall pcaimit"
        ) from None
    if isinstance(root, Path):
        return root
    return Path(_EXTRACTED.enter_context(resources.as_file(root)))  # pragma: no cover - zip


def bundled_path(*parts: str) -> Path:
    """Path of a bundled file or folder, e.g. ``bundled_path("robots", "hrp2_right_arm.urdf")``.

    Args:
        parts: path components below ``data/`` (``"robots"``, ``"workspaces"``, ``"demos"``).

    Returns:
        the path on disk; it may not exist (callers check and name what is missing).
    """
    return _root().joinpath(*parts)
