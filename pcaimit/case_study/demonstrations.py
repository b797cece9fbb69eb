"""From capture files to demonstration primitives (Section 3.1): the first step of a case.

:func:`find_capture_files` lists a folder, :func:`read_demonstrations` reads and checks every
file before any work starts (so bad input fails fast, naming the file),
:func:`retarget_demonstrations` turns the recordings into robot motions (Appendix A,
Eq. 3.1), and :func:`demonstration_primitives` gives them the joint trajectory and torque
cost every primitive of the database has.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pcaimit.bundled_data import bundled_path
from pcaimit.errors import TooFewDemonstrationsError
from pcaimit.evolution import Primitive
from pcaimit.mocap import DEFAULT_MARKER_MAP, MarkerMap, MarkerSet, read_markers
from pcaimit.retargeting import RetargetConfig, RetargetedDemo, retarget
from pcaimit.robot import Arm

__all__ = [
    "bundled_demo_folder",
    "common_start",
    "demonstration_primitives",
    "find_capture_files",
    "read_demonstrations",
    "retarget_demonstrations",
]

#: A ``map``-like callable (the builtin, ``executor.map``, a Prefect or Dask map).
Mapper = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]


def bundled_demo_folder(case: str) -> Path:
    """Folder of the bundled (synthetic) demonstrations of ``case`` (``"table"``, ``"shelf"``).

    A bundled case placed for another arm, ``"<case>_<arm>"`` (``"table_panda"``), has the
    demonstrations of ``<case>``.
    """
    folder = bundled_path("demos", case)
    if not folder.is_dir() and "_" in case:
        return bundled_path("demos", case.split("_", 1)[0])
    return folder


def find_capture_files(folder: str | Path, pattern: str = "*.c3d") -> list[Path]:
    """The capture files of a folder matching ``pattern``, sorted by name, as absolute paths.

    Raises:
        TooFewDemonstrationsError: the folder does not exist or holds no matching file.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise TooFewDemonstrationsError(f"{folder}: no such folder of demonstrations")
    files = sorted((p.resolve() for p in folder.glob(pattern)), key=lambda p: p.name)
    if not files:
        raise TooFewDemonstrationsError(f"{folder}: no files matching {pattern!r}")
    return files


def read_demonstrations(
    files: Sequence[Path], marker_map: MarkerMap = DEFAULT_MARKER_MAP
) -> list[MarkerSet]:
    """Read every capture file and check that the marker map finds the five arm points.

    Raises:
        MocapFormatError, MarkerNotFoundError: the first bad file (the message names it).
    """
    out = []
    for path in files:
        markers = read_markers(path)
        marker_map.file_labels(markers)
        out.append(markers)
    return out


def retarget_demonstrations(
    recordings: Sequence[MarkerSet],
    arm: Arm,
    *,
    marker_map: MarkerMap = DEFAULT_MARKER_MAP,
    config: RetargetConfig | None = None,
    map_fn: Mapper | None = None,
) -> tuple[RetargetedDemo, ...]:
    """Retarget every recording to the robot (:func:`pcaimit.retargeting.retarget`).

    Args:
        recordings: the read capture files (:func:`read_demonstrations`).
        arm: the robot.
        marker_map: labels of the five arm points.
        config: retargeting settings; default ``RetargetConfig()``.
        map_fn: a ``map``-like callable for the recordings (independent of each other);
            default the builtin ``map``.

    Returns:
        the retargeted demonstrations, in the order of ``recordings``.
    """
    work = partial(retarget, arm=arm, marker_map=marker_map, config=config)
    mapper: Any = map if map_fn is None else map_fn
    return tuple(mapper(work, recordings))


def demonstration_primitives(demos: Sequence[RetargetedDemo], arm: Arm) -> tuple[Primitive, ...]:
    """Demonstrations as primitives: ``q`` is the inverse kinematics of ``p`` (wrist joints
    held, as for every offspring), so that all torque costs are computed the same way."""
    out = []
    for d in demos:
        q = arm.ik(d.p, arm.rest_posture)
        out.append(
            Primitive(
                p=np.array(d.p),
                q=q,
                cost=arm.torque_cost(q, d.dt),
                origin="demonstration",
                generation=0,
                label=d.source.name,
            )
        )
    return tuple(out)


def common_start(demos: Sequence[RetargetedDemo]) -> NDArray[np.float64]:
    """The common start of all motions: the mean first augmented position of the demos,
    shape ``(4,)`` in [m] and [rad]."""
    return np.mean([d.p[0] for d in demos], axis=0)
