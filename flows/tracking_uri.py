"""Where a run's MLflow store is, without importing MLflow.

The store is ``MLFLOW_TRACKING_URI`` or ``sqlite:///mlflow.db`` in the working directory;
with a local sqlite store, artifacts go to ``mlartifacts/`` beside it.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["artifact_root", "default_tracking_uri"]


def default_tracking_uri(workdir: Path | None = None) -> str:
    """``MLFLOW_TRACKING_URI``, else ``sqlite:///<workdir>/mlflow.db`` (absolute)."""
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env:
        return env
    base = (Path.cwd() if workdir is None else workdir).resolve()
    return f"sqlite:///{base / 'mlflow.db'}"


def artifact_root(tracking_uri: str) -> Path | None:
    """``mlartifacts/`` beside a local sqlite store (``sqlite:///dir/mlflow.db`` gives
    ``dir/mlartifacts``); ``None`` for a tracking server, which has its own."""
    if not tracking_uri.startswith("sqlite:///"):
        return None
    db = Path(tracking_uri.removeprefix("sqlite:///"))
    if tracking_uri.startswith("sqlite:////"):
        db = Path("/" + tracking_uri.removeprefix("sqlite:////"))
    return db.resolve().parent / "mlartifacts"
