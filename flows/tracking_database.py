"""A new local MLflow store starts from a template, migrated once per machine and MLflow version.

MLflow creates a sqlite store by building its tables and running every Alembic migration
of its version: 1.4 s of CPU for MLflow 3.18 on the 2-core reference machine, against
0.07-0.10 s to open a copy of a store already at the head revision (measured in a quiet
process, imports excluded). Every ``pcaimit run`` in a new folder creates one, while the
Prefect server boots and the run imports, on a machine whose two cores are busy then.
So, for a local sqlite store (``sqlite:///<dir>/mlflow.db``) that does not exist yet:

- If the user's cache folder (:func:`pcaimit_flows.server_database.cache_dir`) holds the
  template of the installed MLflow (``mlflow-store/<mlflow version>/mlflow.db``), the
  store starts as a consistent copy of it (``VACUUM INTO`` a temporary file beside the
  store, then renamed). MLflow then only checks the schema, and adds its ``Default``
  experiment, with its artifact location in the new folder, as it does for a new store.
- Otherwise MLflow creates the store its own way, and a copy of it becomes the template:
  the same copy, without the ``Default`` experiment (it names the folder it was made in),
  so the template holds the schema, its revision and MLflow's default workspace, no
  experiment, no run.

A copy that MLflow refuses to open is removed with the template, and the store is created
the default way (which makes a new template). Nothing is done for a store that exists, a
tracking server, or another database: that store is the user's.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import sqlite3
from dataclasses import dataclass
from pathlib import Path

from .server_database import alembic_revision, cache_dir, copy_database, sqlite_files

__all__ = ["TrackingDatabase", "mlflow_version", "sqlite_path", "template_path"]


def mlflow_version() -> str:
    return importlib.metadata.version("mlflow")


def template_path(version: str | None = None) -> Path:
    """The template store of an MLflow version (default: the installed one)."""
    return cache_dir() / "mlflow-store" / (version or mlflow_version()) / "mlflow.db"


def sqlite_path(tracking_uri: str) -> Path | None:
    """The file of a ``sqlite:///`` tracking URI (absolute, ``sqlite:////abs`` or
    ``sqlite:///rel``), or ``None`` for anything else (a server, another database, an
    in-memory sqlite, a URI with query options)."""
    if not tracking_uri.startswith("sqlite:///") or "?" in tracking_uri:
        return None
    rest = tracking_uri.removeprefix("sqlite:///")
    if not rest or rest == ":memory:":
        return None
    return Path(rest) if rest.startswith("/") else Path(rest).resolve()


def _is_store(db: Path) -> bool:
    """Whether ``db`` reads as an MLflow sqlite store (intact, with an Alembic revision
    and the experiments table)."""
    return alembic_revision(db, tables=("experiments",)) is not None


def _without_experiments(conn: sqlite3.Connection) -> None:
    conn.execute("DELETE FROM experiment_tags")
    conn.execute("DELETE FROM experiments")


@dataclass
class TrackingDatabase:
    """What opening one tracking URI does with the template (see the module docstring).

    Use :meth:`prepare` before MLflow opens the store; :meth:`opened` once it has,
    :meth:`refused` if it raised on a copy of the template.

    Attributes:
        path: the store's sqlite file, or ``None`` when it is not a new local store.
        from_template: the store was copied from the template.
    """

    path: Path | None
    from_template: bool = False

    @classmethod
    def prepare(cls, tracking_uri: str) -> TrackingDatabase:
        """Copy the template to the store's file if the store is new and a good template
        exists; returns what was done."""
        path = sqlite_path(tracking_uri)
        if path is None or path.exists() or not path.parent.is_dir():
            return cls(None)
        try:
            template = template_path()
        except importlib.metadata.PackageNotFoundError:
            return cls(None)
        if not _is_store(template):
            return cls(path)
        try:
            mine = copy_database(template, path, exclusive=True)
        except (OSError, sqlite3.Error):
            return cls(path)
        # another process made the store in the meantime: it is that one's
        return cls(path, from_template=True) if mine else cls(None)

    def opened(self) -> None:
        """MLflow opened the store: a store it created becomes the template, if there is
        none (or it is unreadable)."""
        if self.path is None or self.from_template or not _is_store(self.path):
            return
        with contextlib.suppress(OSError, sqlite3.Error, importlib.metadata.PackageNotFoundError):
            template = template_path()
            if not _is_store(template):
                copy_database(self.path, template, edit=_without_experiments)

    def refused(self) -> bool:
        """MLflow raised while opening the store. If it was a copy of the template, remove
        the copy and the template, so that the store can be created the default way;
        returns whether that is worth a retry."""
        if self.path is None or not self.from_template:
            return False
        for file in sqlite_files(self.path):
            with contextlib.suppress(OSError):
                file.unlink()
        with contextlib.suppress(OSError, importlib.metadata.PackageNotFoundError):
            template_path().unlink()
        self.from_template = False
        return True
