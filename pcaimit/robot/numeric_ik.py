"""Numeric inverse kinematics of ``[x, y, z, q_E]`` for arms the closed form does not cover.

The geometric IK (Appendix B, :mod:`pcaimit.robot.inverse_kinematics`) needs the three
shoulder axes to intersect. For other 7-DOF arms (a shoulder offset, as on Baxter- or
Sawyer-type arms) this module solves the same problem numerically: the wrist joints are
held at the rest posture as in the closed form, so the augmented position
``p = [x, y, z, q_E]`` (Eq. 2.4, ``q_E`` the elbow's swivel angle about the
shoulder-wrist line, :func:`~pcaimit.robot.augmented_position.augmented_position`) is a
square function of the first four joints and is solved by damped Newton steps
(damped least squares, Levenberg-Marquardt form)::

    dq = J^T (J J^T + lambda^2 I)^-1 (p - p(q)),   J = dp/dq[:4]  (4 x 4)

projected into the joint limits after each step and with the step length capped.

**Seed and continuity.** The iteration starts, for every frame at once, from the closed
form of a *seed arm*: the same chain with the shoulder axes moved to pass through the
shoulder point. The seed's branch choice (nearest to the reference at the first frame,
then continuous along the time axis, other elbow solution before a joint limit) is thus
inherited, and Newton only corrects the offsets, in a few vectorised iterations. A frame
that does not converge from its seed is retried warm-started from the previous frame's
solution (sequentially, along the time axis), then from each of the seed arm's four
closed-form solutions (two elbow angles x two shoulder branches), keeping the converged
one nearest to the reference posture.

Frames that still fail are reported like the closed form's: too far, too close (reach
sampled over the joint ranges), a joint at its limit, or no convergence.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from pcaimit.robot.augmented_position import augmented_at_pose
from pcaimit.robot.elbow_elevation import elbow_elevation_gradient
from pcaimit.robot.inverse_kinematics import (
    JOINT_LIMIT,
    LIMIT_TOL,
    NOT_CONVERGED,
    OK,
    TOO_CLOSE,
    TOO_FAR,
    GeometricIK,
    IKSolution,
    Reach,
)
from pcaimit.robot.kinematics import ChainGeometry, ChainPose
from pcaimit.robot.rotations import cross

__all__ = ["NumericIK"]

#: Newton iterations from the seed (and again from the previous frame).
MAX_ITERATIONS = 30
#: Convergence: wrist error [m] and q_E error [rad].
POSITION_TOL = 1e-10
ANGLE_TOL = 1e-9
#: Damping ``lambda`` of the least-squares step, [m].
DAMPING = 1e-4
#: Largest joint change of one step [rad].
MAX_STEP = 0.4
#: Joint change [rad] between two frames above which the seeded solution counts as a jump.
JUMP = 0.25
#: Most frames per trajectory re-solved one by one (exact singular crossings cost the most).
MAX_FOLLOW = 20
#: Postures sampled for the reach (seeded, so the reach is deterministic).
N_REACH_SAMPLES = 20000


def _skew_powers(axes: NDArray[np.float64]) -> NDArray[np.float64]:
    """``K_i = [b_i]x`` and ``K_i^2`` of Rodrigues' formula, shape ``(2, n_axes, 3, 3)``."""
    k = np.zeros((len(axes), 3, 3))
    x, y, z = axes[:, 0], axes[:, 1], axes[:, 2]
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 0] = -z, y, z
    k[:, 1, 2], k[:, 2, 0], k[:, 2, 1] = -x, -y, x
    out = np.stack([k, k @ k])
    out.setflags(write=False)
    return out


def _pose(held: ChainGeometry, skew: NDArray[np.float64], q4: NDArray[np.float64]) -> ChainPose:
    """:meth:`ChainGeometry.pose` of the held chain with the axes' ``K``, ``K^2`` given
    (``Rot(b, t) = I + sin(t) K + (1 - cos(t)) K^2``; the same values, tested)."""
    sin, vers = np.sin(q4), 1.0 - np.cos(q4)
    m = len(q4)
    rotations, translations = np.empty((m, 4, 3, 3)), np.empty((m, 4, 3))
    r_acc = np.eye(3) + sin[:, 0, None, None] * skew[0, 0] + vers[:, 0, None, None] * skew[1, 0]
    c = held.origins[0]
    t_acc = c - r_acc @ c
    rotations[:, 0], translations[:, 0] = r_acc, t_acc
    for i in range(1, 4):
        r_i = np.eye(3) + sin[:, i, None, None] * skew[0, i] + vers[:, i, None, None] * skew[1, i]
        c = held.origins[i]
        t_acc = t_acc + np.einsum("mjk,mk->mj", r_acc, c - r_i @ c)
        r_acc = r_acc @ r_i
        rotations[:, i], translations[:, i] = r_acc, t_acc
    return ChainPose(rotations=rotations, translations=translations)


def _evaluate(
    held: ChainGeometry, skew: NDArray[np.float64], q4: NDArray[np.float64], bend_sign: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Augmented position and its Jacobian in the four solved joints, in one pass.

    The same quantities as :func:`~pcaimit.robot.augmented_position.augmented_position`
    and :func:`~pcaimit.robot.augmented_jacobian.chain_augmented_jacobian` (tested against
    them), sharing the pose and each joint's world axis ``a_i`` and point ``o_i`` between
    the three points: ``dx/dq_i = a_i x (x - o_i)`` for the joints that carry ``x``.

    Args:
        held: chain of the first four joints (wrist held).
        skew: ``K_i`` and ``K_i^2`` of its axes (:func:`_skew_powers`).
        q4: the four joint angles, shape ``(M, 4)`` in [rad].
        bend_sign: the elbow's bending side.

    Returns:
        ``(p, J)``: ``(M, 4)`` in [m] and [rad], ``(M, 4, 4)``.
    """
    pose = _pose(held, skew, q4)
    roles = ("shoulder", "elbow", "wrist")
    s, e, w = (held.position(pose, role) for role in roles)
    p = augmented_at_pose(held, pose, s, e, w, bend_sign)
    jac = {role: np.zeros((len(q4), 3, 4)) for role in roles}
    for i in range(4):
        a = held.world_axis(pose, i)
        o = np.einsum("mjk,k->mj", pose.rotations[:, i], held.origins[i])
        o += pose.translations[:, i]
        for role, x in zip(roles, (s, e, w), strict=True):
            if i <= held.parents[role]:
                jac[role][:, :, i] = cross(a, x - o)
    grad_e, grad_w = elbow_elevation_gradient(s, e, w, 1e-7)
    J = np.empty((len(q4), 4, 4))
    J[:, :3] = jac["wrist"]
    J[:, 3] = (
        np.einsum("mi,mij->mj", grad_e, jac["elbow"])
        + np.einsum("mi,mij->mj", grad_w, jac["wrist"])
        - np.einsum("mi,mij->mj", grad_e + grad_w, jac["shoulder"])
    )
    return p, J


def _wrap(a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.mod(a + np.pi, 2.0 * np.pi) - np.pi


@dataclass(frozen=True)
class NumericIK:
    """Damped-Newton IK of the augmented position (see the module docstring).

    Attributes:
        geometry: the arm's chain.
        held: the chain of the first four joints with the wrist joints held (the points
            carried into the elbow link), for the iteration.
        seed: closed-form IK of the seed arm (shoulder axes through the shoulder point).
        lower, upper: joint limits in [rad], shape ``(7,)``.
        wrist_angles: held wrist joint angles in [rad], shape ``(3,)``.
        reach: ``(R_min, R_max)``: smallest and largest distance [m] of the wrist from
            the base origin over sampled postures of the first four joints.
        bend_sign: the seed's elbow bending side (straight-arm fallback of ``q_E``).
    """

    geometry: ChainGeometry
    held: ChainGeometry
    skew: NDArray[np.float64]
    seed: GeometricIK
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    wrist_angles: NDArray[np.float64]
    reach: Reach
    bend_sign: float

    @classmethod
    def build(
        cls,
        geometry: ChainGeometry,
        lower: NDArray[np.float64],
        upper: NDArray[np.float64],
        wrist_angles: NDArray[np.float64],
        joint_names: tuple[str, ...],
    ) -> NumericIK:
        """The seed arm's closed form and the sampled reach.

        Raises:
            InvalidValueError: the seed arm fails the closed form's other checks (elbow
                frame off its axis, parallel shoulder axes, wrist on the elbow axis).
        """
        origins = np.array(geometry.origins)
        origins[:3] = 0.0  # shoulder axes through the shoulder point
        origins.setflags(write=False)
        seed_geometry = dataclasses.replace(geometry, origins=origins)
        seed = GeometricIK.build(seed_geometry, lower, upper, wrist_angles, joint_names)
        rng = np.random.default_rng(0)
        q = np.empty((N_REACH_SAMPLES, 7))
        q[:, :4] = rng.uniform(lower[:4], upper[:4], size=(N_REACH_SAMPLES, 4))
        q[:, 4:] = wrist_angles
        wrist = geometry.position(geometry.pose(q, 7), "wrist")
        r = np.linalg.norm(wrist, axis=-1)
        q_held = np.concatenate([np.zeros(4), wrist_angles])
        pose = geometry.pose(q_held)
        roles = ("shoulder", "elbow", "wrist")
        points = {}
        for role in roles:
            x = geometry.position(pose, role)
            x.setflags(write=False)
            points[role] = x
        held = ChainGeometry(
            axes=geometry.axes[:4],
            origins=geometry.origins[:4],
            points=MappingProxyType(points),
            parents=MappingProxyType({role: min(geometry.parents[role], 3) for role in roles}),
        )
        return cls(
            geometry=geometry,
            held=held,
            skew=_skew_powers(np.asarray(held.axes)),
            seed=seed,
            lower=lower,
            upper=upper,
            wrist_angles=wrist_angles,
            reach=Reach(float(r.min()), float(r.max())),
            bend_sign=seed.bend_sign,
        )

    def _newton(
        self, q: NDArray[np.float64], p: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
        """Damped Newton from ``q`` ``(M, 7)`` towards ``p`` ``(M, 4)``, frames in parallel.

        Returns:
            ``(q, converged, residual, wanted)``: the postures, which converged, the final
            residual norm (``[m]`` and ``[rad]`` combined), and the last unclipped step
            target of the four solved joints ``(M, 4)`` (for joint-limit reports).
        """
        q = q.copy()
        m = len(q)
        converged = np.zeros(m, dtype=bool)
        residual = np.full(m, np.inf)
        wanted = q[:, :4].copy()
        active = np.arange(m)
        lo, hi = self.lower[:4], self.upper[:4]
        damping = DAMPING * DAMPING * np.eye(4)
        for _ in range(MAX_ITERATIONS):
            qa = q[active]
            p_now, J = _evaluate(self.held, self.skew, qa[:, :4], self.bend_sign)
            err = p[active] - p_now
            err[:, 3] = _wrap(err[:, 3])
            done = (np.abs(err[:, :3]).max(axis=1) < POSITION_TOL) & (np.abs(err[:, 3]) < ANGLE_TOL)
            residual[active] = np.linalg.norm(err, axis=1)
            converged[active[done]] = True
            if done.all():
                break
            keep = ~done
            active, qa, err, J = active[keep], qa[keep], err[keep], J[keep]
            JJt = J @ np.swapaxes(J, 1, 2) + damping
            dq = np.einsum("mji,mj->mi", J, np.linalg.solve(JJt, err[..., None])[..., 0])
            big = np.abs(dq).max(axis=1, keepdims=True)
            dq *= np.minimum(1.0, MAX_STEP / np.maximum(big, 1e-300))
            step = qa[:, :4] + dq
            wanted[active] = step
            q[active, :4] = np.clip(step, lo, hi)
        return q, converged, residual, wanted

    def _follow(
        self,
        q: NDArray[np.float64],
        ok: NDArray[np.bool_],
        residual: NDArray[np.float64],
        wanted: NDArray[np.float64],
        flat_p: NDArray[np.float64],
        n_batch: int,
        n_steps: int,
    ) -> None:
        """Warm-start along the time axis where the seeded solution failed or jumped.

        From the first frame that failed or moved a joint by more than ``JUMP`` [rad]
        since the previous frame, each frame is re-solved from the previous frame's
        solution, until the re-solved frame agrees with the seeded one again (same
        branch), at most ``MAX_FOLLOW`` frames per trajectory. A trajectory through an
        exact shoulder singularity (two shoulder axes aligned) may keep a jump there.
        Updates the arrays (``(n_batch * n_steps, ...)``) in place.
        """
        q2 = q.reshape(n_batch, n_steps, 7)
        ok2, res2 = ok.reshape(n_batch, n_steps), residual.reshape(n_batch, n_steps)
        want2 = wanted.reshape(n_batch, n_steps, 4)
        for b in range(n_batch):
            t, budget = 1, MAX_FOLLOW
            while t < n_steps and budget > 0:
                jump = np.abs(np.diff(q2[b, t - 1 :, :4], axis=0)).max(axis=1) > JUMP
                suspect = np.flatnonzero(jump | ~ok2[b, t:])
                if len(suspect) == 0:
                    break
                t += int(suspect[0])
                while t < n_steps and ok2[b, t - 1] and budget > 0:
                    budget -= 1
                    qi, oki, ri, wi = self._newton(
                        q2[b, t - 1][None], flat_p[b * n_steps + t][None]
                    )
                    if not oki[0]:
                        t += 1  # stays failed; the multi-start below tries it again
                        break
                    same = np.abs(qi[0, :4] - q2[b, t, :4]).max() < 1e-6 and ok2[b, t]
                    q2[b, t], ok2[b, t], res2[b, t], want2[b, t] = qi[0], True, ri[0], wi[0]
                    t += 1
                    if same:
                        break
                else:
                    t += 1

    def solve(
        self,
        p: NDArray[np.float64],
        q_ref: NDArray[np.float64],
        *,
        continuous: bool,
    ) -> IKSolution:
        """Numeric IK of augmented positions (see the module docstring).

        Args:
            p: ``(x, y, z, q_E)`` in [m] and [rad], shape ``(n_batch, n_steps, 4)``.
            q_ref: reference posture in [rad], shape ``(7,)`` (first frame, then
                continuity) or ``(n_batch, n_steps, 7)`` (per frame).
            continuous: follow the seed's branch along ``n_steps`` and warm-start failed
                frames from the previous one.

        Returns:
            :class:`~pcaimit.robot.inverse_kinematics.IKSolution`, arrays
            ``(n_batch, n_steps, ...)``.
        """
        n_batch, n_steps = p.shape[:2]
        seed = self.seed.solve(p, q_ref, continuous=continuous)
        flat_p = p.reshape(-1, 4)
        q, ok, residual, wanted = self._newton(seed.q.reshape(-1, 7), flat_p)
        if continuous and n_steps > 1:
            self._follow(q, ok, residual, wanted, flat_p, n_batch, n_steps)
        if not ok.all():  # multi-start: the four closed-form solutions of the seed arm
            fail = np.flatnonzero(~ok)
            starts = self.seed.candidates(flat_p[fail]).reshape(-1, 7)
            qm, okm, resm, wantm = self._newton(starts, np.repeat(flat_p[fail], 4, axis=0))
            refs = np.asarray(q_ref).reshape(-1, 7)
            ref = refs[fail] if len(refs) > 1 else np.broadcast_to(refs[0], (len(fail), 7))
            dist = np.abs(qm.reshape(-1, 4, 7) - ref[:, None, :]).sum(axis=-1)
            best = np.argmin(np.where(okm.reshape(-1, 4), dist, np.inf), axis=1)
            pick = np.arange(len(fail)) * 4 + best
            q[fail], ok[fail] = qm[pick], okm[pick]
            residual[fail], wanted[fail] = resm[pick], wantm[pick]
        r = np.linalg.norm(flat_p[:, :3], axis=1)
        code = np.where(ok, OK, NOT_CONVERGED)
        joint = np.full(len(r), -1, dtype=np.int64)
        value = np.where(ok, r, residual)
        bad = ~ok
        if bad.any():
            outside = (wanted < self.lower[:4] - LIMIT_TOL) | (wanted > self.upper[:4] + LIMIT_TOL)
            at_limit = bad & outside.any(axis=1)
            first = np.argmax(outside, axis=1)
            code[at_limit], joint[at_limit] = JOINT_LIMIT, first[at_limit]
            value[at_limit] = wanted[at_limit, first[at_limit]]
            r_min, r_max = self.reach
            far, close = bad & (r > r_max), bad & (r < r_min)
            code[far], code[close] = TOO_FAR, TOO_CLOSE
            joint[far | close], value[far | close] = -1, r[far | close]
        shape = (n_batch, n_steps)
        return IKSolution(
            q=q.reshape(n_batch, n_steps, 7),
            ok=ok.reshape(shape),
            code=code.reshape(shape).astype(np.int64),
            joint=joint.reshape(shape),
            value=value.reshape(shape),
        )
