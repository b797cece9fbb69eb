"""A new local MLflow store starts from the template of the installed MLflow, made once.

These open real MLflow stores (about 1.5 s for one created from nothing)."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from pcaimit_flows.tracking import open_store
from pcaimit_flows.tracking_database import TrackingDatabase, sqlite_path, template_path


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """One store MLflow created from nothing, and the template it left: (store, template)."""
    base = tmp_path_factory.mktemp("made")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PCAIMIT_CACHE_DIR", str(base / "cache"))
        open_store(_uri(base / "first"))
        return base / "first" / "mlflow.db", template_path()


@pytest.fixture
def cache(made: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """This test's own cache folder, holding a copy of the template."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("PCAIMIT_CACHE_DIR", str(folder))
    template_path().parent.mkdir(parents=True)
    template_path().write_bytes(made[1].read_bytes())
    return folder


def _rows(db: Path, sql: str) -> list[tuple[object, ...]]:
    with sqlite3.connect(db) as conn:
        rows = conn.execute(sql).fetchall()
    conn.close()
    return rows


def _uri(folder: Path) -> str:
    folder.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{folder / 'mlflow.db'}"


def test_sqlite_path_names_only_a_local_sqlite_file(tmp_path: Path):
    assert sqlite_path(f"sqlite:///{tmp_path}/mlflow.db") == tmp_path / "mlflow.db"
    assert sqlite_path("sqlite:///:memory:") is None
    assert sqlite_path("http://127.0.0.1:5000") is None
    assert sqlite_path("postgresql://u@h/db") is None
    assert sqlite_path(f"sqlite:///{tmp_path}/mlflow.db?timeout=5") is None


def test_a_new_store_becomes_the_template_without_its_experiment(made: tuple[Path, Path]):
    store, template = made
    assert _rows(store, "SELECT name FROM experiments") == [("Default",)]
    assert _rows(template, "SELECT count(*) FROM experiments") == [(0,)]
    # the same schema revision as the store MLflow made
    revision = "SELECT version_num FROM alembic_version"
    assert _rows(template, revision) == _rows(store, revision)


def test_the_next_new_store_is_a_copy_that_mlflow_completes_and_uses(
    cache: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    from mlflow.tracking import MlflowClient

    uri = _uri(tmp_path / "second")
    monkeypatch.chdir(tmp_path / "second")
    plan = TrackingDatabase.prepare(uri)
    assert plan.from_template and (tmp_path / "second" / "mlflow.db").is_file()
    open_store(uri)
    # MLflow added its Default experiment, located where this store's process runs
    [(exp_id, name, location)] = _rows(
        tmp_path / "second" / "mlflow.db",
        "SELECT experiment_id, name, artifact_location FROM experiments",
    )
    assert (exp_id, name) == (0, "Default")
    assert str(location).startswith(str(tmp_path / "second"))
    client = MlflowClient(tracking_uri=uri)
    exp = client.create_experiment("pcaimit-table")
    run = client.create_run(exp)
    client.log_metric(run.info.run_id, "torque_avg", 51.09, step=12)
    assert client.get_run(run.info.run_id).data.metrics == {"torque_avg": 51.09}


def test_a_template_mlflow_refuses_is_replaced_by_a_store_made_the_default_way(
    cache: Path, tmp_path: Path, made: tuple[Path, Path]
):
    template = template_path()
    with sqlite3.connect(template) as conn:
        conn.execute("UPDATE alembic_version SET version_num = 'not-a-revision'")
    conn.close()
    uri = _uri(tmp_path / "second")
    open_store(uri)  # the copy is refused, removed, and the store made from nothing
    revision = "SELECT version_num FROM alembic_version"
    assert _rows(tmp_path / "second" / "mlflow.db", revision) == _rows(made[0], revision)
    # and the template is good again
    assert _rows(template, revision) == _rows(made[0], revision)


def test_an_unreadable_template_is_not_copied(cache: Path, tmp_path: Path):
    template = template_path()
    template.write_bytes(b"not a database")
    uri = _uri(tmp_path / "new")
    assert not TrackingDatabase.prepare(uri).from_template
    assert not (tmp_path / "new" / "mlflow.db").exists()
    open_store(uri)
    assert _rows(template, "SELECT count(*) FROM experiments") == [(0,)]


def test_an_existing_store_or_a_missing_folder_is_left_alone(
    cache: Path, tmp_path: Path, made: tuple[Path, Path]
):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "mlflow.db").write_bytes(made[0].read_bytes())
    before = (tmp_path / "old" / "mlflow.db").read_bytes()
    assert TrackingDatabase.prepare(_uri(tmp_path / "old")).path is None
    assert (tmp_path / "old" / "mlflow.db").read_bytes() == before
    assert TrackingDatabase.prepare(f"sqlite:///{tmp_path}/absent/mlflow.db").path is None
    assert not (tmp_path / "absent").exists()


def test_a_store_another_process_made_meanwhile_is_not_replaced(cache: Path, tmp_path: Path):
    """Two runs opening one new folder at once: the second copy of the template does not
    replace the store the first may have opened already (its runs would vanish)."""
    from pcaimit_flows.server_database import copy_database

    uri = _uri(tmp_path / "both")
    first = TrackingDatabase.prepare(uri)
    assert first.from_template
    inode = (tmp_path / "both" / "mlflow.db").stat().st_ino
    assert not copy_database(template_path(), tmp_path / "both" / "mlflow.db", exclusive=True)
    assert (tmp_path / "both" / "mlflow.db").stat().st_ino == inode
    assert not list((tmp_path / "both").glob(".*tmp"))  # the loser's copy is gone
