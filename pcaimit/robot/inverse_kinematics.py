"""Geometric inverse kinematics from the augmented position ``(x, y, z, q_E)`` (Appendix B).

For a shoulder with three intersecting axes, a revolute elbow and a wrist:

1. **Elbow** (Eq. B.1, generalised to elbow offsets): with the elbow axis ``a`` through the
   elbow point ``e``, ``v_s = s - e`` and ``v_w = w - e`` (wrist joints held), the
   shoulder-wrist distance satisfies ``R^2 = K - C cos(q_3 - phi)``, so
   ``q_3 = phi +- acos((K - R^2) / C)``. For HRP-2 (no offsets) this is
   ``q_3 = -(pi - acos((L_u^2 + L_l^2 - R^2) / (2 L_u L_l)))``, Eq. B.1 with the robot's sign.
2. **Elbow on its circle**: the elbow direction normal to the shoulder-wrist line follows
   from ``q_E`` (:func:`~pcaimit.robot.elbow_elevation.elbow_direction`).
3. **Shoulder** (Eq. B.2-B.3, generalised): the upper-arm rotation maps the body-frame pair
   (shoulder-wrist direction, elbow direction) onto the world pair; it is split into the
   three shoulder angles with Paden-Kahan subproblems 2 and 1 (two branches).
4. **Wrist**: the wrist joints are held at the arm's rest values (the hand orientation is
   not constrained by the case studies; docs/method.md leaves the choice to us).

Branches: the elbow branch keeps the bending side of the reference posture; the shoulder
branch is the one closest to the reference at the first frame and then the continuous
one along the time axis (second-to-last axis of ``p``), switching only where the
continuous branch leaves the joint limits and the other one does not.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError, ShapeError
from pcaimit.robot import paden_kahan as pk
from pcaimit.robot.compiled_kernels import Backend, backend, kernels
from pcaimit.robot.elbow_elevation import STRAIGHT_TOL, VERTICAL_TOL
from pcaimit.robot.kinematics import ChainGeometry
from pcaimit.robot.rotations import axis_angle_matrix
from pcaimit.validation import check_finite

__all__ = [
    "JOINT_LIMIT",
    "NOT_CONVERGED",
    "OK",
    "TOO_CLOSE",
    "TOO_FAR",
    "GeometricIK",
    "IKSolution",
    "Reach",
    "shoulder_offset",
]

OK, TOO_FAR, TOO_CLOSE, JOINT_LIMIT, NOT_CONVERGED = 0, 1, 2, 3, 4
#: Tolerance [rad] on joint limits and [m] on the reach before a target is refused.
LIMIT_TOL = 1e-10
#: Distance [m] from an axis below which a point counts as on it.
ON_AXIS_TOL = 1e-9
_TWO_PI = 2.0 * np.pi


class Reach(NamedTuple):
    """Smallest and largest shoulder-wrist distance the elbow's range allows, in [m]."""

    r_min: float
    r_max: float


@dataclass(frozen=True)
class IKSolution:
    """Joint angles and per-target status of a geometric IK solve.

    Attributes:
        q: joint angles in [rad], shape ``(..., 7)`` (meaningless where not ``ok``).
        ok: reachable within the joint limits, shape ``(...)``.
        code: ``OK``, ``TOO_FAR``, ``TOO_CLOSE``, ``JOINT_LIMIT`` or (numeric IK only)
            ``NOT_CONVERGED``, shape ``(...)``.
        joint: index of the violated joint for ``JOINT_LIMIT``, else -1, shape ``(...)``.
        value: the shoulder-wrist distance [m] (reach failures), the angle the violated
            joint would need [rad] or the final residual (no convergence), shape ``(...)``.
    """

    q: NDArray[np.float64]
    ok: NDArray[np.bool_]
    code: NDArray[np.int64]
    joint: NDArray[np.int64]
    value: NDArray[np.float64]


def _wrap_into(
    q: NDArray[np.float64], lower: NDArray[np.float64] | float, upper: NDArray[np.float64] | float
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """Shift angles in ``(-2 pi, 2 pi]`` by one turn into ``[lower, upper]`` where possible.

    An angle below ``lower`` is shifted by ``+2 pi``, one above ``upper`` by ``-2 pi``
    (enough for every limit inside ``[-2 pi, 2 pi]``, checked when the arm is built).

    Returns:
        ``(clipped, ok, shifted)``: the angles clipped into the limits (exact where ``ok``,
        i.e. within ``LIMIT_TOL`` of the range) and the shifted angles before clipping.
    """
    w = q + _TWO_PI * (q < lower - LIMIT_TOL)
    w = w - _TWO_PI * (w > upper + LIMIT_TOL)
    ok = (w >= lower - LIMIT_TOL) & (w <= upper + LIMIT_TOL)
    clipped = np.minimum(np.maximum(w, lower), upper)
    if not ok.all():  # report the representative closest to the range
        w = np.where(np.abs(w - clipped) <= np.abs(q - np.clip(q, lower, upper)), w, q)
    return clipped, ok, w


def _distance_to_line(
    x: NDArray[np.float64], c: NDArray[np.float64], b: NDArray[np.float64]
) -> float:
    r = x - c
    return float(np.linalg.norm(r - (r @ b) * b))


def shoulder_offset(geometry: ChainGeometry) -> tuple[float, int]:
    """Largest distance [m] of the shoulder point from a shoulder axis, and that joint.

    The closed form applies where it is at most ``ON_AXIS_TOL`` (the three shoulder axes
    meet at the shoulder point); elsewhere :class:`pcaimit.robot.numeric_ik.NumericIK`.
    """
    origin = np.zeros(3)
    dists = [_distance_to_line(origin, geometry.origins[i], geometry.axes[i]) for i in range(3)]
    i = int(np.argmax(dists))
    return float(dists[i]), i


def _writable_c(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a`` if it is a writable C-contiguous float64 array, else such a copy."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


@dataclass(frozen=True)
class GeometricIK:
    """Constants of the closed-form IK of one arm (all in the arm base frame at ``q = 0``).

    Attributes:
        axes: joint axes ``b_i``, shape ``(7, 3)``.
        elbow: elbow point ``e`` (on the elbow axis) in [m], shape ``(3,)``.
        wrist_offset: ``v_w = w - e`` at ``q_0..3 = 0`` with the wrist held, in [m].
        lower, upper: joint limits in [rad], shape ``(7,)``.
        wrist_angles: held wrist joint angles in [rad], shape ``(3,)``.
        k, c, phi: ``R^2 = k - c cos(q_3 - phi)`` [m^2], [m^2], [rad].
        reach: ``(R_min, R_max)`` in [m] over the elbow's range.
        bend_sign: sign of ``d . (a x n)`` on the elbow's range (straight-arm fallback).
        x_perp: a unit vector normal to the shoulder yaw axis ``b_2``.
    """

    axes: NDArray[np.float64]
    elbow: NDArray[np.float64]
    wrist_offset: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    wrist_angles: NDArray[np.float64]
    k: float
    c: float
    phi: float
    reach: Reach
    bend_sign: float
    x_perp: NDArray[np.float64]

    @classmethod
    def build(
        cls,
        geometry: ChainGeometry,
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        wrist_angles: NDArray[np.float64],
        joint_names: tuple[str, ...],
    ) -> GeometricIK:
        """Check the arm's structure and precompute the constants.

        Raises:
            InvalidValueError: the shoulder frame is off a shoulder axis, the elbow frame
                is off the elbow axis, two consecutive shoulder axes are parallel, or the
                wrist lies on the elbow axis.
        """
        b, c0 = geometry.axes, geometry.origins
        if np.any(lower < -_TWO_PI) or np.any(upper > _TWO_PI):
            raise InvalidValueError(
                f"joint limits must lie within [-2 pi, 2 pi], got lower={lower}, upper={upper}"
            )
        for i in range(3):
            dist = _distance_to_line(np.zeros(3), c0[i], b[i])
            if dist > ON_AXIS_TOL:
                raise InvalidValueError(
                    f"shoulder frame is {dist:.3g} m from the axis of joint "
                    f"{joint_names[i]!r}; the geometric IK needs the three shoulder axes to "
                    "intersect at the shoulder frame"
                )
        for i in range(2):
            if np.linalg.norm(np.cross(b[i], b[i + 1])) < 1e-6:
                raise InvalidValueError(
                    f"joints {joint_names[i]!r} and {joint_names[i + 1]!r} have parallel axes"
                )
        elbow = np.array(geometry.points["elbow"])
        dist = _distance_to_line(elbow, c0[3], b[3])
        if dist > ON_AXIS_TOL:
            raise InvalidValueError(
                f"elbow frame is {dist:.3g} m from the axis of joint {joint_names[3]!r}; "
                "put the elbow frame on the elbow axis"
            )
        q_held = np.concatenate([np.zeros(4), wrist_angles])
        wrist = geometry.position(geometry.pose(q_held), "wrist")
        a, v_s, v_w = b[3], -elbow, wrist - elbow
        k = float(v_w @ v_w + v_s @ v_s - 2.0 * (a @ v_s) * (a @ v_w))
        ca = 2.0 * float(v_s @ v_w - (a @ v_s) * (a @ v_w))
        cb = 2.0 * float(v_s @ np.cross(a, v_w))
        c = float(np.hypot(ca, cb))
        if c < 1e-9:
            raise InvalidValueError(
                "the wrist or shoulder lies on the elbow axis: the elbow cannot change the "
                "shoulder-wrist distance"
            )
        phi = float(np.arctan2(cb, ca))
        lo3, hi3 = float(lower[3]), float(upper[3])
        thetas = [lo3, hi3] + [
            phi + m * np.pi for m in range(-6, 7) if lo3 <= phi + m * np.pi <= hi3
        ]
        r2 = [k - c * np.cos(t - phi) for t in thetas]
        reach = Reach(float(np.sqrt(max(min(r2), 0.0))), float(np.sqrt(max(r2))))
        mid = 0.5 * (lo3 + hi3)
        w_mid = elbow + axis_angle_matrix(a, np.array(mid)) @ v_w
        n_mid = w_mid / np.linalg.norm(w_mid)
        d_mid = elbow - (elbow @ n_mid) * n_mid
        bend_sign = 1.0 if float(d_mid @ np.cross(a, n_mid)) >= 0.0 else -1.0
        x_perp = np.cross(b[2], [1.0, 0.0, 0.0])
        if np.linalg.norm(x_perp) < 0.1:
            x_perp = np.cross(b[2], [0.0, 1.0, 0.0])
        x_perp /= np.linalg.norm(x_perp)
        arrays = [np.array(x, dtype=float) for x in (b, elbow, v_w, lower, upper, wrist_angles)]
        for x in [*arrays, x_perp]:
            x.setflags(write=False)
        return cls(
            axes=arrays[0],
            elbow=arrays[1],
            wrist_offset=arrays[2],
            lower=arrays[3],
            upper=arrays[4],
            wrist_angles=arrays[5],
            k=k,
            c=c,
            phi=phi,
            reach=reach,
            bend_sign=bend_sign,
            x_perp=x_perp,
        )

    def solve(
        self,
        p: NDArray[np.float64],
        q_ref: NDArray[np.float64],
        *,
        continuous: bool,
        implementation: Backend | None = None,
    ) -> IKSolution:
        """Closed-form IK of augmented positions (see the module docstring).

        Args:
            p: ``(x, y, z, q_E)`` in [m] and [rad], shape ``(n_batch, n_steps, 4)``.
            q_ref: reference posture in [rad], shape ``(7,)`` (first frame, then
                continuity) or ``(n_batch, n_steps, 7)`` (per frame, no continuity).
            continuous: follow the shoulder branch along ``n_steps``.
            implementation: ``"numba"`` (the compiled kernel of
                :mod:`pcaimit.robot.ik_kernels`) or ``"numpy"`` (vectorised); default
                :func:`pcaimit.robot.compiled_kernels.backend`.

        Returns:
            :class:`IKSolution` with arrays of shape ``(n_batch, n_steps, ...)``.
        """
        if (implementation or backend()) == "numba":
            return self._solve_compiled(p, q_ref, continuous)
        return self._solve_numpy(p, q_ref, continuous)

    def _solve_compiled(
        self, p: NDArray[np.float64], q_ref: NDArray[np.float64], continuous: bool
    ) -> IKSolution:
        """:meth:`solve` by the compiled kernel (numba must be importable)."""
        module = kernels()
        if module is None:
            raise InvalidValueError("implementation='numba': numba is not installed")
        n_batch, n_steps = p.shape[:2]
        per_frame = q_ref.ndim == 3
        # writable C float64 arrays (numba compiles read-only arrays as another type)
        q, code, joint, value = module.geometric_ik(
            _writable_c(p).reshape(-1, 4),
            _writable_c(q_ref).reshape(-1, 7),
            n_batch,
            n_steps,
            continuous,
            per_frame,
            *self.kernel_constants,
        )
        shape = (n_batch, n_steps)
        code = code.reshape(shape)
        return IKSolution(
            q=q.reshape(n_batch, n_steps, 7),
            ok=code == OK,
            code=code,
            joint=joint.reshape(shape),
            value=value.reshape(shape),
        )

    def solve_trajectory_compiled(
        self, q_ref: NDArray[np.float64], p: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """:meth:`solve` of one trajectory by the compiled kernel, for a hot path (online
        generation, the evolution's objective): the same numbers, without the general
        call's reshaping and :class:`IKSolution`.

        Args:
            q_ref: reference posture, a writable C-contiguous float64 array ``(1, 7)`` in
                [rad] (the first frame takes the branch nearest to it, later frames the
                continuous branch); not checked.
            p: ``(x, y, z, q_E)``, a float64 array ``(n_steps, 4)`` in [m] and [rad]
                (copied only if it is not writable and C-contiguous).

        Returns:
            joint angles ``(n_steps, 7)`` in [rad] (meaningless where unreachable), and
            which frames are reachable within the limits, ``(n_steps,)`` (``IKSolution.ok``).

        Raises:
            ShapeError: ``p`` is not a float64 ``(n_steps, 4)`` array.
            InvalidValueError: NaN or inf in ``p`` (named as :meth:`Arm.ik` names it).
        """
        module = kernels()
        if module is None:
            raise InvalidValueError("solve_trajectory_compiled: numba is not installed")
        if p.dtype != np.float64 or p.ndim != 2 or p.shape[1] != 4:
            raise ShapeError(f"p: expected a float64 array (n_steps, 4), got {p.dtype} {p.shape}")
        p = check_finite(_writable_c(p), "p")
        q, code, _, _ = module.geometric_ik(
            p, q_ref, 1, p.shape[0], True, False, *self.kernel_constants
        )
        return q, code == OK

    @cached_property
    def _straight_tol(self) -> float:
        """Below this ``|d|`` [m] the arm counts as straight (``STRAIGHT_TOL * |elbow|``)."""
        return STRAIGHT_TOL * float(np.linalg.norm(self.elbow))

    @cached_property
    def kernel_constants(self) -> tuple[Any, ...]:
        """The arm's arguments of :func:`pcaimit.robot.ik_kernels.geometric_ik` after
        ``per_frame``, made once (their tuple costs as much as the kernel on a single
        target)."""
        return (
            _writable_c(self.axes),
            _writable_c(self.elbow),
            _writable_c(self.wrist_offset),
            _writable_c(self.x_perp),
            _writable_c(self.lower),
            _writable_c(self.upper),
            _writable_c(self.wrist_angles),
            float(self.k),
            float(self.c),
            float(self.phi),
            float(self.reach.r_min),
            float(self.reach.r_max),
            float(self.bend_sign),
            self._straight_tol,
            LIMIT_TOL,
        )

    def _solve_numpy(
        self, p: NDArray[np.float64], q_ref: NDArray[np.float64], continuous: bool
    ) -> IKSolution:
        """:meth:`solve`, vectorised over the frames with numpy."""
        n_batch, n_steps = p.shape[:2]
        per_frame_ref = q_ref.ndim == 3
        flat = p.reshape(-1, 4).T.copy()  # four contiguous component arrays
        x, y, z, q_e = flat[0], flat[1], flat[2], flat[3]
        ref = q_ref.reshape(-1, 7) if per_frame_ref else q_ref
        r = np.sqrt(x * x + y * y + z * z)
        r_min, r_max = self.reach
        code = np.zeros(r.shape, dtype=np.int64)
        if r.min() < r_min - LIMIT_TOL or r.max() > r_max + LIMIT_TOL or r.min() < 1e-9:
            code[r < r_min - LIMIT_TOL] = TOO_CLOSE
            code[r > r_max + LIMIT_TOL] = TOO_FAR
            code[r < 1e-9] = TOO_CLOSE
        joint = np.full(r.shape, -1, dtype=np.int64)
        value = r.copy()

        # 1. elbow, Eq. B.1 (generalised): cos(q3 - phi) = (k - R^2) / c;
        #    snap within 1e-13 of +-1 (straight / folded arm): acos has an infinite slope
        arg = np.clip((self.k - r * r) / self.c, -1.0, 1.0)
        arg = np.where(np.abs(arg) > 1.0 - 1e-13, np.sign(arg), arg)
        half = np.arccos(arg)
        side = np.where(np.mod(ref[..., 3] - self.phi + np.pi, _TWO_PI) - np.pi >= 0.0, 1.0, -1.0)
        lo3, hi3 = float(self.lower[3]), float(self.upper[3])
        first, ok_first, _ = _wrap_into(self.phi + side * half, lo3, hi3)
        if ok_first.all():
            q3 = first
        else:
            second, ok_second, _ = _wrap_into(self.phi - side * half, lo3, hi3)
            q3 = np.where(ok_first | ~ok_second, first, second)
            bad = (code == OK) & ~(ok_first | ok_second)
            code[bad], joint[bad] = JOINT_LIMIT, 3
            value[bad] = np.broadcast_to(self.phi + side * half, bad.shape)[bad]

        shoulder, within, raw, feasible = self._shoulder_branches(
            q3, x, y, z, q_e, r, ref, n_batch, n_steps
        )
        # no shoulder branch within the limits: try the other elbow solution (near full
        # reach the two are close and the other one may keep the shoulder in range)
        stuck = ~feasible.any(axis=-1).reshape(-1) & (code == OK)
        if stuck.any():
            other_q3, ok_other, _ = _wrap_into(self.phi - side * half, lo3, hi3)
            retry = stuck & ok_other & (np.abs(other_q3 - q3) > 0.0)
            if retry.any():
                alt = self._shoulder_branches(
                    np.where(retry, other_q3, q3), x, y, z, q_e, r, ref, n_batch, n_steps
                )
                use = retry.reshape(n_batch, n_steps) & alt[3].any(axis=-1)
                if use.any():
                    q3 = np.where(use.reshape(-1), other_q3, q3)
                    pick = use[..., None, None]
                    shoulder = np.where(pick, alt[0], shoulder)
                    within = np.where(pick, alt[1], within)
                    raw = np.where(pick, alt[2], raw)
                    feasible = np.where(use[..., None], alt[3], feasible)

        # branch choice: nearest to the reference, then continuity along the time axis
        ref_sh = ref[..., :3].reshape(-1, n_steps, 3) if per_frame_ref else ref[:3]
        dist = np.abs(raw - ref_sh[..., None, :]).sum(axis=-1)
        label = np.argmin(dist + np.where(feasible, 0.0, 1e6), axis=-1)
        if continuous and not per_frame_ref and n_steps > 1:
            same = np.abs(shoulder[:, 1:, 0] - shoulder[:, :-1, 0]).sum(axis=-1)
            swapped = np.abs(shoulder[:, 1:, 0] - shoulder[:, :-1, 1]).sum(axis=-1)
            parity = np.zeros((n_batch, n_steps), dtype=np.int64)
            parity[:, 1:] = np.cumsum(swapped < same, axis=-1)
            label = (label[:, :1] + parity) % 2
            stay = np.where(label == 0, feasible[..., 0], feasible[..., 1])
            other = np.where(label == 0, feasible[..., 1], feasible[..., 0])
            label = np.where(stay | ~other, label, 1 - label)
        first_branch = (label == 0)[..., None]
        chosen = np.where(first_branch, shoulder[..., 0, :], shoulder[..., 1, :])
        chosen_ok = np.where(first_branch, within[..., 0, :], within[..., 1, :])
        chosen_raw = np.where(first_branch, raw[..., 0, :], raw[..., 1, :])

        shape = (n_batch, n_steps)
        code, joint, value = code.reshape(shape), joint.reshape(shape), value.reshape(shape)
        bad = (code == OK) & ~chosen_ok.all(axis=-1)
        if bad.any():
            first_bad = np.argmin(chosen_ok, axis=-1)
            code[bad], joint[bad] = JOINT_LIMIT, first_bad[bad]
            value[bad] = np.take_along_axis(chosen_raw, first_bad[..., None], axis=-1)[..., 0][bad]

        q = np.empty((n_batch, n_steps, 7))
        q[..., :3] = chosen
        q[..., 3] = q3.reshape(shape)
        q[..., 4:] = self.wrist_angles
        return IKSolution(q=q, ok=code == OK, code=code, joint=joint, value=value)

    def candidates(self, p: NDArray[np.float64]) -> NDArray[np.float64]:
        """All four closed-form solutions (two elbow angles x two shoulder branches).

        Targets outside the reach are first moved radially into it, and angles outside the
        joint limits are clipped: the result is a set of starting postures (the numeric IK
        uses it), not a set of solutions.

        Args:
            p: ``(x, y, z, q_E)`` in [m] and [rad], shape ``(M, 4)``.

        Returns:
            joint angles in [rad], shape ``(M, 4, 7)``.
        """
        m = len(p)
        xyz = p[:, :3]
        r = np.linalg.norm(xyz, axis=1)
        r_min, r_max = self.reach
        span = r_max - r_min
        r_in = np.clip(r, r_min + 1e-3 * span, r_max - 1e-3 * span)
        xyz = xyz * (r_in / np.maximum(r, 1e-12))[:, None]
        x, y, z, q_e = xyz[:, 0].copy(), xyz[:, 1].copy(), xyz[:, 2].copy(), p[:, 3].copy()
        half = np.arccos(np.clip((self.k - r_in * r_in) / self.c, -1.0, 1.0))
        lo3, hi3 = float(self.lower[3]), float(self.upper[3])
        out = np.empty((m, 4, 7))
        ref = np.zeros((m, 7))
        for k, sign in enumerate((1.0, -1.0)):
            q3, _, _ = _wrap_into(self.phi + sign * half, lo3, hi3)
            shoulder = self._shoulder_branches(q3, x, y, z, q_e, r_in, ref, 1, m)[0][0]
            for branch in range(2):
                out[:, 2 * k + branch, :3] = shoulder[:, branch]
                out[:, 2 * k + branch, 3] = q3
        out[..., 4:] = self.wrist_angles
        return out

    def _shoulder_branches(
        self,
        q3: NDArray[np.float64],
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        z: NDArray[np.float64],
        q_e: NDArray[np.float64],
        r: NDArray[np.float64],
        ref: NDArray[np.float64],
        n_batch: int,
        n_steps: int,
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64], NDArray[np.bool_]]:
        """Both shoulder branches for elbow angles ``q3`` (steps 2 and 3 of the module doc).

        Returns:
            ``(shoulder, within, raw, feasible)``: the angles clipped into the limits and
            their in-limit flags, shape ``(n_batch, n_steps, 2, 3)``, the unclipped angles
            (same shape) and whether each branch is within all limits, ``(n_batch, n_steps, 2)``.
        """
        # 2. upper-arm rotation from (n, d): body pair at q3, world pair from q_E
        b0, b1, b2, b3 = (_axis(self.axes[i]) for i in range(4))
        e = _axis(self.elbow)
        v_w = _axis(self.wrist_offset)
        kv = pk.cross_axis(b3, v_w)
        along = pk.axis_dot(b3, v_w)
        c3, s3 = np.cos(q3), np.sin(q3)
        w_b = tuple(
            e[i] + along * b3[i] + c3 * (v_w[i] - along * b3[i]) + s3 * kv[i] for i in range(3)
        )
        inv = 1.0 / np.sqrt(pk.dot(w_b, w_b))
        n_b = (w_b[0] * inv, w_b[1] * inv, w_b[2] * inv)
        e_n = pk.axis_dot(e, n_b)
        d_b = (e[0] - e_n * n_b[0], e[1] - e_n * n_b[1], e[2] - e_n * n_b[2])
        norm_d = np.sqrt(pk.dot(d_b, d_b))
        straight = norm_d < self._straight_tol
        if straight.any():
            fb = pk.cross_axis(b3, n_b)
            fb_inv = self.bend_sign / np.sqrt(pk.dot(fb, fb))
            safe = 1.0 / np.where(straight, 1.0, norm_d)
            d_b = tuple(np.where(straight, fb[i] * fb_inv, d_b[i] * safe) for i in range(3))
        else:
            inv_d = 1.0 / norm_d
            d_b = (d_b[0] * inv_d, d_b[1] * inv_d, d_b[2] * inv_d)
        inv_r = 1.0 / np.where(r > 1e-9, r, 1.0)
        n = (x * inv_r, y * inv_r, z * inv_r)
        u_hat = _downward_reference(n)
        cq, sq = np.cos(q_e), np.sin(q_e)
        n_u = pk.cross(n, u_hat)
        d = tuple(cq * u_hat[i] + sq * n_u[i] for i in range(3))  # elbow_direction(n, q_E)
        n_d, nb_db = pk.cross(n, d), pk.cross(n_b, d_b)

        def r_sh(v: pk.Axis) -> pk.Vec:
            # [n, d, n x d] [n_b, d_b, n_b x d_b]^T v
            f0, f1, f2 = pk.axis_dot(v, n_b), pk.axis_dot(v, d_b), pk.axis_dot(v, nb_db)
            x0, x1, x2 = (n[i] * f0 + d[i] * f1 + n_d[i] * f2 for i in range(3))
            return (x0, x1, x2)

        # 3. shoulder: Rot(b0,q0) Rot(b1,q1) Rot(b2,q2) = r_sh, Eq. B.2-B.3 (generalised)
        fallback0 = ref[..., 0]
        q0, q1 = pk.two_axis_angles(b0, b1, b2, r_sh(b2), fallback0)  # (2 branches, M)
        x_perp = _axis(self.x_perp)
        m_x = pk.rotate(b0, np.cos(q0), -np.sin(q0), r_sh(x_perp))
        m_x = pk.rotate(b1, np.cos(q1), -np.sin(q1), m_x)
        q2 = pk.angle_about_axis(b2, x_perp, m_x, check=False)
        shoulder = np.stack([q0, q1, q2], axis=-1).transpose(1, 0, 2)
        shoulder = shoulder.reshape(n_batch, n_steps, 2, 3)
        shoulder, within, raw = _wrap_into(shoulder, self.lower[:3], self.upper[:3])
        feasible: NDArray[np.bool_] = np.all(within, axis=-1)
        return shoulder, within, raw, feasible


def _axis(v: NDArray[np.float64]) -> pk.Axis:
    return (float(v[0]), float(v[1]), float(v[2]))


def _downward_reference(n: pk.Vec) -> pk.Vec:
    """Component form of :func:`pcaimit.robot.elbow_elevation.downward_reference`."""
    nz = n[2]
    u = (nz * n[0], nz * n[1], nz * nz - 1.0)  # (0, 0, -1) - (n . (0, 0, -1)) n
    norm = np.sqrt(pk.dot(u, u))
    vertical = norm < VERTICAL_TOL
    if vertical.any():
        inv = 1.0 / np.where(vertical, 1.0, norm)
        forward = np.where(nz >= 0.0, 1.0, -1.0)
        return (
            np.where(vertical, forward, u[0] * inv),
            np.where(vertical, 0.0, u[1] * inv),
            np.where(vertical, 0.0, u[2] * inv),
        )
    inv = 1.0 / norm
    return (u[0] * inv, u[1] * inv, u[2] * inv)
