"""pcaimit: imitation learning of robot arm motions with principal component analysis.

Implements G. Park's doctoral thesis (Park & Konno, Advanced Robotics 29(5), 2015):
motion reconstruction from boundary conditions (Chapter 2), the evolution of a clustered
movement-primitive database (Chapter 3) and online generation of reaching motions
(Chapter 4). This package is the pure numeric core: it never imports prefect, mlflow or
rerun (those live in ``flows/``).
"""

from pcaimit.errors import (
    DatabaseFormatError,
    DegenerateDataError,
    InvalidValueError,
    MarkerGapError,
    MarkerMapFormatError,
    MarkerNotFoundError,
    MocapFormatError,
    NameNotFoundError,
    OutputError,
    PcaimitError,
    ResultRecordError,
    RetargetingError,
    RobotFormatError,
    ShapeError,
    SingularBoundaryError,
    TargetOutsideWorkspaceError,
    TimeOutOfRangeError,
    TooFewDemonstrationsError,
    UnreachableTargetError,
    WorkspaceFormatError,
)
from pcaimit.reconstruction import MotionBasis

__version__ = "0.1.0"

__all__ = [
    "DatabaseFormatError",
    "DegenerateDataError",
    "InvalidValueError",
    "MarkerGapError",
    "MarkerMapFormatError",
    "MarkerNotFoundError",
    "MocapFormatError",
    "MotionBasis",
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
    "__version__",
]
