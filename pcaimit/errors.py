"""The exception tree of pcaimit.

Every error the library raises on purpose is a :class:`PcaimitError`. Each subclass also
derives from the builtin that matches its meaning (``ValueError``, ``LookupError``,
``ArithmeticError``), so code that catches builtins keeps working. Messages name what is
wrong (file, field, frame, value) and what was expected.

The errors that carry evidence keep it as attributes and build their message from them
(like pink's ``FrameNotFound(name, frames)``), so a caller acts on ``exc.frames`` or
``exc.valid`` without parsing the message. They pickle with their attributes, so they
survive process pools and Dask workers.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DatabaseFormatError",
    "DegenerateDataError",
    "InvalidValueError",
    "MarkerGapError",
    "MarkerMapFormatError",
    "MarkerNotFoundError",
    "MocapFormatError",
    "MocapFormatWarning",
    "NameNotFoundError",
    "OutputError",
    "PcaimitError",
    "ResultRecordError",
    "RetargetingError",
    "RobotFormatError",
    "ShapeError",
    "SingularBoundaryError",
    "TargetOutsideWorkspaceError",
    "TimeOutOfRangeError",
    "TooFewDemonstrationsError",
    "UnreachableTargetError",
    "WorkspaceFormatError",
]


def _rebuild(cls: type[PcaimitError], args: tuple[Any, ...], kwargs: dict[str, Any]) -> Any:
    """Unpickle an error that carries evidence: call its constructor again."""
    return cls(*args, **kwargs)


class PcaimitError(Exception):
    """Root of every error pcaimit raises on purpose."""

    _init: tuple[tuple[Any, ...], dict[str, Any]] | None = None

    def _evidence(self, message: str, *args: Any, **kwargs: Any) -> None:
        """Keep the constructor arguments (for pickling) and set the message."""
        self._init = (args, kwargs)
        super().__init__(message)

    def __reduce__(self) -> Any:
        if self._init is None:
            return super().__reduce__()
        args, kwargs = self._init
        state = {k: v for k, v in self.__dict__.items() if k != "_init"}
        return (_rebuild, (type(self), args, kwargs), state)


class ShapeError(PcaimitError, ValueError):
    """An array has the wrong number of dimensions or the wrong size along one of them."""


class InvalidValueError(PcaimitError, ValueError):
    """A value is NaN/inf, negative where it must not be, or otherwise out of its domain."""


class TooFewDemonstrationsError(PcaimitError, ValueError):
    """Fewer demonstrations (primitives) than the requested operation needs."""


class DegenerateDataError(PcaimitError, ValueError):
    """The data carry no information along some axis (for example a constant dimension)."""


class SingularBoundaryError(PcaimitError, ArithmeticError):
    """The boundary-condition matrix of the exact solve (Eq. 2.6) is singular."""


class TimeOutOfRangeError(PcaimitError, ValueError):
    """A time instant lies outside the motion it refers to."""


Frame = int | tuple[int, ...]


def _where(frame: Frame) -> str:
    return "the target" if frame == () else f"frame {frame}"


class UnreachableTargetError(PcaimitError, ValueError):
    """Inverse kinematics has no solution within the joint limits.

    Message: ``"{source}: {first frame} (p = [...]) is unreachable: {reasons[0]};
    {len(frames)} of {n_targets} target(s) unreachable"``.

    Attributes:
        frames: the failing frames in order: an ``int`` for a trajectory ``(n_steps, 4)``,
            an index tuple for more axes, ``()`` for a single target.
        reasons: why each failing frame fails (``"too far (...)"``, ``"too close (...)"``,
            ``"joint limit of 'j' (...)"``, a singularity), same length as ``frames``.
        targets: the failing targets, shape ``(len(frames), 4)`` in [m] and [rad], or None.
        n_targets: how many targets were solved (``len(frames)`` if not given).
        source: what failed (``"ik"``, ``"augmented Jacobian"``).
    """

    def __init__(
        self,
        frames: Sequence[Frame],
        reasons: Sequence[str],
        *,
        targets: ArrayLike | None = None,
        n_targets: int | None = None,
        source: str = "ik",
    ) -> None:
        self.frames: tuple[Frame, ...] = tuple(frames)
        self.reasons: tuple[str, ...] = tuple(reasons)
        if len(self.frames) != len(self.reasons) or not self.frames:
            raise InvalidValueError(
                "UnreachableTargetError: need one reason per frame and at least one frame, got "
                f"{len(self.frames)} frames and {len(self.reasons)} reasons"
            )
        self.targets: NDArray[np.float64] | None = (
            None if targets is None else np.asarray(targets, dtype=np.float64)
        )
        self.n_targets = len(self.frames) if n_targets is None else int(n_targets)
        self.source = source
        where = _where(self.frames[0])
        if self.targets is not None:
            where += " (p = [" + ", ".join(f"{x:.4f}" for x in self.targets[0]) + "])"
        self._evidence(
            f"{source}: {where} is unreachable: {self.reasons[0]}; "
            f"{len(self.frames)} of {self.n_targets} target(s) unreachable",
            self.frames,
            self.reasons,
            targets=self.targets,
            n_targets=self.n_targets,
            source=source,
        )


class NameNotFoundError(PcaimitError, LookupError):
    """A joint, frame, point, case or shape name does not exist.

    Message: ``"{kind} {name!r} not found[ in {where}][; valid: a, b][; {hint}]"``.

    Attributes:
        kind: what was looked up (``"joint"``, ``"wrist frame"``, ``"workspace case"``).
        name: the name asked for.
        valid: the names that exist, in the order listed.
        where: where it was looked up (``"the model"``, ``"arm 'hrp2'"``), or ``""``.
        hint: what to do about it, or ``""``.
    """

    def __init__(
        self, kind: str, name: str, valid: Sequence[str], *, where: str = "", hint: str = ""
    ) -> None:
        self.kind = kind
        self.name = name
        self.valid: tuple[str, ...] = tuple(valid)
        self.where = where
        self.hint = hint
        message = f"{kind} {name!r} not found"
        if where:
            message += f" in {where}"
        if self.valid:
            message += "; valid: " + ", ".join(self.valid)
        if hint:
            message += f"; {hint}"
        self._evidence(message, kind, name, self.valid, where=where, hint=hint)


class MocapFormatError(PcaimitError, ValueError):
    """A motion-capture file is empty, truncated, corrupted or of an unknown format."""


class MocapFormatWarning(UserWarning):
    """A motion-capture file is readable but disagrees with its own header (e.g. fewer rows)."""


class MarkerNotFoundError(NameNotFoundError):
    """Marker labels required by the marker map are absent from the file (or ambiguous).

    Messages: ``"{file}: no marker 'C'; the file has ['A', 'B']"``, ``"{file}: no markers
    ['C', 'D']; ..."``, or, when ``matches`` holds several labels, ``"{file}: marker
    label 'X' is ambiguous, it matches [...]; set MarkerMap.prefix to choose the subject"``.

    Attributes:
        file: the recording.
        name: the (first) label not found; ``kind`` is ``"marker"``.
        valid: the labels of the file.
        missing: every label not found (``(name,)`` unless given).
        matches: the labels an ambiguous ``name`` matches (empty if not ambiguous).
    """

    def __init__(
        self,
        file: str | Path,
        name: str,
        valid: Sequence[str],
        *,
        missing: Sequence[str] = (),
        matches: Sequence[str] = (),
    ) -> None:
        self.kind, self.name, self.where, self.hint = "marker", name, str(file), ""
        self.file = Path(file)
        self.valid = tuple(valid)
        self.missing: tuple[str, ...] = tuple(missing) or (name,)
        self.matches: tuple[str, ...] = tuple(matches)
        if self.matches:
            message = (
                f"{file}: marker label {name!r} is ambiguous, it matches {list(self.matches)}; "
                "set MarkerMap.prefix to choose the subject"
            )
        elif len(self.missing) == 1:
            message = f"{file}: no marker {name!r}; the file has {list(self.valid)}"
        else:
            message = f"{file}: no markers {list(self.missing)}; the file has {list(self.valid)}"
        self._evidence(message, file, name, self.valid, missing=self.missing, matches=self.matches)


class RetargetingError(PcaimitError, ValueError):
    """Retargeting (Appendix A) cannot use a recording: too few frames, a frame the
    optimisation cannot fit, an empty folder (names the file and the frame)."""


class MarkerGapError(PcaimitError, ValueError):
    """A marker is missing for too long (occlusion gap longer than the maximum, never seen).

    The message depends on the evidence: ``frames`` empty (nothing left after trimming
    the edge gaps of ``marker``, a tuple of labels), all frames (never seen), an edge gap
    with ``edges="raise"``, or otherwise a gap longer than ``max_gap``. Frames are
    0-based and printed inclusive with their times ``t = frame / rate``.

    Attributes:
        file: the recording.
        marker: the label (a tuple of labels for the trimming case).
        frames: the missing frames, ``range(first, last + 1)``.
        rate: frame rate in [Hz].
        n_frames: frames in the whole recording.
        max_gap: longest gap allowed, in frames.
        edges: the edge policy in use (``"hold"``, ``"trim"``, ``"raise"``).
    """

    def __init__(
        self,
        file: str | Path,
        marker: str | tuple[str, ...],
        frames: range,
        *,
        rate: float,
        n_frames: int,
        max_gap: int,
        edges: str = "hold",
    ) -> None:
        self.file = Path(file)
        self.marker = marker
        self.frames = frames
        self.rate = float(rate)
        self.n_frames = int(n_frames)
        self.max_gap = int(max_gap)
        self.edges = edges
        at_start, at_end = frames.start == 0, frames.stop == n_frames
        if len(frames) == 0:
            message = (
                f"{file}: no frame in which all of {list(marker)} are seen; "
                "nothing is left after trimming the edge gaps"
            )
        elif len(frames) == n_frames:
            message = (
                f"{file}: marker {marker!r} is never seen in the {n_frames} frames of the recording"
            )
        elif (at_start or at_end) and edges == "raise":
            message = (
                f"{file}: marker {marker!r} is missing at the {'start' if at_start else 'end'} "
                f"of the recording, {self.describe()}, and edges='raise'"
            )
        else:
            edge = "edge " if at_start or at_end else ""
            message = (
                f"{file}: marker {marker!r} has a {len(frames)}-frame {edge}gap at "
                f"{self.describe()}, longer than max_gap = {max_gap} frames"
            )
        self._evidence(
            message,
            file,
            marker,
            frames,
            rate=self.rate,
            n_frames=self.n_frames,
            max_gap=self.max_gap,
            edges=edges,
        )

    def describe(self) -> str:
        """``"frames 118-121 (t = 1.18-1.21 s)"``, frames 0-based and inclusive."""
        first, last = self.frames.start, self.frames.stop - 1
        return f"frames {first}-{last} (t = {first / self.rate:.2f}-{last / self.rate:.2f} s)"


class _FileFieldError(PcaimitError, ValueError):
    """A file (database, workspace, marker map) that cannot be used as it is.

    Message: ``"{path}: {problem}"``.

    Attributes:
        path: the file.
        field: the field, key or array at fault (``None`` for the file as a whole).
        problem: what is wrong with it, in words.
    """

    def __init__(self, path: str | Path, field: str | None, problem: str) -> None:
        self.path = Path(path)
        self.field = field
        self.problem = problem
        self._evidence(f"{path}: {problem}", path, field, problem)


class DatabaseFormatError(_FileFieldError):
    """A motion database file is truncated, tampered with or of an unsupported schema."""


class WorkspaceFormatError(_FileFieldError):
    """A workspace JSON file is unreadable or has a missing or malformed field."""


class MarkerMapFormatError(_FileFieldError):
    """A marker-map JSON file is unreadable or has a missing, unknown or malformed key."""


class RobotFormatError(_FileFieldError):
    """A robot JSON file is unreadable or has a missing, unknown or malformed field."""


class ResultRecordError(_FileFieldError):
    """A cached task result is not a signed record of the project's own serializer (planted,
    edited, moved, written by another version), or the result-store key is unusable."""


class TargetOutsideWorkspaceError(PcaimitError, ValueError):
    """A target lies outside every region of the workspace."""


class OutputError(PcaimitError, OSError):
    """An output file or folder cannot be written (a folder in the way, no permission).

    Message: ``"{path}: {problem}"``.

    Attributes:
        path: the file or folder.
        problem: what is wrong, in words.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        self._evidence(f"{path}: {problem}", path, problem)
