"""Load a 7-DOF arm out of a URDF: name checks, joint locking, chain checks.

Pinocchio returns an out-of-range id for a misspelt joint or frame name instead of raising,
so every name is checked with ``existJointName``/``existFrame`` first and a misspelt one
raises :class:`~pcaimit.errors.NameNotFoundError` listing the valid names. Every joint that
is not one of the seven arm joints is locked at the model's neutral configuration with
``pin.buildReducedModel``, so a whole humanoid URDF can be loaded as just its arm.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from pcaimit.errors import InvalidValueError, NameNotFoundError

__all__ = ["N_ARM_JOINTS", "ArmModel", "check_frame_name", "check_joint_name", "load_arm_model"]

#: Shoulder pitch, roll, yaw; elbow; wrist yaw, pitch, roll.
N_ARM_JOINTS = 7


class ArmModel(NamedTuple):
    """The Pinocchio model of an arm and where its named points are.

    Attributes:
        model: reduced fixed-base model whose joints 1..7 are the arm joints, in order.
        frame_ids: role (``"shoulder"``, ``"elbow"``, ...) -> frame id in ``model``.
    """

    model: pin.Model
    frame_ids: dict[str, int]


def _valid_joint_names(model: pin.Model) -> list[str]:
    return sorted(str(name) for name in list(model.names)[1:])


def _valid_frame_names(model: pin.Model) -> list[str]:
    return sorted({str(frame.name) for frame in model.frames})


def check_joint_name(model: pin.Model, name: str, what: str = "joint") -> int:
    """Return the Pinocchio id of joint ``name`` or raise, listing the valid names.

    Raises:
        NameNotFoundError: ``name`` is not a joint of ``model``.
    """
    if not model.existJointName(name):
        raise NameNotFoundError(what, name, _valid_joint_names(model), where="the model")
    return int(model.getJointId(name))


def check_frame_name(model: pin.Model, name: str, what: str = "frame") -> int:
    """Return the Pinocchio id of frame ``name`` or raise, listing the valid names.

    Raises:
        NameNotFoundError: ``name`` is not a frame of ``model``.
    """
    if not model.existFrame(name):
        kind = what if what == "frame" else f"{what} frame"
        raise NameNotFoundError(kind, name, _valid_frame_names(model), where="the model")
    return int(model.getFrameId(name))


def load_arm_model(
    path: str | Path,
    joints: Sequence[str],
    frames: Mapping[str, str],
) -> ArmModel:
    """Build the Pinocchio model of a 7-DOF arm from a URDF file.

    Args:
        path: URDF file.
        joints: the seven revolute arm joints, from the shoulder to the wrist (shoulder
            pitch, roll, yaw; elbow; wrist yaw, pitch, roll or the arm's equivalents).
        frames: role -> frame name, e.g. ``{"shoulder": "r_shoulder", ...}``.

    Returns:
        ``ArmModel(model, frame_ids)``: the reduced fixed-base model whose joints 1..7 are the arm
        joints in the given order, and role -> frame id in that model.

    Raises:
        InvalidValueError: unreadable file, not 7 joints, a non-revolute joint, or joints
            that are not a serial chain in the given order.
        NameNotFoundError: a misspelt joint or frame name (the message lists valid names).
    """
    path = Path(path)
    if not path.is_file():
        raise InvalidValueError(f"urdf: no such file: {path}")
    try:
        full = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise InvalidValueError(f"urdf: cannot build a model from {path}: {exc}") from None
    joints = list(joints)
    if len(joints) != N_ARM_JOINTS or len(set(joints)) != N_ARM_JOINTS:
        raise InvalidValueError(
            f"joints: expected {N_ARM_JOINTS} distinct joint names (shoulder to wrist), "
            f"got {joints!r}"
        )
    arm_ids = [check_joint_name(full, name) for name in joints]
    for name, jid in zip(joints, arm_ids, strict=True):
        joint = full.joints[jid]
        if joint.nq != 1 or joint.nv != 1 or not joint.shortname().startswith("JointModelR"):
            raise InvalidValueError(
                f"joint {name!r}: expected a revolute joint with limits, got "
                f"{joint.shortname()} (nq={joint.nq})"
            )
    for role, name in frames.items():
        check_frame_name(full, name, role)
    lock = [jid for jid in range(1, full.njoints) if jid not in arm_ids]
    model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
    names = [str(n) for n in list(model.names)[1:]]
    parents = [int(model.parents[i]) for i in range(1, model.njoints)]
    if names != joints or parents != list(range(N_ARM_JOINTS)):
        raise InvalidValueError(
            f"joints: {joints!r} must form one serial chain in this order from the base; "
            f"the model orders them {names!r} with parents {parents!r}"
        )
    frame_ids = {role: int(model.getFrameId(name)) for role, name in frames.items()}
    lower = np.asarray(model.lowerPositionLimit, dtype=float)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise InvalidValueError(
            f"joints: every arm joint needs finite limits lower < upper, got lower={lower}, "
            f"upper={upper}"
        )
    return ArmModel(model, frame_ids)
