"""The generator of the bundled SYNTHETIC reaching demonstrations (``data/demos``).

:func:`write_demos` writes the C3D files of both case studies (Chapter 4) from a seed;
regenerate the bundled ones, byte for byte, with ``python -m pcaimit.synthetic data/demos``.
The reach geometry (minimum jerk, elbow from the swivel angle) is in
:mod:`~pcaimit.synthetic.reach_geometry`, the targets of each case in
:mod:`~pcaimit.synthetic.reach_cases`, the generator in
:mod:`~pcaimit.synthetic.demonstrations`.
"""

from pcaimit.synthetic.demonstrations import (
    DEFAULT_SEED,
    MARKER_NAMES,
    SyntheticDemo,
    generate_case,
    main,
    synthesise_reach,
    write_demos,
)
from pcaimit.synthetic.reach_cases import SHELF_CASE, TABLE_CASE, ReachCase
from pcaimit.synthetic.reach_geometry import (
    HUMAN_ARM,
    ArmGeometry,
    elbow_from_swivel,
    minimum_jerk,
)

__all__ = [
    "DEFAULT_SEED",
    "HUMAN_ARM",
    "MARKER_NAMES",
    "SHELF_CASE",
    "TABLE_CASE",
    "ArmGeometry",
    "ReachCase",
    "SyntheticDemo",
    "elbow_from_swivel",
    "generate_case",
    "main",
    "minimum_jerk",
    "synthesise_reach",
    "write_demos",
]
