"""Which rotation takes lab axes to the arm base axes: ``auto``, ``identity`` or a file.

The retargeting (Appendix A) needs the markers in the arm base axes (x forward, y left,
z up). Capture software writes them in the lab's axes, which differ from lab to lab.

* ``"identity"``: the lab axes already are x forward, y left, z up.
* ``"auto"``: align on trunk markers when the recording has them:
  forward = sternum minus the T1 vertebra (``STER``/``T1``, else ``XIPH``/``T10``, else
  ``CLAV``/``C7``), up = the lab axis (one of ``+-x, +-y, +-z``) nearest to the spine
  direction (``T10`` -> ``T1``, else ``T10`` -> ``C7``, else ``XIPH`` -> ``STER``; ``+z``
  if none is found), the markers averaged over the recording; then
  :func:`~pcaimit.retargeting.scaled_model.base_from_lab_axes`. Without trunk markers it
  falls back to ``identity`` and says so.
* a JSON file: ``{"forward": [x, y, z], "up": [x, y, z]}`` (lab coordinates) or
  ``{"rotation": [[...], [...], [...]]}`` (rows: ``x_base = R @ x_lab``, orthonormal).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError, PcaimitError, RetargetingError
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.retargeting.scaled_model import base_from_lab_axes

__all__ = ["FORWARD_PAIRS", "SPINE_PAIRS", "LabAxes", "choose_lab_axes"]

#: (front, back) trunk markers whose difference points forward, tried in order.
FORWARD_PAIRS: tuple[tuple[str, str], ...] = (("STER", "T1"), ("XIPH", "T10"), ("CLAV", "C7"))
#: (upper, lower) spine markers whose difference points up, tried in order.
SPINE_PAIRS: tuple[tuple[str, str], ...] = (("T1", "T10"), ("C7", "T10"), ("STER", "XIPH"))


@dataclass(frozen=True)
class LabAxes:
    """The chosen rotation and how it was found.

    Attributes:
        rotation: ``R``, shape ``(3, 3)``, with ``x_base = R @ x_lab`` (rows orthonormal).
        method: ``"identity"``, ``"trunk"`` (aligned on markers) or ``"file"``.
        description: one line saying which markers or file were used, for the log.
    """

    rotation: NDArray[np.float64]
    method: Literal["identity", "trunk", "file"]
    description: str

    def as_config(self) -> tuple[tuple[float, float, float], ...]:
        """The rotation as ``RetargetConfig.base_from_lab`` takes it."""
        return tuple(tuple(float(v) for v in row) for row in self.rotation)  # type: ignore[misc]


def _find(markers: MarkerSet, label: str) -> str | None:
    """The file's label for ``label`` (exact, or ``"<subject>:" + label``), if unique."""
    hits = [n for n in markers.names if n == label or n.split(":")[-1] == label]
    return hits[0] if len(hits) == 1 else None


def _mean(markers: MarkerSet, name: str) -> NDArray[np.float64] | None:
    x = markers.marker(name)
    seen = np.isfinite(x[:, 0])
    return x[seen].mean(axis=0) if seen.any() else None


def _pair(
    markers: MarkerSet, pairs: tuple[tuple[str, str], ...]
) -> tuple[str, str, NDArray[np.float64]] | None:
    for a, b in pairs:
        la, lb = _find(markers, a), _find(markers, b)
        if la is None or lb is None:
            continue
        ma, mb = _mean(markers, la), _mean(markers, lb)
        if ma is not None and mb is not None and np.linalg.norm(ma - mb) > 1e-3:
            return la, lb, ma - mb
    return None


def _from_file(path: Path) -> LabAxes:
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RetargetingError(f"{path}: cannot read the lab-axes JSON ({exc})") from None
    if not isinstance(raw, dict) or not ({"rotation"} <= set(raw) or {"forward"} <= set(raw)):
        raise RetargetingError(
            f"{path}: expected {{'forward': [x, y, z], 'up': [x, y, z]}} or "
            f"{{'rotation': 3 x 3 rows}}, got {raw!r}"
        )
    try:
        if "rotation" in raw:
            R = np.array(raw["rotation"], dtype=np.float64)
            if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
                raise InvalidValueError(
                    f"rotation: expected an orthonormal 3 x 3, got {R.tolist()}"
                )
            if np.linalg.det(R) < 0:
                raise InvalidValueError("rotation: a reflection (determinant -1), not a rotation")
            return LabAxes(R, "file", f"lab axes from {path} (rotation)")
        R = base_from_lab_axes(raw["forward"], raw.get("up", (0.0, 0.0, 1.0)))
    except (PcaimitError, TypeError, ValueError) as exc:
        raise RetargetingError(f"{path}: {exc}") from None
    return LabAxes(
        R, "file", f"lab axes from {path} (forward {raw['forward']}, up {raw.get('up', [0, 0, 1])})"
    )


def choose_lab_axes(choice: str | Path, markers: MarkerSet | None = None) -> LabAxes:
    """The lab-to-base rotation for ``"auto"``, ``"identity"`` or a JSON file.

    Args:
        choice: ``"auto"``, ``"identity"`` or the path of a JSON file (module docstring).
        markers: the recording (all its markers), needed by ``"auto"``.

    Returns:
        :class:`LabAxes`; ``description`` says which markers ``"auto"`` used, or that it
        found none and kept the identity.

    Raises:
        RetargetingError: unreadable or malformed file (names the file and what is wrong).
    """
    if str(choice) == "identity":
        return LabAxes(np.eye(3), "identity", "lab axes taken as x forward, y left, z up")
    if str(choice) != "auto":
        return _from_file(Path(choice))
    if markers is None:
        return LabAxes(np.eye(3), "identity", "auto: no recording given; lab axes kept")
    forward = _pair(markers, FORWARD_PAIRS)
    if forward is None:
        return LabAxes(
            np.eye(3),
            "identity",
            "auto: no trunk markers ("
            + ", ".join(f"{a}/{b}" for a, b in FORWARD_PAIRS)
            + ") in the recording; lab axes taken as x forward, y left, z up",
        )
    spine = _pair(markers, SPINE_PAIRS)
    if spine is None:
        up, up_text = np.array([0.0, 0.0, 1.0]), "up +z (no spine markers)"
    else:
        axis = int(np.argmax(np.abs(spine[2])))
        up = np.zeros(3)
        up[axis] = np.sign(spine[2][axis])
        sign = "+" if up[axis] > 0 else "-"
        up_text = f"up {sign}{'xyz'[axis]} (nearest lab axis to {spine[1]} -> {spine[0]})"
    R = base_from_lab_axes(forward[2], up)
    return LabAxes(R, "trunk", f"auto: forward {forward[1]} -> {forward[0]}, {up_text}")
