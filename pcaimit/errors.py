"""The exception tree of pcaimit.

Every error the library raises on purpose is a :class:`PcaimitError`. Each subclass also
derives from the builtin that matches its meaning (``ValueError``, ``LookupError``,
``ArithmeticError``), so code that catches builtins keeps working. Messages name what is
wrong (file, field, frame, value) and what was expected.
"""

from __future__ import annotations

__all__ = [
    "DatabaseFormatError",
    "DegenerateDataError",
    "InvalidValueError",
    "MarkerGapError",
    "MarkerNotFoundError",
    "MocapFormatError",
    "MocapFormatWarning",
    "NameNotFoundError",
    "PcaimitError",
    "RetargetingError",
    "ShapeError",
    "SingularBoundaryError",
    "TargetOutsideWorkspaceError",
    "TimeOutOfRangeError",
    "TooFewDemonstrationsError",
    "UnreachableTargetError",
]


class PcaimitError(Exception):
    """Root of every error pcaimit raises on purpose."""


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


class UnreachableTargetError(PcaimitError, ValueError):
    """Inverse kinematics has no solution within the joint limits (names frame and reason)."""


class NameNotFoundError(PcaimitError, LookupError):
    """A joint, frame or marker name does not exist; the message lists the valid names."""


class MocapFormatError(PcaimitError, ValueError):
    """A motion-capture file is empty, truncated, corrupted or of an unknown format."""


class MocapFormatWarning(UserWarning):
    """A motion-capture file is readable but disagrees with its own header (e.g. fewer rows)."""


class MarkerNotFoundError(NameNotFoundError):
    """A marker label required by the marker map is absent from the file."""


class RetargetingError(PcaimitError, ValueError):
    """Retargeting (Appendix A) cannot use a recording: too few frames, a frame the
    optimisation cannot fit, an empty folder (names the file and the frame)."""


class MarkerGapError(PcaimitError, ValueError):
    """An occlusion gap is longer than the configured maximum (names file, marker, frames)."""


class DatabaseFormatError(PcaimitError, ValueError):
    """A motion database file is truncated, tampered with or of an unsupported schema."""


class TargetOutsideWorkspaceError(PcaimitError, ValueError):
    """A target lies outside every region of the workspace."""
