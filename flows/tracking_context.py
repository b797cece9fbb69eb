"""What MLflow records about the context of a run: who ran what from which commit, with
which data, and when.

:func:`context_tags` adds the tags that :func:`mlflow.start_run` adds (the runs here are
created through :class:`mlflow.tracking.MlflowClient`, which does not);
:func:`demonstrations_dataset` describes the capture files as a dataset input;
:func:`now_ms` is the timestamp of every metric.
"""

from __future__ import annotations

import hashlib
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pcaimit

__all__ = ["context_tags", "demonstrations_dataset", "demonstrations_input", "now_ms"]


def now_ms() -> int:
    """The current time in [ms] since the epoch (MLflow's metric timestamps)."""
    return int(time.time() * 1000)


def context_tags(tags: Mapping[str, str]) -> dict[str, str]:
    """``tags`` plus MLflow's context tags (user, source name and type, and the git commit,
    branch and remote of the entry point) through
    :func:`mlflow.tracking.context.registry.resolve_tags`, as :func:`mlflow.start_run` adds
    them. If the entry point is not in a git checkout (the ``pcaimit`` console script,
    pytest), the commit and branch are those of the checkout that ``pcaimit`` is imported
    from, when it is one (an installed wheel has none).
    """
    from mlflow.tracking.context.registry import resolve_tags
    from mlflow.utils import mlflow_tags
    from mlflow.utils.git_utils import get_git_branch, get_git_commit, get_git_repo_url

    resolved = dict(resolve_tags(dict(tags)))
    if mlflow_tags.MLFLOW_GIT_COMMIT not in resolved:
        package = str(Path(pcaimit.__file__).resolve().parent)
        for key, value in (
            (mlflow_tags.MLFLOW_GIT_COMMIT, get_git_commit(package)),
            (mlflow_tags.MLFLOW_GIT_BRANCH, get_git_branch(package)),
            (mlflow_tags.MLFLOW_GIT_REPO_URL, get_git_repo_url(package)),
        ):
            if value:
                resolved[key] = value
    return resolved


def demonstrations_dataset(files: Sequence[Path], *, name: str) -> Any:
    """The capture files of a run as an MLflow dataset: one row per file (``file``,
    ``bytes``, ``sha256``), digest = the first 16 hex digits of the SHA-256 of the sorted
    ``name:sha256`` lines, source = their folder.

    Returns:
        :class:`mlflow.data.pandas_dataset.PandasDataset`.
    """
    import pandas as pd
    from mlflow.data.pandas_dataset import from_pandas

    rows = []
    for path in sorted(files, key=lambda p: p.name):
        with open(path, "rb") as fh:
            sha = hashlib.file_digest(fh, "sha256").hexdigest()
        rows.append({"file": path.name, "bytes": path.stat().st_size, "sha256": sha})
    frame = pd.DataFrame(rows, columns=["file", "bytes", "sha256"])
    lines = "".join(f"{r['file']}:{r['sha256']}\n" for r in rows)
    digest = hashlib.sha256(lines.encode()).hexdigest()[:16]
    folder = (files[0].resolve().parent if files else Path.cwd()).as_uri()
    with warnings.catch_warnings():
        # a local folder matches two of MLflow's local source kinds, which are the same
        warnings.filterwarnings("ignore", message="The specified dataset source can be")
        return from_pandas(frame, source=folder, name=name, digest=digest)


def demonstrations_input(files: Sequence[Path], *, name: str) -> Any:
    """:func:`demonstrations_dataset` as the dataset input of a run (context
    ``training``), for :meth:`mlflow.tracking.MlflowClient.log_inputs`.

    Returns:
        :class:`mlflow.entities.DatasetInput`.
    """
    from mlflow.entities import DatasetInput, InputTag
    from mlflow.utils.mlflow_tags import MLFLOW_DATASET_CONTEXT

    with warnings.catch_warnings():
        # the schema of the table: its byte counts are integers that never miss values
        warnings.filterwarnings("ignore", message="Hint: Inferred schema contains integer")
        entity = demonstrations_dataset(files, name=name)._to_mlflow_entity()
    return DatasetInput(entity, tags=[InputTag(MLFLOW_DATASET_CONTEXT, "training")])
