"""The clustered motion database and online generation (Chapters 3.3 and 4).

``MotionDatabase.generate(target)`` finds the target's region, chooses ``q_E`` from the
cluster (the evolution's rule, snapped to a reachable value: ``distance_weighted_q_E``
of :mod:`pcaimit.workspace.condition_sets`, :func:`snap_q_E`), reconstructs ``p(t)`` with
the cluster's basis as
:class:`~pcaimit.database.online_settings.OnlineSettings` say (ridge: Eq. 2.10-2.12 with
the leading 3 components and linear curve fitting; or the gaussian prior conditioned on
start, target and zero end velocities; start and target are met exactly either way) and
converts it to joint angles with the arm's inverse kinematics. Frames the arm cannot
reach are reported in the result (``feasible``, ``unreachable_frames``, NaN rows of
``q``), not hidden.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit import __version__
from pcaimit.database.clusters import Cluster, build_clusters, snap_q_E, snap_to_grid
from pcaimit.database.layout_checks import check_stored_layout
from pcaimit.database.online_settings import OnlineSettings
from pcaimit.database.storage import read_npz, write_npz
from pcaimit.errors import DatabaseFormatError, InvalidValueError, UnreachableTargetError
from pcaimit.reconstruction import MotionBasis
from pcaimit.reconstruction.gaussian_prior import GaussianPrior, PriorHyperparameters
from pcaimit.robot.arm import Arm
from pcaimit.robot.bundled_arms import bundled_arm, bundled_arms
from pcaimit.validation import check_array
from pcaimit.workspace.regions import Box, Workspace

__all__ = ["ClusterLookup", "Motion", "MotionDatabase"]


@cache
def _online_kernel() -> Callable[..., Any]:
    """:func:`pcaimit.database.online_kernel.ridge_motion` (imports numba; only called
    where :meth:`pcaimit.robot.Arm.compiled_ik_arguments` says the kernels are in use)."""
    from pcaimit.database.online_kernel import ridge_motion

    return ridge_motion


def _check_q_E(q_E: Any) -> float | None:
    """``q_E`` as a float (or ``None``: chosen from the cluster).

    Raises:
        InvalidValueError: not a finite number (names ``q_E`` and the value).
    """
    if q_E is None:
        return None
    if isinstance(q_E, bool) or not isinstance(q_E, int | float | np.integer | np.floating):
        raise InvalidValueError(
            f"q_E: expected the elbow elevation angle in [rad] or None, got {q_E!r}"
        )
    value = float(q_E)
    if not np.isfinite(value):
        raise InvalidValueError(f"q_E: expected a finite angle in [rad], got {q_E!r}")
    return value


class ClusterLookup(NamedTuple):
    """The cluster used for a target.

    Attributes:
        cluster: the cluster whose basis reconstructs the motion.
        outside: True when it is not the target's own region (target outside the
            workspace, or its region has no cluster) and the nearest one was chosen.
    """

    cluster: Cluster
    outside: bool


@dataclass(frozen=True)
class Motion:
    """A generated reaching motion.

    Attributes:
        t: time stamps in [s], shape ``(n_steps,)``.
        p: augmented trajectory ``[x, y, z, q_E]``, shape ``(n_steps, 4)``.
        q: joint trajectory in [rad], shape ``(n_steps, 7)``; NaN rows where unreachable.
        torque_cost: Eq. 3.4 in [N^2 m^2 s]; NaN when infeasible or not computed.
        region: the cluster's region index.
        outside_workspace: the target was outside and the nearest region was used.
        feasible: every frame is within the arm's reach and joint limits.
        unreachable_frames: indices of the frames that are not.
    """

    t: NDArray[np.float64]
    p: NDArray[np.float64]
    q: NDArray[np.float64]
    torque_cost: float
    region: int
    outside_workspace: bool
    feasible: bool
    unreachable_frames: tuple[int, ...]


class MotionDatabase:
    """Per-region PCA bases plus what online generation needs.

    Attributes:
        clusters: one :class:`~pcaimit.database.clusters.Cluster` per populated region.
        workspace: the workspace whose regions index the clusters.
        start: common start position ``[x, y, z, q_E]``, shape ``(4,)``.
        dt: sampling period in [s].
        arm: the robot for inverse kinematics and torque cost.
        metadata: free-form provenance (configuration, robot, counts), JSON-serialisable.
        online: how motions are generated (recorded in the manifest).
    """

    def __init__(
        self,
        clusters: Sequence[Cluster],
        workspace: Workspace,
        start: ArrayLike,
        dt: float,
        arm: Arm,
        metadata: dict[str, Any] | None = None,
        *,
        online: OnlineSettings | None = None,
    ) -> None:
        self.clusters = tuple(clusters)
        self.online = OnlineSettings() if online is None else online
        if self.online.prior == "gaussian":
            missing = [c.region for c in self.clusters if c.basis.gaussian is None]
            if missing:
                raise InvalidValueError(
                    f"online: prior='gaussian' but regions {missing} have no gaussian prior; "
                    "build the database with from_primitives(..., online=...)"
                )
        if not self.clusters:
            raise InvalidValueError("clusters: a database needs at least one cluster")
        self.workspace = workspace
        self.start = check_array(start, "start", (4,))
        self.start.setflags(write=False)
        self.dt = float(dt)
        self.arm = arm
        self.metadata = dict(metadata or {})
        self._by_region = {c.region: c for c in self.clusters}
        self._centres = workspace.region_centres
        self._compiled: dict[int, tuple[Any, ...]] = {}  # _kernel_inputs, by region
        self._compiled_for = self.online  # ... for these settings

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_primitives(
        cls,
        trajectories: NDArray[np.float64],
        workspace: Workspace,
        *,
        start: ArrayLike,
        dt: float,
        arm: Arm,
        metadata: dict[str, Any] | None = None,
        n_stored: int = 5,
        online: OnlineSettings | None = None,
        component_cutoff: float | None = None,
    ) -> MotionDatabase:
        """Export evolved primitives ``(n, n_steps, 4)`` into clusters (Section 3.3).

        With ``online.prior == "gaussian"`` every cluster also gets its gaussian prior.
        ``component_cutoff`` [Hz] low-passes the members' deviations from their cluster's
        mean before the fit (:func:`~pcaimit.database.clusters.build_clusters`; beyond the
        thesis). Default ``None``, the database as fitted: with 5 components used online
        it took the shelf's online motions from 6 speed peaks to 1; with the 3 used now
        (``OnlineSettings``) they have 1 either way, and 1 Hz costs torque (shelf median
        56.8 -> 60.0) and feasibility (table 198 -> 193 of 200; issue 15,
        ``benchmarks/bench_human_likeness.py --online-cutoff``).
        """
        settings = OnlineSettings() if online is None else online
        clusters = build_clusters(
            trajectories,
            workspace,
            dt,
            n_stored=n_stored,
            prior=settings.prior,
            component_cutoff=component_cutoff,
        )
        return cls(clusters, workspace, start, dt, arm, metadata, online=settings)

    @property
    def n_steps(self) -> int:
        """Samples per motion."""
        return self.clusters[0].basis.n_steps

    def cluster_for(self, xyz: ArrayLike, *, nearest: bool = False) -> ClusterLookup:
        """The cluster used for a target, and whether it was chosen as the nearest one.

        A target inside the workspace in a region without a cluster uses the populated
        region with the nearest centre (flagged like an outside target).
        """
        return self._cluster_for(check_array(xyz, "target", (3,)), nearest)

    def _cluster_for(self, xyz: NDArray[np.float64], nearest: bool) -> ClusterLookup:
        """:meth:`cluster_for` of a checked target ``(3,)``."""
        cluster = self._by_region.get(self.workspace.first_region(*xyz.tolist()))
        if cluster is not None:
            return ClusterLookup(cluster, False)
        region, outside = self.workspace.region_of(xyz, nearest=nearest)
        cluster = self._by_region.get(region)
        if cluster is None:
            regions = np.array(sorted(self._by_region))
            d = np.linalg.norm(self._centres[regions] - xyz, axis=1)
            cluster, outside = self._by_region[int(regions[int(np.argmin(d))])], True
        return ClusterLookup(cluster, outside)

    # ---------------------------------------------------------------- online generation
    # The hot path: with the ridge prior and the compiled IK in use, one compiled call
    # (pcaimit.database.online_kernel) does the q_E rule, the target's reachability, Eq.
    # 2.10-2.12 and the IK: 0.35 ms where the same steps as numpy calls took 0.57 ms on a
    # loaded 2-core machine (benchmarks/bench_online.py); the general calls below give
    # the same numbers to rounding (tests). Otherwise the region by comparisons of floats,
    # the q_E rule with the cluster's sines and cosines taken once, and the compiled IK on
    # the arrays the path built (Arm.compiled_trajectory_ik).
    def _motion(
        self, p: NDArray[np.float64], region: int, outside: bool, with_cost: bool
    ) -> Motion:
        solve = self.arm.compiled_trajectory_ik()
        if solve is not None:  # one inverse-kinematics pass, its frames' status with it
            q, ok = solve(p)
        else:
            try:
                q = self.arm.ik(p, self.arm.rest_posture)
                ok = np.ones(p.shape[0], dtype=bool)
            except UnreachableTargetError as exc:  # exc.frames: the frames IK cannot reach
                q = np.full((p.shape[0], 7), np.nan)  # _finish solves the reachable frames
                ok = np.ones(p.shape[0], dtype=bool)
                ok[np.asarray(exc.frames, dtype=np.intp)] = False
        t = np.arange(p.shape[0], dtype=np.float64) * self.dt
        return self._finish(t, p, q, None if ok.all() else ok, region, outside, with_cost)

    def _finish(
        self,
        t: NDArray[np.float64],
        p: NDArray[np.float64],
        q: NDArray[np.float64],
        ok: NDArray[np.bool_] | None,
        region: int,
        outside: bool,
        with_cost: bool,
    ) -> Motion:
        """The :class:`Motion` of ``p`` ``(n_steps, 4)`` at times ``t`` ``(n_steps,)`` [s]
        with its IK ``q`` ``(n_steps, 7)`` and frame status ``ok`` ``(n_steps,)`` (``None``:
        every frame reachable): the torque cost if feasible and asked for, else the
        reachable frames solved one by one and NaN rows elsewhere."""
        if ok is None:
            cost = self.arm.torque_cost(q, self.dt) if with_cost else float("nan")
            return Motion(t, p, q, cost, region, outside, True, ())
        q = np.full((p.shape[0], 7), np.nan)
        good = np.flatnonzero(ok)
        if good.size:
            q[good] = self.arm.ik(p[good], self.arm.rest_posture, continuous=False)
        bad = tuple(int(i) for i in np.flatnonzero(~ok))
        return Motion(t, p, q, float("nan"), region, outside, False, bad)

    def _kernel_inputs(
        self, cluster: Cluster
    ) -> tuple[tuple[Any, ...], tuple[NDArray[np.float64], tuple[Any, ...]]] | None:
        """The cluster's arrays for :func:`pcaimit.database.online_kernel.ridge_motion`
        (made once per cluster) and the arm's IK arguments
        (:meth:`pcaimit.robot.Arm.compiled_ik_arguments`), or ``None`` when the hot path
        does not apply (gaussian prior, numeric IK, ``PCAIMIT_KERNELS=numpy``)."""
        if self.online.prior == "gaussian":
            return None
        ik = self.arm.compiled_ik_arguments()
        if ik is None:
            return None
        if self._compiled_for is not self.online:  # settings replaced: other operators
            self._compiled, self._compiled_for = {}, self.online
        inputs = self._compiled.get(cluster.region)
        if inputs is None:
            basis = cluster.basis
            op = basis.operator(
                lam=self.online.lam,
                correction="linear",
                n_components=min(self.online.n_components, basis.n_components),
            )
            inputs = (
                *cluster.q_E_rule.arrays(),
                np.array(op.raw_b_mean, order="C"),
                np.array(op.raw_block, order="C"),
                np.array(basis.mean, dtype=np.float64, order="C").reshape(-1),
            )
            self._compiled[cluster.region] = inputs
        return inputs, ik

    def _compiled_motion(
        self,
        inputs: tuple[tuple[Any, ...], tuple[NDArray[np.float64], tuple[Any, ...]]],
        cluster: Cluster,
        xyz: NDArray[np.float64],
        start: NDArray[np.float64],
        q_E: float | None,
        outside: bool,
        with_cost: bool,
    ) -> Motion:
        """:meth:`generate` by the compiled kernel (:meth:`_kernel_inputs` not ``None``)."""
        ridge_motion = _online_kernel()
        arrays, (ref, ik) = inputs
        target, first, dt = tuple(xyz.tolist()), tuple(start.tolist()), self.dt
        q_goal = np.nan if q_E is None else q_E
        q_goal, done, t, p, q, code, feasible = ridge_motion(
            target, first, q_goal, *arrays, dt, ref, ik
        )
        if not done:  # the rule's q_E does not reach the target: snap it (snap_q_E)
            q_goal = snap_to_grid(self.arm, xyz, q_goal)
            _, _, t, p, q, code, feasible = ridge_motion(
                target, first, q_goal, *arrays, dt, ref, ik
            )
        ok = None if feasible else code == 0
        return self._finish(t, p, q, ok, cluster.region, outside, with_cost)

    def generate(
        self,
        target_xyz: ArrayLike,
        start: ArrayLike | None = None,
        q_E: float | None = None,
        *,
        nearest: bool = False,
        with_cost: bool = True,
    ) -> Motion:
        """Reaching motion to a target (Chapter 4), as :attr:`online` says.

        Args:
            target_xyz: wrist target in the arm base frame, shape ``(3,)`` in [m].
            start: start position ``[x, y, z, q_E]``; default the common rest position.
            q_E: elbow elevation angle at the target in [rad]; default chosen from the
                cluster (the evolution's rule, ``distance_weighted_q_E``, snapped to a
                reachable value).
            nearest: outside the workspace, use the nearest region (flagged) instead of
                raising :class:`~pcaimit.errors.TargetOutsideWorkspaceError`.
            with_cost: also compute the torque cost of Eq. 3.4 (about 0.5 ms).

        Returns:
            :class:`Motion`.
        """
        xyz = check_array(target_xyz, "target_xyz", (3,))
        q_E = _check_q_E(q_E)
        cluster, outside = self._cluster_for(xyz, nearest)
        first = self.start if start is None else check_array(start, "start", (4,))
        inputs = self._kernel_inputs(cluster)
        if inputs is not None:
            return self._compiled_motion(inputs, cluster, xyz, first, q_E, outside, with_cost)
        q_goal = self._q_E(cluster, xyz) if q_E is None else q_E
        d = np.zeros((4, 4))  # boundary rows [start, goal, 0, 0] (Eq. 2.5)
        d[0] = first
        d[1, :3], d[1, 3] = xyz, q_goal
        p = self._trajectory(cluster, d)
        return self._motion(p, cluster.region, outside, with_cost)

    def _trajectory(self, cluster: Cluster, d: NDArray[np.float64]) -> NDArray[np.float64]:
        """Eq. 2.10-2.12 (or the gaussian prior) of ``cluster`` for boundary rows ``d``
        ``[start, goal, 0, 0]`` ``(4, 4)`` (may be overwritten), as :attr:`online` says."""
        basis = cluster.basis
        if self.online.prior == "gaussian":
            return basis.generate_from_rows(d)
        return basis.generate_from_rows(
            d,
            lam=self.online.lam,
            correction="linear",
            n_components=min(self.online.n_components, basis.n_components),
        )

    def _q_E(self, cluster: Cluster, xyz: NDArray[np.float64]) -> float:
        """The evolution's ``q_E`` rule, snapped to a reachable value."""
        return snap_q_E(self.arm, xyz, cluster.q_E_rule(xyz))

    def replan(
        self,
        motion: Motion,
        t_c: float,
        new_target_xyz: ArrayLike,
        q_E: float | None = None,
        *,
        nearest: bool = False,
        with_cost: bool = True,
    ) -> Motion:
        """Continue ``motion`` from ``t_c`` to a new target (Eq. 2.13) with the new
        target's cluster; position and velocity stay continuous at ``t_c``."""
        xyz = check_array(new_target_xyz, "new_target_xyz", (3,))
        q_E = _check_q_E(q_E)
        cluster, outside = self._cluster_for(xyz, nearest)
        q_goal = self._q_E(cluster, xyz) if q_E is None else q_E
        goal = np.append(xyz, q_goal)
        basis = cluster.basis
        if self.online.prior == "gaussian":
            p = basis.replan(motion.p, t_c, goal)
        else:
            n_used = min(self.online.n_components, basis.n_components)
            p = basis.replan(motion.p, t_c, goal, lam=self.online.lam, n_components=n_used)
        return self._motion(p, cluster.region, outside, with_cost)

    # ---------------------------------------------------------------- storage
    def save(self, path: str | Path) -> Path:
        """Write ``path`` (``.npz``) and its manifest ``path.with_suffix('.json')`` atomically."""
        path = Path(path)
        arrays: dict[str, NDArray[Any]] = {"start": np.asarray(self.start)}
        clusters = []
        for c in self.clusters:
            key = f"region{c.region:03d}"
            arrays[f"{key}/mean"] = np.asarray(c.basis.mean)
            arrays[f"{key}/components"] = np.asarray(c.basis.components)
            arrays[f"{key}/explained_variance_ratio"] = np.asarray(c.basis.explained_variance_ratio)
            arrays[f"{key}/targets"] = np.asarray(c.targets)
            record: dict[str, Any] = {"region": c.region, "key": key, "n_members": len(c.targets)}
            g = c.basis.gaussian
            if g is not None:
                arrays[f"{key}/gaussian_mean"] = np.asarray(g.mean)
                arrays[f"{key}/gaussian_factor"] = np.asarray(g.factor)
                record["gaussian"] = {**g.hyper.as_dict(), "v_bar": g.v_bar}
            clusters.append(record)
        ws = self.workspace
        manifest = {
            "format": "pcaimit.MotionDatabase",
            "pcaimit_version": __version__,
            "dt": self.dt,
            "n_steps": self.n_steps,
            "robot": {"name": self.arm.name, "joints": list(self.arm.joint_names)},
            "workspace": {
                "name": ws.name,
                "lower": list(ws.lower),
                "upper": list(ws.upper),
                "region_size": ws.region_size,
                "furniture": [
                    {"name": b.name, "lower": list(b.lower), "upper": list(b.upper)}
                    for b in ws.furniture
                ],
            },
            "clusters": clusters,
            "online": self.online.as_dict(),
            "metadata": self.metadata,
        }
        write_npz(path, arrays, manifest)
        return path

    @classmethod
    def load(cls, path: str | Path, arm: Arm | None = None) -> MotionDatabase:
        """Read a database written by :meth:`save`.

        Args:
            path: the ``.npz`` file.
            arm: the robot; default the bundled arm the file names, else :meth:`Arm.default`
                (its joints must match the file's).

        Raises:
            DatabaseFormatError: truncated, tampered, newer-schema or inconsistent file.
        """
        path = Path(path)
        arrays, manifest = read_npz(path)
        robot = arm if arm is not None else _stored_arm(manifest)
        try:
            joints = list(manifest["robot"]["joints"])
            if joints != list(robot.joint_names):
                raise DatabaseFormatError(
                    path,
                    "robot.joints",
                    f"written for joints {joints}, the arm has {list(robot.joint_names)}",
                )
            w = manifest["workspace"]
            workspace = Workspace(
                name=str(w["name"]),
                lower=tuple(w["lower"]),
                upper=tuple(w["upper"]),
                region_size=float(w["region_size"]),
                furniture=tuple(
                    Box(str(b["name"]), tuple(b["lower"]), tuple(b["upper"]))
                    for b in w["furniture"]
                ),
            )
            check_stored_layout(path, manifest, arrays, workspace)
            dt = float(manifest["dt"])
            clusters = []
            for c in manifest["clusters"]:
                key = c["key"]
                basis = MotionBasis(
                    arrays[f"{key}/mean"],
                    arrays[f"{key}/components"],
                    arrays[f"{key}/explained_variance_ratio"],
                    dt,
                    gaussian=_stored_prior(arrays, key, c.get("gaussian")),
                )
                targets = np.array(arrays[f"{key}/targets"])
                targets.setflags(write=False)
                clusters.append(Cluster(region=int(c["region"]), basis=basis, targets=targets))
            online = OnlineSettings.from_manifest(manifest.get("online"), path)
            return cls(
                clusters,
                workspace,
                arrays["start"],
                dt,
                robot,
                manifest.get("metadata"),
                online=online,
            )
        except DatabaseFormatError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            field = str(exc.args[0]) if isinstance(exc, KeyError) else None
            raise DatabaseFormatError(
                path, field, f"inconsistent manifest or arrays ({exc!r})"
            ) from None


def _stored_arm(manifest: Any) -> Arm:
    """The bundled arm the database was made with (by the arm's name in the manifest),
    else :meth:`Arm.default` (whose joints ``load`` then compares with the manifest's)."""
    name = manifest.get("robot", {}).get("name") if isinstance(manifest, dict) else None
    for entry in bundled_arms():
        if bundled_arm(entry).path.stem == name:
            return Arm.bundled(entry)
    return Arm.default()


def _stored_prior(
    arrays: dict[str, NDArray[Any]], key: str, record: dict[str, Any] | None
) -> GaussianPrior | None:
    """The gaussian prior of a stored cluster, or None if it has none."""
    if record is None:
        return None
    hyper = PriorHyperparameters(
        lengths=tuple(record["lengths"]),
        weights=tuple(record["weights"]),
        short_length=float(record["short_length"]),
        short_ratio=float(record["short_ratio"]),
        criterion=str(record["criterion"]),
        scale_weight=float(record.get("scale_weight", 0.0)),  # absent before they existed
        rotation_weight=float(record.get("rotation_weight", 0.0)),
    )
    return GaussianPrior.from_arrays(
        arrays[f"{key}/gaussian_mean"],
        arrays[f"{key}/gaussian_factor"],
        hyper,
        v_bar=float(record["v_bar"]),
    )
