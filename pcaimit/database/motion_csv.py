"""A generated motion as a CSV table: one row per time step.

Columns ``t`` [s], ``x, y, z`` [m], ``q_E`` [rad], then the arm's joint angles [rad] by
joint name. Unreachable frames have ``nan`` joint fields, so the gap shows instead of a
made-up posture.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pcaimit.atomic_write import atomic_write_bytes
from pcaimit.database.motion_database import Motion

__all__ = ["motion_csv_text", "write_motion_csv"]


def motion_csv_text(motion: Motion, joint_names: Sequence[str]) -> str:
    """The CSV text of ``motion`` (header line, then ``n_steps`` rows, 9 significant digits)."""
    names = ["t", "x", "y", "z", "q_E", *joint_names]
    rows = np.column_stack([motion.t, motion.p, motion.q])
    body = "\n".join(",".join(f"{v:.9g}" for v in row) for row in rows)
    return ",".join(names) + "\n" + body + "\n"


def write_motion_csv(path: Path, motion: Motion, joint_names: Sequence[str]) -> Path:
    """Write :func:`motion_csv_text` to ``path`` atomically; returns ``path``."""
    return atomic_write_bytes(Path(path), motion_csv_text(motion, joint_names).encode())
