"""The clustered movement-primitive database (Section 3.3) and online generation (Chapter 4)."""

from pcaimit.database.clusters import Cluster, build_clusters, snap_q_E
from pcaimit.database.motion_csv import motion_csv_text, write_motion_csv
from pcaimit.database.motion_database import ClusterLookup, Motion, MotionDatabase
from pcaimit.database.online_settings import OnlineSettings
from pcaimit.database.storage import SCHEMA_VERSION, StoredArrays

__all__ = [
    "SCHEMA_VERSION",
    "Cluster",
    "ClusterLookup",
    "Motion",
    "MotionDatabase",
    "OnlineSettings",
    "StoredArrays",
    "build_clusters",
    "motion_csv_text",
    "snap_q_E",
    "write_motion_csv",
]
