"""The 7-DOF robot arm: augmented position, inverse kinematics, inverse dynamics, torque cost.

Frames and units: the **arm base frame** has its origin at the shoulder frame (at ``q = 0``;
for an arm with a spherical shoulder, where the three shoulder axes intersect) and the axes
of the model's world frame, which for the bundled arms are the torso's: x forward, y left,
z up. Positions are in [m], angles in [rad], torques in [N m], time in [s].

Inverse kinematics: the closed form of Appendix B
(:mod:`pcaimit.robot.inverse_kinematics`) where the shoulder axes meet at the shoulder
frame, else the numeric IK of :mod:`pcaimit.robot.numeric_ik` (:attr:`Arm.ik_method`).

An :class:`Arm` keeps one Pinocchio ``Data`` buffer per thread, so one ``Arm`` may be shared by
the threads of an executor.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property, partial
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pcaimit.bundled_data import bundled_path
from pcaimit.errors import InvalidValueError, NameNotFoundError, ShapeError
from pcaimit.robot.augmented_position import augmented_position
from pcaimit.robot.bundled_arms import bundled_arm
from pcaimit.robot.compiled_kernels import backend
from pcaimit.robot.inverse_dynamics import joint_torques
from pcaimit.robot.inverse_kinematics import (
    ON_AXIS_TOL,
    GeometricIK,
    IKSolution,
    Reach,
    shoulder_offset,
)
from pcaimit.robot.kinematics import ChainGeometry
from pcaimit.robot.numeric_ik import NumericIK
from pcaimit.robot.torque_cost import (
    ChainDynamics,
    TorqueCost,
    torque_cost,
    torque_cost_gradient,
)
from pcaimit.robot.unreachable import unreachable_error
from pcaimit.robot.urdf_loading import N_ARM_JOINTS, load_arm_model
from pcaimit.validation import check_array, check_finite, check_positive

__all__ = ["DEFAULT_URDF", "HRP2_JOINTS", "HRP2_REST_POSTURE", "Arm", "ArmPoints"]

#: The bundled HRP-2-like right arm (``<repo>/data/robots/``).
DEFAULT_URDF = bundled_path("robots", "hrp2_right_arm.urdf")
#: Its joints: shoulder pitch, roll, yaw; elbow pitch; wrist yaw, pitch, roll.
HRP2_JOINTS = bundled_arm("hrp2").joints
#: Rest posture [rad]: arm hanging beside the body, elbow bent 25 deg forward, wrist at 0.
HRP2_REST_POSTURE = bundled_arm("hrp2").rest_posture
_POINTS = ("shoulder", "elbow", "wrist", "thumb", "pinky")


def _check_last(value: Any, name: str, size: int) -> NDArray[np.float64]:
    """``value`` as a float64 array of shape ``(..., size)``."""
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: cannot be read as a numeric array ({exc})") from None
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ShapeError(f"{name}: expected shape (..., {size}), got {arr.shape}")
    return check_finite(arr, name)


@dataclass(frozen=True)
class ArmPoints:
    """Positions of the named points in the arm base frame, each ``(..., 3)`` in [m].

    ``thumb`` and ``pinky`` are ``None`` for an arm loaded without those frames.
    """

    shoulder: NDArray[np.float64]
    elbow: NDArray[np.float64]
    wrist: NDArray[np.float64]
    thumb: NDArray[np.float64] | None
    pinky: NDArray[np.float64] | None


class Arm:
    """A 7-DOF arm over Pinocchio (shoulder 3, elbow 1, wrist 3 revolute joints).

    Build it with :meth:`default` or :meth:`from_urdf`.
    """

    _urdf_path: Path | None = None
    _archive: str | None = None  # the model's serialisation archive, made once
    _digest: str | None = None  # digest(), made once

    def __init__(
        self,
        model: pin.Model,
        frame_ids: dict[str, int],
        *,
        rest_posture: ArrayLike | None = None,
        name: str = "arm",
    ) -> None:
        self._model = model
        self._local = threading.local()  # one Pinocchio data buffer per thread
        self._frame_ids = dict(frame_ids)
        self._name = name
        self._joint_names = tuple(str(n) for n in list(model.names)[1:])
        self._lower = np.array(model.lowerPositionLimit, dtype=np.float64)
        self._upper = np.array(model.upperPositionLimit, dtype=np.float64)
        if rest_posture is None:
            rest = np.clip(np.zeros(N_ARM_JOINTS), self._lower, self._upper)
        else:
            rest = check_array(rest_posture, "rest_posture", (N_ARM_JOINTS,))
        outside = (rest < self._lower) | (rest > self._upper)
        if outside.any():
            i = int(np.argmax(outside))
            raise InvalidValueError(
                f"rest_posture: joint {self._joint_names[i]!r} at {rest[i]:.4f} rad is outside "
                f"[{self._lower[i]:.4f}, {self._upper[i]:.4f}] rad"
            )
        self._rest = rest
        for arr in (self._lower, self._upper, self._rest):
            arr.setflags(write=False)
        self._geometry = ChainGeometry.from_model(model, self._frame_ids)
        serial = list(model.parents) == [0, *range(model.njoints - 1)]
        self._dynamics = ChainDynamics.from_model(model, self._geometry) if serial else None
        self._ik: GeometricIK | NumericIK
        offset, axis = shoulder_offset(self._geometry)
        upper_arm = float(np.linalg.norm(self._geometry.points["elbow"]))
        if offset > 0.5 * upper_arm:
            raise InvalidValueError(
                f"shoulder frame is {offset:.3g} m from the axis of joint "
                f"{self._joint_names[axis]!r}, more than half the upper arm "
                f"({upper_arm:.3g} m from the shoulder frame to the elbow frame); put the "
                "shoulder frame at the shoulder (on or near the three shoulder axes)"
            )
        if offset <= ON_AXIS_TOL:
            self._ik = GeometricIK.build(
                self._geometry, self._lower, self._upper, rest[4:], self._joint_names
            )
        else:  # offset shoulder: the closed form does not apply
            self._ik = NumericIK.build(
                self._geometry, self._lower, self._upper, rest[4:], self._joint_names
            )

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickle by the constructor arguments, the model as its archive (for process pools
        and Dask workers): a process that unpickles the same arm again gets the one it
        built the first time (:func:`arm_from_archive`), not a new one (5-7 ms each, once
        per offspring task of a process pool)."""
        archive = self.model_archive()
        rest = np.array(self._rest)
        return (
            arm_from_archive,
            (archive, dict(self._frame_ids), rest, self._name, self.urdf_path),
        )

    def model_archive(self) -> str:
        """The Pinocchio model's serialisation archive (``pin.Model.saveToString``), made
        on the first call."""
        if self._archive is None:
            self._archive = str(self._model.saveToString())
        return self._archive

    @property
    def urdf_path(self) -> Path | None:
        """The URDF the arm was loaded from (its visual geometry draws it in a viewer), or
        ``None`` for an arm built from a Pinocchio model."""
        return self._urdf_path

    def digest(self) -> str:
        """SHA-256 (hex) of what defines the arm, a key for caching results computed with it.

        Hashes, type-tagged: the Pinocchio model (its serialisation archive: kinematic tree,
        placements, inertias, joint limits), the role -> frame id and frame name table,
        the rest posture (float64 bytes) and the name. Equal arms (built from the same
        model, frames, rest posture and name, in any process, or unpickled) give equal
        digests; changing any of them changes the digest.
        """
        if self._digest is not None:
            return self._digest
        h = hashlib.sha256(b"pcaimit.robot.Arm\0")
        model = self.model_archive().encode()
        h.update(f"model:{len(model)}\0".encode())
        h.update(model)
        for role, fid in sorted(self._frame_ids.items()):
            h.update(f"frame:{role!r}={fid}:{str(self._model.frames[fid].name)!r}\0".encode())
        rest = np.ascontiguousarray(self._rest, dtype="<f8")
        h.update(f"rest:{rest.shape}\0".encode())
        h.update(rest.tobytes())
        h.update(f"name:{self._name!r}\0".encode())
        self._digest = h.hexdigest()
        return self._digest

    def _buffer(self) -> pin.Data:
        """This thread's Pinocchio data (Pinocchio writes its results into it, so threads
        sharing one buffer would overwrite each other's torques)."""
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._local.data = self._model.createData()
        return data

    # ------------------------------------------------------------------ construction
    @classmethod
    def default(cls) -> Arm:
        """The bundled 7-DOF right arm modelled on HRP-2 (``data/robots/``)."""
        return cls.bundled("hrp2")

    @classmethod
    def bundled(cls, name: str) -> Arm:
        """A bundled arm by name (:func:`pcaimit.robot.bundled_arms`: ``hrp2``, ``panda``).

        Its URDF has the frames ``shoulder``, ``elbow``, ``wrist``, ``thumb``, ``pinky``.

        Raises:
            NameNotFoundError: ``name`` is not a bundled arm (lists the valid names).
        """
        entry = bundled_arm(name)
        return cls.from_urdf(
            entry.path,
            joints=entry.joints,
            shoulder="shoulder",
            elbow="elbow",
            wrist="wrist",
            thumb="thumb",
            pinky="pinky",
            rest_posture=entry.rest_posture,
        )

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        *,
        joints: Sequence[str],
        shoulder: str,
        elbow: str,
        wrist: str,
        thumb: str | None = None,
        pinky: str | None = None,
        rest_posture: ArrayLike | None = None,
    ) -> Arm:
        """Load a 7-DOF arm from a URDF; every other joint is locked at its neutral value.

        Args:
            path: URDF file.
            joints: the 7 revolute arm joints from the shoulder to the wrist.
            shoulder: frame at the shoulder centre (on all three shoulder axes).
            elbow: frame on the elbow axis.
            wrist: frame at the wrist centre.
            thumb, pinky: optional frames on the hand (retargeting, Eq. A.2).
            rest_posture: shape ``(7,)`` in [rad], within the limits; default: zeros
                clipped into the limits.

        Raises:
            NameNotFoundError: a misspelt joint or frame (lists the valid names).
            InvalidValueError: unreadable file, wrong joint types, or an arm the geometric
                IK cannot handle (the message says which condition failed).
        """
        frames = {"shoulder": shoulder, "elbow": elbow, "wrist": wrist}
        if thumb is not None:
            frames["thumb"] = thumb
        if pinky is not None:
            frames["pinky"] = pinky
        model, frame_ids = load_arm_model(path, joints, frames)
        arm = cls(model, frame_ids, rest_posture=rest_posture, name=Path(path).stem)
        arm._urdf_path = Path(path).resolve()
        return arm

    # ------------------------------------------------------------------ properties
    @property
    def model(self) -> pin.Model:
        """The reduced Pinocchio model (joints 1..7 are the arm joints)."""
        return self._model

    @property
    def name(self) -> str:
        """Name of the arm (the URDF file stem)."""
        return self._name

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The 7 joint names, shoulder to wrist."""
        return self._joint_names

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower joint limits, shape ``(7,)`` in [rad] (read-only)."""
        return self._lower

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper joint limits, shape ``(7,)`` in [rad] (read-only)."""
        return self._upper

    @property
    def rest_posture(self) -> NDArray[np.float64]:
        """The common start posture of all motions, shape ``(7,)`` in [rad] (read-only)."""
        return self._rest

    @property
    def reach(self) -> Reach:
        """``Reach(r_min, r_max)``: shoulder-wrist distances [m] the elbow's range allows."""
        return self._ik.reach

    @property
    def ik_method(self) -> Literal["analytic", "numeric"]:
        """Which IK :meth:`ik` uses: the closed form (Appendix B) or the numeric one."""
        return "analytic" if isinstance(self._ik, GeometricIK) else "numeric"

    def frame_id(self, point: str) -> int:
        """Pinocchio frame id in :attr:`model` of a named point (:attr:`point_names`)."""
        return self._point_id(point)

    @property
    def point_names(self) -> tuple[str, ...]:
        """Names of the points :meth:`position` accepts."""
        return tuple(p for p in _POINTS if p in self._frame_ids)

    # ------------------------------------------------------------------ kinematics
    def _check_q(self, q: ArrayLike) -> NDArray[np.float64]:
        return _check_last(q, "q", N_ARM_JOINTS)

    def _point_id(self, point: str) -> int:
        if point not in self._frame_ids:
            raise NameNotFoundError("point", point, self.point_names, where=f"arm {self._name!r}")
        return self._frame_ids[point]

    def position(self, q: ArrayLike, point: str) -> NDArray[np.float64]:
        """Forward kinematics of one named point.

        Args:
            q: joint angles, shape ``(..., 7)`` in [rad].
            point: one of :attr:`point_names`.

        Returns:
            shape ``(..., 3)`` in [m], in the arm base frame.
        """
        self._point_id(point)
        q = self._check_q(q)
        geometry = self._geometry
        pose = geometry.pose(q, geometry.parents[point] + 1)
        return geometry.position(pose, point)

    def positions(self, q: ArrayLike) -> ArmPoints:
        """Forward kinematics of all named points, each ``(..., 3)`` in [m]."""
        q = self._check_q(q)
        geometry = self._geometry
        pose = geometry.pose(q)
        found = {p: geometry.position(pose, p) for p in self.point_names}
        return ArmPoints(
            shoulder=found["shoulder"],
            elbow=found["elbow"],
            wrist=found["wrist"],
            thumb=found.get("thumb"),
            pinky=found.get("pinky"),
        )

    @property
    def geometry(self) -> ChainGeometry:
        """Screw axes and named points of the chain (vectorised kinematics)."""
        return self._geometry

    def _augmented(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return augmented_position(self._geometry, q, self._ik.bend_sign)

    def augmented(self, q: ArrayLike) -> NDArray[np.float64]:
        """Augmented position ``p = [x, y, z, q_E]`` (Eq. 2.4) of joint angles.

        Args:
            q: joint angles, shape ``(..., 7)`` in [rad].

        Returns:
            shape ``(..., 4)``: wrist centre in [m] in the arm base frame and the elbow
            elevation angle ``q_E`` in [rad] (:mod:`pcaimit.robot.elbow_elevation`; a
            straight arm uses the bending direction of the elbow, a vertical
            shoulder-wrist line the forward axis).
        """
        return self._augmented(self._check_q(q))

    def elbow_elevation(self, q: ArrayLike) -> NDArray[np.float64]:
        """Elbow elevation angle ``q_E`` in [rad] of joint angles ``(..., 7)``."""
        return self.augmented(q)[..., 3]

    def jacobian(self, q: ArrayLike, point: str) -> NDArray[np.float64]:
        """Position Jacobian of a named point (Pinocchio, ``LOCAL_WORLD_ALIGNED``).

        Args:
            q: joint angles, shape ``(..., 7)`` in [rad].
            point: one of :attr:`point_names`.

        Returns:
            ``d position / d q``, shape ``(..., 3, 7)`` in [m/rad], base-frame axes.
        """
        fid = self._point_id(point)
        q = self._check_q(q)
        flat = q.reshape(-1, N_ARM_JOINTS)
        out = np.empty((flat.shape[0], 3, N_ARM_JOINTS))
        for i, qi in enumerate(flat):
            jac = pin.computeFrameJacobian(
                self._model, self._buffer(), qi, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            out[i] = jac[:3]
        return out.reshape(*q.shape[:-1], 3, N_ARM_JOINTS)

    # ------------------------------------------------------------------ inverse kinematics
    def _solve(
        self, p: ArrayLike, q_ref: ArrayLike | None, continuous: bool
    ) -> tuple[NDArray[np.float64], IKSolution]:
        p = _check_last(p, "p", 4)
        if q_ref is None:
            ref = self._rest
        else:
            ref = _check_last(q_ref, "q_ref", N_ARM_JOINTS)
            if ref.shape not in ((N_ARM_JOINTS,), (*p.shape[:-1], N_ARM_JOINTS)):
                raise ShapeError(
                    f"q_ref: expected shape (7,) or {(*p.shape[:-1], N_ARM_JOINTS)}, "
                    f"got {ref.shape}"
                )
        steps = 1 if p.ndim == 1 else p.shape[-2]
        p3 = p.reshape(-1, steps, 4)
        ref3 = ref if ref.ndim == 1 else ref.reshape(-1, steps, N_ARM_JOINTS)
        return p, self._ik.solve(p3, ref3, continuous=continuous)

    def ik(
        self, p: ArrayLike, q_ref: ArrayLike | None = None, *, continuous: bool = True
    ) -> NDArray[np.float64]:
        """Inverse kinematics of augmented positions (Appendix B, or numeric: :attr:`ik_method`).

        Args:
            p: ``[x, y, z, q_E]``, shape ``(..., 4)`` in [m] and [rad]; with two or more
                axes the second-to-last is time (``(n_steps, 4)``, ``(n_demos, n_steps, 4)``).
            q_ref: reference posture in [rad] for the branch choice: ``(7,)`` (the first
                frame takes the branch nearest to it, later frames the continuous branch)
                or ``(..., 7)`` like ``p`` (each frame nearest to its own reference);
                default :attr:`rest_posture`.
            continuous: follow the branch along the time axis (set ``False`` for a batch
                of unrelated targets).

        Returns:
            joint angles, shape ``(..., 7)`` in [rad], within the joint limits; the wrist
            joints are held at their :attr:`rest_posture` values. No targets (``(0, 4)``,
            ``(n, 0, 4)``) give an empty result of that shape (``(0, 7)``, ``(n, 0, 7)``).

        Raises:
            UnreachableTargetError: some target is too far, too close or needs a joint
                beyond its limit; ``frames`` and ``reasons`` list every such frame.
        """
        if np.shape(p)[:-1] and 0 in np.shape(p)[:-1]:
            p = _check_last(p, "p", 4)
            return np.empty((*p.shape[:-1], N_ARM_JOINTS))
        p, sol = self._solve(p, q_ref, continuous)
        if not sol.ok.all():
            raise unreachable_error(p, sol, self._joint_names, self._lower, self._upper, self.reach)
        return sol.q.reshape(*p.shape[:-1], N_ARM_JOINTS)

    def ik_or_none(
        self, p: ArrayLike, q_ref: ArrayLike | None = None, *, continuous: bool = True
    ) -> NDArray[np.float64] | None:
        """:meth:`ik`, but ``None`` instead of raising when some target is unreachable
        (for callers that only need to know, e.g. an optimiser's trial points: building
        the error's per-frame reasons costs about as much as the IK)."""
        p, sol = self._solve(p, q_ref, continuous)
        if not sol.ok.all():
            return None
        return sol.q.reshape(*p.shape[:-1], N_ARM_JOINTS)

    def compiled_trajectory_ik(
        self,
    ) -> Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.bool_]]] | None:
        """The compiled IK of one trajectory from :attr:`rest_posture`, for a hot path that
        builds its input itself (online generation); ``None`` when the compiled kernel is
        not in use (numeric IK, ``PCAIMIT_KERNELS=numpy``, no numba): then use :meth:`ik`.

        The callable takes ``p`` ``[x, y, z, q_E]``, a float64 array ``(n_steps, 4)`` in
        [m] and [rad] (``(1, 4)`` for one target), and returns the joint angles
        ``(n_steps, 7)`` in [rad] that :meth:`ik` gives (bit for bit; meaningless where
        unreachable) and which frames are reachable, ``(n_steps,)`` (:meth:`reachable`)
        (:meth:`~pcaimit.robot.inverse_kinematics.GeometricIK.solve_trajectory_compiled`).
        """
        if not isinstance(self._ik, GeometricIK) or backend() != "numba":
            return None
        return self._trajectory_ik

    def compiled_ik_arguments(self) -> tuple[NDArray[np.float64], tuple[Any, ...]] | None:
        """What a compiled caller passes to :func:`pcaimit.robot.ik_kernels.geometric_ik`
        itself (online generation's kernel, :mod:`pcaimit.database.online_kernel`): the
        reference posture :attr:`rest_posture` as a ``(1, 7)`` array in [rad] and the
        arm's constants (the arguments after ``per_frame``); ``None`` when the compiled
        kernel is not in use (as :meth:`compiled_trajectory_ik`). Read-only by contract.
        """
        if self.compiled_trajectory_ik() is None:
            return None
        assert isinstance(self._ik, GeometricIK)
        return self._reference, self._ik.kernel_constants

    def compiled_objective_arguments(
        self,
    ) -> tuple[NDArray[np.float64], tuple[Any, ...], tuple[Any, ...], tuple[Any, ...]] | None:
        """What the compiled objective of the evolution
        (:func:`pcaimit.evolution.offspring_kernels.offspring_cost_gradient`) passes to the
        compiled IK, inverse augmented Jacobian and torque cost: the reference posture and
        IK constants (:meth:`compiled_ik_arguments`), the arguments of
        :func:`pcaimit.robot.ik_kernels.inverse_augmented_jacobian_kernel` after ``q``, and
        those of :func:`pcaimit.robot.torque_cost_kernel.cost_gradient` after
        ``(q, dt, weights)``. ``None`` when a step is not compiled: the compiled kernels are
        not in use (numeric IK, ``PCAIMIT_KERNELS=numpy``, no numba), the shoulder is
        carried by a joint, or the joints are not one serial chain. Read-only by contract.
        """
        arguments = self._objective_arguments
        if arguments is None or backend() != "numba":
            return None
        return arguments

    @cached_property
    def _objective_arguments(
        self,
    ) -> tuple[NDArray[np.float64], tuple[Any, ...], tuple[Any, ...], tuple[Any, ...]] | None:
        geo, dyn = self._geometry, self._dynamics
        if not isinstance(self._ik, GeometricIK) or dyn is None or geo.parents["shoulder"] >= 0:
            return None
        jacobian = geo.jacobian_kernel_arguments()
        dynamics = (
            dyn.axes,
            dyn.origins,
            dyn.mass,
            dyn.com,
            dyn.inertia,
            dyn.gravity,
            dyn.armature,
        )
        return self._reference, self._ik.kernel_constants, jacobian, dynamics

    @cached_property
    def _trajectory_ik(
        self,
    ) -> Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.bool_]]]:
        assert isinstance(self._ik, GeometricIK)
        return partial(self._ik.solve_trajectory_compiled, self._reference)

    @cached_property
    def _reference(self) -> NDArray[np.float64]:
        """:attr:`rest_posture` as the compiled IK's writable ``(1, 7)`` reference."""
        return np.array(self._rest).reshape(1, 7)

    def reachable(
        self, p: ArrayLike, q_ref: ArrayLike | None = None, *, continuous: bool = True
    ) -> NDArray[np.bool_]:
        """Which targets :meth:`ik` can reach within the limits, shape ``p.shape[:-1]``
        (empty for no targets)."""
        if np.shape(p)[:-1] and 0 in np.shape(p)[:-1]:
            return np.empty(_check_last(p, "p", 4).shape[:-1], dtype=bool)
        p, sol = self._solve(p, q_ref, continuous)
        return sol.ok.reshape(p.shape[:-1])

    # ------------------------------------------------------------------ dynamics
    def _check_trajectory(self, q: ArrayLike, dt: float) -> tuple[NDArray[np.float64], float]:
        arr = check_array(q, "Q", (None, N_ARM_JOINTS))
        if arr.shape[0] < 3:
            raise ShapeError(f"Q: expected at least 3 samples (n_steps, 7), got {arr.shape}")
        return arr, check_positive(dt, "dt")

    def torques(self, q: ArrayLike, dt: float) -> NDArray[np.float64]:
        """Joint torques along a trajectory, Eq. 3.3 (RNEA; velocities by pcaimit.derivative).

        Args:
            q: joint trajectory ``Q``, shape ``(n_steps, 7)`` in [rad], ``n_steps >= 3``.
            dt: sampling period in [s].

        Returns:
            ``tau``, shape ``(n_steps, 7)`` in [N m].
        """
        arr, dt = self._check_trajectory(q, dt)
        return joint_torques(self._model, self._buffer(), arr, dt, dynamics=self._dynamics)

    def torque_cost(self, q: ArrayLike, dt: float) -> float:
        """``f = 1/2 integral ||tau||^2 dt`` (Eq. 3.4), trapezoidal rule, in [N^2 m^2 s].

        Args:
            q: joint trajectory ``Q``, shape ``(n_steps, 7)`` in [rad], ``n_steps >= 3``.
            dt: sampling period in [s].
        """
        arr, dt = self._check_trajectory(q, dt)
        tau = joint_torques(self._model, self._buffer(), arr, dt, dynamics=self._dynamics)
        return torque_cost(tau, dt)

    def torque_cost_gradient(self, q: ArrayLike, dt: float) -> TorqueCost:
        """Eq. 3.4 with its exact gradient ``df/dQ`` (the compiled adjoint of
        :mod:`pcaimit.robot.torque_cost_kernel`, or Pinocchio's ``computeRNEADerivatives``
        with ``PCAIMIT_KERNELS=numpy``).

        Args:
            q: joint trajectory ``Q``, shape ``(n_steps, 7)`` in [rad], ``n_steps >= 3``.
            dt: sampling period in [s].

        Returns:
            :class:`~pcaimit.robot.torque_cost.TorqueCost`: value, gradient
            ``(n_steps, 7)``, torques ``(n_steps, 7)``.
        """
        arr, dt = self._check_trajectory(q, dt)
        return torque_cost_gradient(self._model, self._buffer(), arr, dt, dynamics=self._dynamics)

    def __repr__(self) -> str:
        return f"Arm({self._name!r}, joints={list(self._joint_names)!r})"


#: Arms :func:`arm_from_archive` built in this process, newest last (at most 8).
_REBUILT: OrderedDict[tuple[Any, ...], Arm] = OrderedDict()
_REBUILT_LOCK = threading.Lock()
_REBUILT_MAX = 8


def arm_from_archive(
    archive: str,
    frame_ids: dict[str, int],
    rest: ArrayLike,
    name: str,
    urdf_path: Path | None = None,
) -> Arm:
    """The arm of a model archive (:meth:`Arm.model_archive`), frame table, rest posture
    ``(7,)`` [rad] and name: the inverse of pickling an :class:`Arm`.

    The same arguments in the same process give the same (immutable, thread-safe) object:
    the first call builds it, later ones find it among the last 8 built.

    Raises:
        RuntimeError: ``archive`` is not a Pinocchio model archive (Boost's error).
        InvalidValueError: what the :class:`Arm` constructor raises.
    """
    rest_arr = np.array(rest, dtype=np.float64)
    key = (
        archive,
        tuple(sorted(frame_ids.items())),
        rest_arr.tobytes(),
        name,
        None if urdf_path is None else str(urdf_path),
    )
    with _REBUILT_LOCK:
        arm = _REBUILT.get(key)
        if arm is not None:
            _REBUILT.move_to_end(key)
            return arm
    model = pin.Model()
    model.loadFromString(archive)
    arm = _rebuild_arm(model, frame_ids, rest_arr, name, urdf_path)
    arm._archive = archive
    with _REBUILT_LOCK:
        arm = _REBUILT.setdefault(key, arm)
        while len(_REBUILT) > _REBUILT_MAX:
            _REBUILT.popitem(last=False)
    return arm


def _rebuild_arm(
    model: pin.Model,
    frame_ids: dict[str, int],
    rest: NDArray[np.float64],
    name: str,
    urdf_path: Path | None = None,
) -> Arm:
    """Inverse of :meth:`Arm.__reduce__`."""
    arm = Arm(model, frame_ids, rest_posture=rest, name=name)
    arm._urdf_path = urdf_path
    return arm
