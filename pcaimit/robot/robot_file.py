"""A robot description file (JSON) to an :class:`~pcaimit.robot.Arm`.

Format (every path relative to the JSON file's folder)::

    {
      "urdf": "my_arm.urdf",                 # or "bundled": "panda" (then no "joints")
      "joints": ["j1", "j2", "j3", "j4", "j5", "j6", "j7"],
      "shoulder": "shoulder_link",           # a frame (link or joint) of the URDF ...
      "elbow": {"offset_from": "j4", "xyz": [0.0, 0.0, 0.0]},   # ... or an offset
      "wrist": {"offset_from": "wrist_link", "xyz": [0.0, 0.0, 0.1]},
      "thumb": {"offset_from": "hand", "xyz": [0.0, 0.04, 0.07]},
      "pinky": {"offset_from": "hand", "xyz": [0.0, -0.04, 0.07]},
      "rest_posture": [0, 0, 0, -0.5, 0, 0, 0]
    }

A frame declared as an offset is added to the model as a fixed frame named after its role
(``"shoulder"``, ...): ``xyz`` in [m] in the frame of the named link, or of the named
joint's child link. Roles default to frames of the same name; ``thumb`` and ``pinky`` may
be ``null`` (the arm then cannot be retargeted to).
"""

from __future__ import annotations

import json
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

from pcaimit.errors import PcaimitError, RobotFormatError
from pcaimit.robot.arm import Arm

__all__ = ["ROBOT_FIELDS", "load_robot"]

_ROLES = ("shoulder", "elbow", "wrist", "thumb", "pinky")
#: The fields a robot JSON may have.
ROBOT_FIELDS = ("bundled", "joints", "rest_posture", "urdf", *_ROLES)


def _offset(path: Path, role: str, raw: Any, root: ET.Element) -> tuple[str, list[float]]:
    """``(parent link, xyz)`` of a frame declared as an offset."""
    unknown = sorted(set(raw) - {"offset_from", "xyz"})
    if unknown or "offset_from" not in raw:
        raise RobotFormatError(
            path,
            role,
            f"{role}: expected {{'offset_from': link or joint, 'xyz': [x, y, z]}}, got {raw!r}",
        )
    name = str(raw["offset_from"])
    xyz = raw.get("xyz", [0.0, 0.0, 0.0])
    if not (isinstance(xyz, list) and len(xyz) == 3 and all(_is_number(v) for v in xyz)):
        raise RobotFormatError(
            path, f"{role}.xyz", f"{role}.xyz: expected 3 numbers in m, got {xyz!r}"
        )
    links = {link.get("name") for link in root.iter("link")}
    joints = {j.get("name"): j for j in root.iter("joint")}
    if name in links:
        return name, [float(v) for v in xyz]
    if name in joints:
        child = joints[name].find("child")
        if child is not None and child.get("link"):
            return str(child.get("link")), [float(v) for v in xyz]
    raise RobotFormatError(
        path,
        f"{role}.offset_from",
        f"{role}.offset_from: {name!r} is neither a link nor a joint of the URDF; links: "
        + ", ".join(sorted(str(n) for n in links)),
    )


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def load_robot(path: str | Path) -> Arm:
    """Load a robot JSON file (see the module docstring) into an :class:`Arm`.

    Args:
        path: the JSON file.

    Returns:
        the arm (closed-form or numeric IK as its shoulder allows, :attr:`Arm.ik_method`).

    Raises:
        RobotFormatError: unreadable file, unknown or malformed field, an ``offset_from``
            that names no link or joint (the message names the file and the field).
        PcaimitError: the URDF's own problems (misspelt joints or frames, structure),
            with the file named in front.
    """
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RobotFormatError(path, None, f"cannot read a robot JSON object: {exc}") from None
    if not isinstance(raw, dict):
        raise RobotFormatError(path, None, f"expected a JSON object, got {type(raw).__name__}")
    unknown = sorted(set(raw) - set(ROBOT_FIELDS))
    if unknown:
        raise RobotFormatError(
            path, unknown[0], f"unknown field(s) {unknown}; expected some of {sorted(ROBOT_FIELDS)}"
        )
    if "bundled" in raw:
        extra = sorted(set(raw) - {"bundled"})
        if extra:
            raise RobotFormatError(path, extra[0], f"'bundled' takes no other field, got {extra}")
        try:
            return Arm.bundled(str(raw["bundled"]))
        except PcaimitError as exc:
            raise RobotFormatError(path, "bundled", f"bundled: {exc}") from None
    if "urdf" not in raw:
        raise RobotFormatError(path, "urdf", "missing field 'urdf' (or 'bundled')")
    urdf = path.parent / str(raw["urdf"])
    joints = raw.get("joints")
    if not (
        isinstance(joints, list) and len(joints) == 7 and all(isinstance(j, str) for j in joints)
    ):
        raise RobotFormatError(path, "joints", f"joints: expected 7 joint names, got {joints!r}")
    rest = raw.get("rest_posture")
    if rest is not None and not (
        isinstance(rest, list) and len(rest) == 7 and all(_is_number(v) for v in rest)
    ):
        raise RobotFormatError(
            path, "rest_posture", f"rest_posture: expected 7 angles in rad, got {rest!r}"
        )
    try:
        tree = ET.parse(urdf)
        root = tree.getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotFormatError(path, "urdf", f"urdf: cannot read {urdf}: {exc}") from None
    frames: dict[str, str | None] = {}
    added = False
    for role in _ROLES:
        value = raw.get(role, role)
        if value is None and role in ("thumb", "pinky"):
            frames[role] = None
        elif isinstance(value, str):
            frames[role] = value
        elif isinstance(value, dict):
            parent, xyz = _offset(path, role, value, root)
            _add_frame(root, role, parent, xyz, path)
            frames[role] = role
            added = True
        else:
            raise RobotFormatError(
                path, role, f"{role}: expected a frame name or an offset, got {value!r}"
            )
    try:
        if not added:
            return _from_urdf(urdf, joints, frames, rest)
        with tempfile.TemporaryDirectory(prefix="pcaimit-robot-") as tmp:
            patched = Path(tmp) / urdf.name
            tree.write(patched)
            return _from_urdf(patched, joints, frames, rest, name=urdf.stem)
    except RobotFormatError:
        raise
    except PcaimitError as exc:
        raise RobotFormatError(path, None, str(exc)) from None


def _add_frame(root: ET.Element, role: str, parent: str, xyz: list[float], path: Path) -> None:
    if any(link.get("name") == role for link in root.iter("link")) or any(
        j.get("name") == f"{role}_frame" for j in root.iter("joint")
    ):
        raise RobotFormatError(
            path,
            role,
            f"{role}: the URDF already has a link {role!r}; name it instead of an offset",
        )
    ET.SubElement(root, "link", name=role)
    joint = ET.SubElement(root, "joint", name=f"{role}_frame", type="fixed")
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=role)
    ET.SubElement(joint, "origin", xyz=" ".join(repr(v) for v in xyz), rpy="0 0 0")


def _from_urdf(
    urdf: Path,
    joints: list[str],
    frames: dict[str, str | None],
    rest: list[float] | None,
    *,
    name: str | None = None,
) -> Arm:
    arm = Arm.from_urdf(
        urdf,
        joints=joints,
        shoulder=str(frames["shoulder"]),
        elbow=str(frames["elbow"]),
        wrist=str(frames["wrist"]),
        thumb=frames["thumb"],
        pinky=frames["pinky"],
        rest_posture=rest,
    )
    if name is None:
        return arm
    return Arm(
        arm.model,
        {p: arm.frame_id(p) for p in arm.point_names},
        rest_posture=arm.rest_posture,
        name=name,
    )
