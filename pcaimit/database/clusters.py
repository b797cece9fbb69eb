"""Export of the evolved primitives into a clustered PCA database (Section 3.3, Fig. 3.4(d)).

Each region of the workspace becomes a cluster: the primitives whose target lies in the
region's closed box (a target on a shared face or corner belongs to every region around
it) give the cluster's mean trajectory and principal components (Eq. 2.2). Only those are
stored, plus, for choosing the elbow elevation angle of a new target, the final positions
of the cluster's primitives. Regions with fewer than ``min_members`` primitives get no
cluster.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pcaimit.reconstruction import MotionBasis
from pcaimit.reconstruction.lowpass import lowpass_operator
from pcaimit.workspace.regions import Workspace

__all__ = ["Cluster", "build_clusters", "choose_q_E"]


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


def choose_q_E(targets: NDArray[np.float64], xyz: NDArray[np.float64]) -> float:
    """Elbow elevation angle for a new target: inverse-distance-weighted circular mean of
    the cluster's final ``q_E`` (the rule the evolution uses for condition sets).

    Args:
        targets: shape ``(n, 4)``.
        xyz: the new target, shape ``(3,)`` in [m].
    """
    d = np.linalg.norm(targets[:, :3] - xyz, axis=1)
    if np.any(d < 1e-9):
        return float(targets[int(np.argmin(d)), 3])
    w = 1.0 / d**2
    return float(np.arctan2(w @ np.sin(targets[:, 3]), w @ np.cos(targets[:, 3])))


def build_clusters(
    trajectories: NDArray[np.float64],
    workspace: Workspace,
    dt: float,
    *,
    n_stored: int = 5,
    min_members: int = 2,
    component_cutoff: float | None = None,
) -> tuple[Cluster, ...]:
    """Cluster primitives by region and fit each cluster's basis.

    Args:
        trajectories: augmented trajectories of all primitives, ``(n, n_steps, 4)``.
        workspace: the workspace whose regions define the clusters.
        dt: sampling period in [s].
        n_stored: components stored per dimension (at most ``members``; 3 are used
            online, the rest are kept with their explained variance).
        min_members: regions with fewer primitives get no cluster.
        component_cutoff: low-pass the stored components at this frequency in [Hz]
            (:func:`pcaimit.reconstruction.lowpass.lowpass_operator`), ``None`` to store
            them as fitted (beyond the thesis; issue 15).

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
        basis = MotionBasis.fit(Y, dt=dt, n_components=min(n_stored, len(idx)))
        if component_cutoff is not None:
            S = lowpass_operator(Y.shape[1], dt, component_cutoff)
            basis = MotionBasis(
                basis.mean, basis.components @ S, basis.explained_variance_ratio, dt
            )  # S is symmetric: components @ S smooths each along time
        stored = np.array(targets[idx])
        stored.setflags(write=False)
        clusters.append(Cluster(region=region, basis=basis, targets=stored))
    return tuple(clusters)
