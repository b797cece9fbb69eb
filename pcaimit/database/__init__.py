"""The clustered movement-primitive database (Section 3.3) and online generation (Chapter 4)."""

from pcaimit.database.clusters import Cluster, build_clusters, choose_q_E
from pcaimit.database.motion_csv import motion_csv_text, write_motion_csv
from pcaimit.database.motion_database import ClusterLookup, Motion, MotionDatabase
from pcaimit.database.storage import SCHEMA_VERSION, StoredArrays

__all__ = [
    "SCHEMA_VERSION",
    "Cluster",
    "ClusterLookup",
    "Motion",
    "MotionDatabase",
    "StoredArrays",
    "build_clusters",
    "choose_q_E",
    "motion_csv_text",
    "write_motion_csv",
]
