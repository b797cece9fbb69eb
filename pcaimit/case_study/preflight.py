"""Check every input of a case study before anything runs, and list every problem.

:func:`preflight` reads each capture file, maps the markers, checks the occlusion gaps
of the mapped markers against ``max_gap`` (the rule of :func:`pcaimit.mocap.fill_gaps`),
counts the usable demonstrations against the evolution's minimum, loads the workspace,
checks that the arm reaches some of its condition sets (Section 3.2.1), and that the
output folder can be written. It does not retarget (Appendix A is the slow step), so it
runs in about a second on the bundled data. Every problem is collected, not only the
first: the report has one line per problem.

**Minimum number of demonstrations.** A condition set gets an offspring only when at
least ``min_parents`` primitives (default 3) end within ``radius`` (10 cm) of it
(Section 3.2.3). In the first generation the only primitives are the demonstrations, so
with fewer than ``min_parents`` demonstrations no condition set can ever get an offspring
and the database stays empty; one demonstration cannot make a database.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pcaimit.errors import PcaimitError
from pcaimit.evolution import EvolutionConfig
from pcaimit.mocap import DEFAULT_MARKER_MAP, MarkerMap, read_markers
from pcaimit.mocap.gap_filling import EdgePolicy, _gap_error, find_gaps
from pcaimit.retargeting.lab_axes import choose_lab_axes
from pcaimit.robot import Arm
from pcaimit.workspace import find_condition_sets, load_workspace

__all__ = ["FileCheck", "PreflightReport", "Problem", "preflight"]


@dataclass(frozen=True)
class Problem:
    """One thing that would make the run fail.

    Attributes:
        where: the file, or ``"demonstrations"``, ``"workspace"``, ``"output"``.
        field: the marker, field or setting at fault (``None`` for the whole item).
        message: what is wrong and what to do, in words.
    """

    where: str
    field: str | None
    message: str

    def line(self) -> str:
        """``"<where>: <message>"``, one line of the report."""
        return f"{self.where}: {self.message}"


@dataclass(frozen=True)
class FileCheck:
    """What preflight found in one capture file.

    Attributes:
        path: the file.
        n_frames: frames read (0 if unreadable).
        rate: frame rate in [Hz] (0 if unreadable).
        usable: read, all markers mapped, no gap beyond ``max_gap``.
        lab_axes: the lab-axes choice's description for this file (``""`` if not asked).
    """

    path: Path
    n_frames: int
    rate: float
    usable: bool
    lab_axes: str


@dataclass(frozen=True)
class PreflightReport:
    """Everything preflight checked.

    Attributes:
        files: one :class:`FileCheck` per capture file, in the order given.
        problems: every problem found (empty: ready to run).
        n_demos: usable demonstrations.
        min_demos: the minimum (``EvolutionConfig.min_parents``).
        n_condition_sets: condition sets of the workspace (0 if it did not load).
        n_reachable: those the arm reaches.
    """

    files: tuple[FileCheck, ...]
    problems: tuple[Problem, ...]
    n_demos: int
    min_demos: int
    n_condition_sets: int
    n_reachable: int

    @property
    def ok(self) -> bool:
        """No problem found."""
        return not self.problems

    def lines(self) -> list[str]:
        """The report as lines: a summary, then one line per problem."""
        head = (
            f"{len(self.files)} file(s), {self.n_demos} usable demonstration(s) (minimum "
            f"{self.min_demos}), {self.n_reachable} of {self.n_condition_sets} condition "
            "sets reachable"
        )
        return [head, *(p.line() for p in self.problems)]


def _check_file(
    path: Path, marker_map: MarkerMap, max_gap: int, edges: EdgePolicy, lab_axes: str | None
) -> tuple[FileCheck, list[Problem]]:
    try:
        markers = read_markers(path)
    except PcaimitError as exc:
        return FileCheck(path, 0, 0.0, False, ""), [Problem(str(path), None, _strip(exc, path))]
    problems: list[Problem] = []
    axes = ""
    if lab_axes is not None:
        try:
            axes = choose_lab_axes(lab_axes, markers).description
        except PcaimitError as exc:
            problems.append(Problem(str(path), "lab_axes", _strip(exc, path)))
    try:
        labels = marker_map.file_labels(markers)
    except PcaimitError as exc:
        problems.append(Problem(str(path), "marker_map", _strip(exc, path)))
        return FileCheck(path, markers.n_frames, markers.rate, False, axes), problems
    for gap in find_gaps(markers, labels):
        edge = gap.at_start or gap.at_end
        if gap.length == markers.n_frames or (edge and edges == "raise") or gap.length > max_gap:
            err = _gap_error(markers, gap, max_gap, edges)
            problems.append(Problem(str(path), gap.marker, _strip(err, path)))
    return FileCheck(path, markers.n_frames, markers.rate, not problems, axes), problems


def _strip(exc: Exception, path: Path) -> str:
    """The message without a leading ``"<path>: "`` (the report puts the path in front)."""
    text = str(exc)
    prefix = f"{path}: "
    return text[len(prefix) :] if text.startswith(prefix) else text


def _check_output(out_dir: Path) -> Problem | None:
    target = out_dir
    while not target.exists():
        if target.parent == target:
            break
        target = target.parent
    if target.exists() and not target.is_dir():
        return Problem(str(out_dir), None, f"{target} exists and is not a folder")
    try:
        with tempfile.NamedTemporaryFile(dir=target, prefix=".pcaimit-preflight-"):
            pass
    except OSError as exc:
        return Problem(str(out_dir), None, f"cannot write in {target} ({exc.strerror})")
    if not os.access(target, os.W_OK):  # pragma: no cover - covered by the write above
        return Problem(str(out_dir), None, f"cannot write in {target}")
    return None


def preflight(
    files: Sequence[str | Path],
    *,
    case: str | Path,
    arm: Arm,
    out_dir: str | Path,
    marker_map: MarkerMap = DEFAULT_MARKER_MAP,
    max_gap: int = 10,
    edges: EdgePolicy = "hold",
    lab_axes: str | None = None,
    config: EvolutionConfig | None = None,
) -> PreflightReport:
    """Check the inputs of a case study (see the module docstring); never raises for them.

    Args:
        files: the capture files (e.g. :func:`pcaimit.case_study.find_capture_files`).
        case: ``"table"``, ``"shelf"`` or a workspace JSON file.
        arm: the robot.
        out_dir: the output folder (need not exist; its nearest existing parent must be
            writable).
        marker_map: labels of the five arm points.
        max_gap: longest occlusion gap the run will fill, in frames.
        edges: the gap policy at the recording's ends (:func:`pcaimit.mocap.fill_gaps`).
        lab_axes: ``"auto"``, ``"identity"``, a JSON file, or ``None`` (not checked).
        config: the evolution settings (for ``min_parents``); default ``EvolutionConfig()``.

    Returns:
        :class:`PreflightReport` listing every problem.
    """
    config = EvolutionConfig() if config is None else config
    checks: list[FileCheck] = []
    problems: list[Problem] = []
    for f in files:
        check, found = _check_file(Path(f), marker_map, max_gap, edges, lab_axes)
        checks.append(check)
        problems.extend(found)
    n_demos = sum(c.usable for c in checks)
    if n_demos < config.min_parents:
        problems.append(
            Problem(
                "demonstrations",
                None,
                f"{n_demos} usable demonstration(s), at least {config.min_parents} needed: a "
                f"condition set gets an offspring only with {config.min_parents} primitives "
                f"ending within {config.radius:g} m of it, and at first the demonstrations "
                "are the only primitives",
            )
        )
    n_sets = n_reachable = 0
    try:
        workspace = load_workspace(case)
        sets = find_condition_sets(workspace, arm)
        n_sets, n_reachable = len(sets.reachable), sets.n_reachable
        if n_reachable == 0:
            reasons = sorted({r for r in sets.reasons if r})
            problems.append(
                Problem(
                    "workspace",
                    None,
                    f"arm {arm.name!r} reaches none of the {n_sets} condition sets of "
                    f"{case} ({'; '.join(reasons[:3])}); place the workspace in reach",
                )
            )
    except PcaimitError as exc:
        problems.append(Problem("workspace", None, str(exc)))
    out_problem = _check_output(Path(out_dir))
    if out_problem is not None:
        problems.append(out_problem)
    return PreflightReport(
        files=tuple(checks),
        problems=tuple(problems),
        n_demos=n_demos,
        min_demos=config.min_parents,
        n_condition_sets=n_sets,
        n_reachable=n_reachable,
    )
