"""The clustered movement-primitive database (Section 3.3) and online generation (Chapter 4)."""

from pcaimit.database.clusters import Cluster, build_clusters, choose_q_E, snap_q_E
from pcaimit.database.motion_database import Motion, MotionDatabase
from pcaimit.database.online_settings import OnlineSettings
from pcaimit.database.storage import SCHEMA_VERSION

__all__ = [
    "SCHEMA_VERSION",
    "Cluster",
    "Motion",
    "MotionDatabase",
    "OnlineSettings",
    "build_clusters",
    "choose_q_E",
    "snap_q_E",
]
