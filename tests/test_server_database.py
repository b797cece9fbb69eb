"""The temporary server's database: migrated once per Prefect version, then copied.

The unit tests stand in for Prefect with sqlite files that carry an ``alembic_version``
row; the pipeline test boots real servers."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from pcaimit_flows import server_database as sd
from pcaimit_flows.server_database import ServerDatabase, template_path


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv("PCAIMIT_CACHE_DIR", str(folder))
    for key in sd._USER_DATABASE:
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setattr(sd, "prefect_version", lambda: "9.9.9")
    return folder


def migrated(path: Path, revision: str = "head1", runs: int = 0) -> Path:
    """A stand-in for a database Prefect migrated to ``revision``, with ``runs`` rows."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE alembic_version (version_num TEXT)")
        conn.execute("INSERT INTO alembic_version VALUES (?)", (revision,))
        conn.execute("CREATE TABLE flow_run (id INTEGER)")
        conn.executemany("INSERT INTO flow_run VALUES (?)", [(i,) for i in range(runs)])
    conn.close()
    return path


def test_a_new_folder_boots_the_default_way_and_its_database_becomes_the_template(
    cache: Path, tmp_path: Path
):
    home = tmp_path / "home"
    plan = ServerDatabase.prepare(home)
    assert plan.created and not plan.from_template and plan.env == {}  # migrations run
    migrated(home / "prefect.db")  # what the server does while it boots
    plan.answered()
    assert template_path() == cache / "prefect-server" / "9.9.9" / "prefect.db"
    assert sd.alembic_revision(template_path()) == "head1"
    # the same folder next time: known to be at the head, so no migrations
    again = ServerDatabase.prepare(home)
    assert not again.created and again.env == sd._SKIP


def test_another_new_folder_starts_from_a_copy_of_the_template(cache: Path, tmp_path: Path):
    migrated(template_path())
    home = tmp_path / "home"
    plan = ServerDatabase.prepare(home)
    assert plan.from_template and not plan.created and plan.env == sd._SKIP
    assert sd.alembic_revision(home / "prefect.db") == "head1"
    assert (home / "prefect.db.pcaimit").is_file()
    plan.answered()  # nothing to record: the template is not rewritten from it
    assert plan.files()[0] == home / "prefect.db"


def test_the_template_holds_no_runs_of_the_run_that_made_it(cache: Path, tmp_path: Path):
    """Only a database created from nothing becomes the template: a folder with runs in
    it (an existing database without a marker) is marked but never copied."""
    home = tmp_path / "home"
    migrated(home / "prefect.db", runs=3)
    plan = ServerDatabase.prepare(home)
    assert not plan.created and plan.env == {}  # no marker yet: Prefect checks it
    plan.answered()
    assert not template_path().exists()
    assert ServerDatabase.prepare(home).env == sd._SKIP


def test_a_database_migrated_by_another_prefect_is_migrated_again(
    cache: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    home = tmp_path / "home"
    plan = ServerDatabase.prepare(home)
    migrated(home / "prefect.db")
    plan.answered()
    # another Prefect upgraded the folder's database: the marker no longer matches it
    with sqlite3.connect(home / "prefect.db") as conn:
        conn.execute("UPDATE alembic_version SET version_num = 'head2'")
    conn.close()
    assert ServerDatabase.prepare(home).env == {}
    # and after an upgrade of Prefect, the marker names the old version
    with sqlite3.connect(home / "prefect.db") as conn:
        conn.execute("UPDATE alembic_version SET version_num = 'head1'")
    conn.close()
    assert ServerDatabase.prepare(home).env == sd._SKIP
    monkeypatch.setattr(sd, "prefect_version", lambda: "10.0.0")
    assert ServerDatabase.prepare(home).env == {}


def test_an_unreadable_template_is_removed_and_the_server_migrates(cache: Path, tmp_path: Path):
    bad = template_path()
    bad.parent.mkdir(parents=True)
    bad.write_bytes(b"SQLite format 3\x00" + b"\x17" * 3000)
    plan = ServerDatabase.prepare(tmp_path / "home")
    assert plan.created and plan.env == {} and not bad.exists()
    assert not (tmp_path / "home" / "prefect.db").exists()


def test_a_server_that_failed_on_a_copied_database_forgets_it(cache: Path, tmp_path: Path):
    migrated(template_path())
    home = tmp_path / "home"
    plan = ServerDatabase.prepare(home)
    assert plan.failed()  # worth one more launch, the default way
    assert plan.env == {} and plan.created and not plan.from_template
    assert not (home / "prefect.db").exists() and not template_path().exists()
    assert not plan.failed()  # the default boot failing is the server's own error


def test_a_database_of_the_users_own_is_left_alone(cache: Path, tmp_path: Path):
    migrated(template_path())
    env = {"PREFECT_API_DATABASE_CONNECTION_URL": "postgresql+asyncpg://db/prefect"}
    plan = ServerDatabase.prepare(tmp_path / "home", environ=env)
    assert plan.path is None and plan.env == {} and plan.files() == []
    assert not (tmp_path / "home").exists()
    plan.answered()
    assert not plan.failed()


@pytest.mark.pipeline
def test_a_real_server_boots_from_the_template_at_the_same_revision(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    """Two new run folders: the first server migrates and leaves the template, the second
    starts from its copy without migrations, answers, and is at the same revision."""
    from pcaimit_flows.environment import TemporaryServer

    monkeypatch.setenv("PCAIMIT_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("PREFECT_API_URL", raising=False)
    for name in ("first", "second"):
        monkeypatch.setenv("PREFECT_HOME", str(tmp_path / name))
        server = TemporaryServer.start()
        try:
            server.wait(timeout=180)
            assert server.database is not None
            assert server.database.from_template == (name == "second")
        finally:
            server.stop()
    first, second = (sd.alembic_revision(tmp_path / n / "prefect.db") for n in ("first", "second"))
    assert first is not None and first == second == sd.alembic_revision(template_path())
    with sqlite3.connect(tmp_path / "second" / "prefect.db") as conn:
        block_types = conn.execute("SELECT count(*) FROM block_type").fetchone()[0]
    conn.close()
    assert block_types > 0  # Prefect's block types came with the copy
