"""Export of the evolved primitives into a clustered PCA database (Section 3.3, Fig. 3.4(d)).

Each region of the workspace becomes a cluster: the primitives whose target lies in the
region's closed box (a target on a shared face or corner belongs to every region around
it) give the cluster's mean trajectory and principal components (Eq. 2.2). Only those are
stored, plus, for choosing the elbow elevation angle of a new target, the final positions
of the cluster's primitives. Regions with fewer than ``min_members`` primitives get no
cluster. With ``prior="gaussian"`` each cluster also carries the gaussian trajectory prior
of its primitives (:mod:`pcaimit.reconstruction.gaussian_prior`).

The elbow elevation angle of a new target is the evolution's rule for a condition set
(:func:`pcaimit.workspace.condition_sets.distance_weighted_q_E` of the final ``q_E`` of the
cluster's primitives), then, if the arm cannot reach the target with it, the nearest
feasible value on the 5-degree grid of the condition sets (:func:`snap_q_E`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from pcaimit.reconstruction import MotionBasis
from pcaimit.reconstruction.lowpass import lowpass_operator
from pcaimit.reconstruction.motion_basis import Prior
from pcaimit.robot.arm import Arm
from pcaimit.workspace.condition_sets import Q_E_GRID, DistanceWeightedQE, nearest_on_circle
from pcaimit.workspace.regions import Workspace

__all__ = ["Cluster", "build_clusters", "snap_q_E", "snap_to_grid"]


@dataclass(frozen=True)
class Cluster:
    """The stored PCA of one region.

    Attributes:
        region: the region index in the workspace.
        basis: mean ``(n_steps, 4)``, components ``(4, n_stored, n_steps)`` and their
            explained variance ratios.
        targets: final ``[x, y, z, q_E]`` of the cluster's primitives, shape ``(n, 4)``.
    """

    region: int
    basis: MotionBasis
    targets: NDArray[np.float64]

    @cached_property
    def q_E_rule(self) -> DistanceWeightedQE:
        """The evolution's ``q_E`` rule over :attr:`targets` (before snapping, :func:`snap_q_E`):
        ``q_E_rule(xyz)`` in [rad] for a target ``(3,)`` in [m]."""
        return DistanceWeightedQE(self.targets)


def snap_q_E(arm: Arm, xyz: NDArray[np.float64], q_E: float) -> float:
    """``q_E`` if the arm reaches ``[xyz, q_E]``, else the nearest (on the circle) value of
    the condition sets' grid that it reaches; ``q_E`` unchanged if none does (the motion
    is then reported infeasible).

    Args:
        arm: the robot.
        xyz: target, shape ``(3,)`` in [m].
        q_E: proposed elbow elevation angle in [rad].
    """
    first = np.append(xyz, q_E)
    solve = arm.compiled_trajectory_ik()  # one target: the lean call where it is in use
    if bool(arm.reachable(first) if solve is None else solve(first.reshape(1, -1))[1][0]):
        return q_E
    return snap_to_grid(arm, xyz, q_E)


def snap_to_grid(arm: Arm, xyz: NDArray[np.float64], q_E: float) -> float:
    """The second step of :func:`snap_q_E`, for a ``q_E`` the arm does not reach: the
    nearest (on the circle) value of the condition sets' grid that it reaches, or ``q_E``
    if none does.

    Args:
        arm: the robot.
        xyz: target, shape ``(3,)`` in [m].
        q_E: the unreachable elbow elevation angle in [rad].
    """
    grid = np.asarray(Q_E_GRID)
    p = np.column_stack([np.broadcast_to(xyz, (grid.size, 3)), grid])
    snapped = nearest_on_circle(grid, np.asarray(arm.reachable(p, continuous=False)), q_E)
    return q_E if snapped is None else snapped


def build_clusters(
    trajectories: NDArray[np.float64],
    workspace: Workspace,
    dt: float,
    *,
    n_stored: int = 5,
    min_members: int = 2,
    component_cutoff: float | None = None,
    prior: Prior = "ridge",
) -> tuple[Cluster, ...]:
    """Cluster primitives by region and fit each cluster's basis.

    Args:
        trajectories: augmented trajectories of all primitives, ``(n, n_steps, 4)``.
        workspace: the workspace whose regions define the clusters.
        dt: sampling period in [s].
        n_stored: components stored per dimension (at most ``members``; 3 are used
            online, the rest are kept with their explained variance).
        min_members: regions with fewer primitives get no cluster.
        prior: ``"gaussian"`` also fits each cluster's gaussian prior (hyperparameters
            by leave-one-out on start/goal positions and velocities, the online conditions).
        component_cutoff: low-pass every member's deviation from the cluster mean at this
            frequency in [Hz] before the fit
            (:func:`pcaimit.reconstruction.lowpass.lowpass_operator`), so the stored
            components (and a gaussian prior) hold no jitter; ``None`` to fit the
            primitives as they are (beyond the thesis; issue 15).

    Returns:
        clusters in region order.
    """
    targets = trajectories[:, -1, :]
    members: dict[int, list[int]] = {}
    for i, t in enumerate(targets):
        for r in workspace.regions_containing(t[:3]):
            members.setdefault(r, []).append(i)
    clusters = []
    for region in sorted(members):
        idx = members[region]
        if len(idx) < min_members:
            continue
        Y = trajectories[idx]
        if component_cutoff is not None:  # mean + S (Y - mean): the mean stays as it is
            mean = Y.mean(axis=0)
            Y = mean + np.einsum(
                "st,ntk->nsk", lowpass_operator(Y.shape[1], dt, component_cutoff), Y - mean
            )
        basis = MotionBasis.fit(
            Y,
            dt=dt,
            n_components=min(n_stored, len(idx)),
            prior=prior,
            select_on="positions+velocities",
        )
        stored = np.array(targets[idx])
        stored.setflags(write=False)
        clusters.append(Cluster(region=region, basis=basis, targets=stored))
    return tuple(clusters)
