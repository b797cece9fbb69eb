"""What a stored database must satisfy beyond its checksums (a re-signed forgery or a bug).

:func:`check_stored_layout` runs on the verified arrays and manifest before any cluster is
built: the cluster table (unique regions inside the workspace, keys that name their
region, member counts), one ``n_steps`` and one ``n_dims`` everywhere, the shapes of
``start`` and of every cluster's arrays, a positive ``dt``, and every target inside the
closed box of its own region, so that swapped regions cannot move motions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import DatabaseFormatError
from pcaimit.workspace.regions import MEMBERSHIP_TOLERANCE, Workspace

__all__ = ["check_stored_layout", "cluster_key"]


def cluster_key(region: int) -> str:
    """The array-name prefix of a region's cluster, ``"region007"``."""
    return f"region{region:03d}"


def _int(value: Any, path: Path, field: str, minimum: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise DatabaseFormatError(
            path, field, f"{field} = {value!r}; expected an integer >= {minimum}"
        )
    return value


def _shape(arrays: dict[str, NDArray[Any]], name: str, want: tuple[int, ...], path: Path) -> None:
    got = arrays[name].shape
    if got != want:
        raise DatabaseFormatError(
            path, name, f"array {name!r} has shape {list(got)}, expected {list(want)}"
        )


def check_stored_layout(
    path: Path, manifest: dict[str, Any], arrays: dict[str, NDArray[Any]], workspace: Workspace
) -> None:
    """Raise :class:`DatabaseFormatError` naming the field if the layout is inconsistent.

    Args:
        path: the database file (for the messages).
        manifest: its verified manifest.
        arrays: its verified arrays.
        workspace: the workspace the manifest describes.
    """
    dt = manifest.get("dt")
    if not isinstance(dt, int | float) or isinstance(dt, bool) or not np.isfinite(dt) or dt <= 0:
        raise DatabaseFormatError(path, "dt", f"dt = {dt!r}; expected a positive number of seconds")
    n_steps = _int(manifest.get("n_steps"), path, "n_steps", 4)
    if "start" not in arrays or arrays["start"].ndim != 1:
        raise DatabaseFormatError(path, "start", "array 'start' must be one position (n_dims,)")
    n_dims = arrays["start"].shape[0]
    clusters = manifest.get("clusters")
    if not isinstance(clusters, list) or not clusters:
        raise DatabaseFormatError(path, "clusters", "manifest has no list of clusters")
    seen: set[int] = set()
    for k, c in enumerate(clusters):
        where = f"clusters[{k}]"
        if not isinstance(c, dict):
            raise DatabaseFormatError(path, where, f"{where} is not an object")
        region = _int(c.get("region"), path, f"{where}.region", 0)
        if region >= workspace.n_regions:
            raise DatabaseFormatError(
                path,
                f"{where}.region",
                f"{where}.region = {region} is outside the workspace's {workspace.n_regions} "
                "regions",
            )
        if region in seen:
            raise DatabaseFormatError(path, f"{where}.region", f"region {region} appears twice")
        seen.add(region)
        key = c.get("key")
        if key != cluster_key(region):
            raise DatabaseFormatError(
                path, f"{where}.key", f"{where}.key = {key!r} does not name region {region}"
            )
        n_members = _int(c.get("n_members"), path, f"{where}.n_members", 1)
        for suffix in ("mean", "components", "explained_variance_ratio", "targets"):
            if f"{key}/{suffix}" not in arrays:
                raise DatabaseFormatError(
                    path, f"{key}/{suffix}", f"array '{key}/{suffix}' missing"
                )
        _shape(arrays, f"{key}/mean", (n_steps, n_dims), path)
        _shape(arrays, f"{key}/targets", (n_members, n_dims), path)
        comps = arrays[f"{key}/components"]
        if comps.ndim != 3 or comps.shape[0] != n_dims or comps.shape[2] != n_steps:
            raise DatabaseFormatError(
                path,
                f"{key}/components",
                f"array '{key}/components' has shape {list(comps.shape)}, expected "
                f"[{n_dims}, n_components, {n_steps}]",
            )
        _shape(arrays, f"{key}/explained_variance_ratio", comps.shape[:2], path)
        lo, hi = workspace.membership_bounds[region]
        xyz = arrays[f"{key}/targets"][:, :3]
        tol = MEMBERSHIP_TOLERANCE
        inside = np.all((xyz >= lo - tol) & (xyz <= hi + tol), axis=1)
        if not inside.all():
            j = int(np.argmin(inside))
            raise DatabaseFormatError(
                path,
                f"{key}/targets",
                f"target {j} of region {region} at {tuple(np.round(xyz[j], 4))} m lies outside "
                "the region",
            )
