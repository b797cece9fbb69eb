"""The temporary Prefect server's sqlite database, migrated once per machine and Prefect version.

A Prefect server creates its database by running every Alembic migration of its version
(about 150 for Prefect 3.9) and then registers its block types: 12-13 s of a 21-22 s
boot in a new run folder on the 2-core reference machine, against 8.5-9 s from a
database already at the head revision (measured with the server alone,
``TemporaryServer.start().wait()``). So:

- After a server that created its database from nothing answers (its migrations and
  block registration are done before it serves), a copy of that still-empty database is
  kept as the *template* of this Prefect version, in the user's cache folder
  (``$PCAIMIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/pcaimit``, else ``~/.cache/pcaimit``;
  file ``prefect-server/<prefect version>/prefect.db``), written to a temporary file and
  renamed. It holds the schema and Prefect's block types, no run.
- A new run folder starts from a copy of the template.
- A database whose schema is known to be at the head revision (a marker file beside it,
  ``prefect.db.pcaimit``, records the Prefect version and the Alembic revision it was
  migrated to, and the database itself still says that revision) is opened without
  migrations or block registration (``PREFECT_API_DATABASE_MIGRATE_ON_START`` and
  ``PREFECT_API_BLOCKS_REGISTER_ON_START`` off, for that server process only).

Anything else (no template yet, another Prefect version, a marker that does not match
the database, an unreadable template) boots the way Prefect does by default, and the
markers are written afterwards. A template that fails to open is removed. Nothing is
done when the database is not the default sqlite file under ``PREFECT_HOME`` (a
connection URL in the environment): that database is the user's.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
import os
import shutil
import sqlite3
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "ServerDatabase",
    "alembic_revision",
    "cache_dir",
    "copy_database",
    "prefect_version",
    "sqlite_files",
    "template_path",
]

#: Environment variables naming a database of the user's own (then nothing is done here).
_USER_DATABASE = (
    "PREFECT_API_DATABASE_CONNECTION_URL",
    "PREFECT_SERVER_DATABASE_CONNECTION_URL",
)

#: What a server started on a database at the head revision is told to skip.
_SKIP = {
    "PREFECT_API_DATABASE_MIGRATE_ON_START": "false",
    "PREFECT_API_BLOCKS_REGISTER_ON_START": "false",
    "PREFECT_MEMOIZE_BLOCK_AUTO_REGISTRATION": "false",
}


def cache_dir() -> Path:
    """The user's cache folder of pcaimit (see the module docstring)."""
    if os.environ.get("PCAIMIT_CACHE_DIR"):
        return Path(os.environ["PCAIMIT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pcaimit"


def prefect_version() -> str:
    return importlib.metadata.version("prefect")


def template_path(version: str | None = None) -> Path:
    """The template database of a Prefect version (default: the installed one)."""
    return cache_dir() / "prefect-server" / (version or prefect_version()) / "prefect.db"


def alembic_revision(db: Path, *, tables: Sequence[str] = ()) -> str | None:
    """The Alembic revision a sqlite database (Prefect's, MLflow's) says it is at, or
    ``None`` if it cannot be read as one: missing, not sqlite, damaged, no
    ``alembic_version`` row, or one of ``tables`` missing."""
    if not db.is_file():
        return None
    try:
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as conn:
            if conn.execute("PRAGMA quick_check").fetchone() != ("ok",):
                return None
            row = conn.execute("SELECT version_num FROM alembic_version").fetchone()
            for table in tables:
                conn.execute(f'SELECT count(*) FROM "{table}"').fetchone()
    except sqlite3.Error:
        return None
    return str(row[0]) if row and row[0] else None


def sqlite_files(db: Path) -> list[Path]:
    """A sqlite database and the side files sqlite may keep beside it."""
    return [db, *(db.with_name(db.name + s) for s in ("-wal", "-shm", "-journal"))]


def copy_database(
    source: Path,
    target: Path,
    *,
    edit: Callable[[sqlite3.Connection], None] | None = None,
    exclusive: bool = False,
) -> bool:
    """A consistent copy of a sqlite database (``VACUUM INTO``, safe while a server has it
    open), written beside ``target`` and renamed onto it; ``edit`` changes the copy first
    (given a connection to it, committed and vacuumed afterwards). ``exclusive``: only if
    ``target`` does not exist, never over a database another process made (and may have
    opened) in the meantime. Returns whether ``target`` is this call's copy."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    os.unlink(tmp)  # VACUUM INTO wants a new file
    try:
        with contextlib.closing(sqlite3.connect(f"file:{source}?mode=ro", uri=True)) as conn:
            conn.execute("VACUUM INTO ?", (tmp,))
        if edit is not None:
            with contextlib.closing(sqlite3.connect(tmp)) as conn:
                edit(conn)
                conn.commit()
                conn.execute("VACUUM")
        if not exclusive:
            os.replace(tmp, target)
            return True
        try:
            os.link(tmp, target)  # fails if it exists, unlike a rename
        except FileExistsError:
            return False
        except OSError:  # a file system without hard links: check, then rename
            if target.exists():
                return False
            os.replace(tmp, target)
        return True
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


@dataclass
class ServerDatabase:
    """The database of one temporary server: what to tell it, what to record once it answers.

    Use :meth:`prepare` before launching the server (it may copy the template into place)
    and put :attr:`env` into the server's environment; call :meth:`answered` once the
    server answers, :meth:`failed` if it exited during its boot.

    Attributes:
        path: ``<PREFECT_HOME>/prefect.db``, or ``None`` when the database is the user's.
        env: settings for the server process (``{}``: Prefect's default boot).
        created: the database did not exist before this server (it becomes the template).
        from_template: the database was copied from the template for this server.
    """

    path: Path | None
    env: dict[str, str] = field(default_factory=dict)
    created: bool = False
    from_template: bool = False

    def files(self) -> list[Path]:
        """The database, its sqlite side files and its marker."""
        if self.path is None or self.marker is None:
            return []
        return [*sqlite_files(self.path), self.marker]

    @property
    def marker(self) -> Path | None:
        """``prefect.db.pcaimit`` beside the database."""
        return None if self.path is None else self.path.with_name(self.path.name + ".pcaimit")

    @classmethod
    def prepare(cls, home: Path, environ: dict[str, str] | None = None) -> ServerDatabase:
        """Decide how the server in ``home`` (its ``PREFECT_HOME``) boots; copies the
        template to ``home/prefect.db`` if that does not exist and a good template does."""
        env = os.environ if environ is None else environ
        if any(env.get(k) for k in _USER_DATABASE):
            return cls(None)
        path = home / "prefect.db"
        plan = cls(path)
        try:
            version = prefect_version()
        except importlib.metadata.PackageNotFoundError:
            return plan
        if not path.exists():
            template = template_path(version)
            revision = alembic_revision(template)
            if revision is None:
                with contextlib.suppress(OSError):
                    template.unlink()  # unreadable: made again by the next new database
                plan.created = True
                return plan
            if copy_database(template, path, exclusive=True):  # else another run's copy
                plan.from_template = True
                plan._write_marker(version, revision)
        if plan._marked_at_head(version):  # the copy is checked too, before it is trusted
            plan.env = dict(_SKIP)
        return plan

    def _marked_at_head(self, version: str) -> bool:
        assert self.path is not None and self.marker is not None
        try:
            mark = json.loads(self.marker.read_text())
        except (OSError, ValueError):
            return False
        revision = alembic_revision(self.path)
        return bool(
            isinstance(mark, dict)
            and mark.get("prefect") == version
            and revision is not None
            and mark.get("revision") == revision
        )

    def _write_marker(self, version: str, revision: str) -> None:
        assert self.marker is not None
        tmp = self.marker.with_name(self.marker.name + ".tmp")
        tmp.write_text(json.dumps({"prefect": version, "revision": revision}) + "\n")
        os.replace(tmp, self.marker)

    def answered(self) -> None:
        """The server answers: its database is at the head revision of this Prefect. Record
        that beside it, and keep a copy as the template if it was created from nothing."""
        if self.path is None or self.env:
            return
        revision = alembic_revision(self.path)
        if revision is None:
            return
        version = prefect_version()
        with contextlib.suppress(OSError):
            self._write_marker(version, revision)
            if self.created and alembic_revision(template_path(version)) is None:
                copy_database(self.path, template_path(version))

    def failed(self) -> bool:
        """The server exited during its boot. If it was told to skip its migrations, forget
        the markers (and the template, if the database came from it) so that the next
        launch boots the default way; returns whether that is worth a retry."""
        if self.path is None or not self.env:
            return False
        assert self.marker is not None
        with contextlib.suppress(OSError):
            self.marker.unlink()
        if self.from_template:
            with contextlib.suppress(OSError):
                shutil.rmtree(template_path().parent)
            for path in self.files():
                with contextlib.suppress(OSError):
                    path.unlink()
            self.created, self.from_template = True, False
        self.env = {}
        return True
