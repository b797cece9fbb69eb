"""Atomic writes: a reader sees the old file or the new one; files get the mode the umask
gives a plain ``open``; a staged folder reaches its target only when complete."""

from __future__ import annotations

import os
import stat

import pytest

from pcaimit.atomic_write import atomic_write_bytes, current_umask, staged_directory


@pytest.fixture
def umask():
    def set_mask(mask: int) -> None:
        os.umask(mask)

    old = os.umask(0o022)
    yield set_mask
    os.umask(old)


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_get_the_mode_of_the_umask(tmp_path, umask, mask, mode):
    umask(mask)
    assert current_umask() == mask
    path = atomic_write_bytes(tmp_path / "a.bin", b"data")
    assert stat.S_IMODE(path.stat().st_mode) == mode
    assert path.read_bytes() == b"data"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    from pcaimit.atomic_write import write_atomic

    path = atomic_write_bytes(tmp_path / "a.bin", b"old")

    def broken(fh):
        fh.write(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        write_atomic(path, broken)
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin"]


def test_staged_directory_publishes_only_a_complete_block(tmp_path):
    target = tmp_path / "runs" / "table"
    with pytest.raises(KeyboardInterrupt), staged_directory(target) as staging:
        atomic_write_bytes(staging / "database.npz", b"x")
        raise KeyboardInterrupt
    assert not target.exists()
    assert list((tmp_path / "runs").iterdir()) == []  # no staging folder left
    with staged_directory(target) as staging:
        atomic_write_bytes(staging / "database.npz", b"new")
        atomic_write_bytes(staging / "report.json", b"{}")
    assert sorted(p.name for p in target.iterdir()) == ["database.npz", "report.json"]
    assert (target / "database.npz").read_bytes() == b"new"
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["table"]


def test_a_folder_in_the_way_of_a_file_is_an_output_error(tmp_path):
    from pcaimit.errors import OutputError

    (tmp_path / "motion.csv").mkdir()
    with pytest.raises(OutputError, match=r"motion\.csv: is a folder; expected a file name"):
        atomic_write_bytes(tmp_path / "motion.csv", b"x")
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="cannot write here") as err:
        atomic_write_bytes(tmp_path / "file" / "motion.csv", b"x")
    assert err.value.path == tmp_path / "file" / "motion.csv"
    assert isinstance(err.value, OSError)


def test_check_writable_folder_creates_nothing_and_finds_a_file_in_the_way(tmp_path):
    from pcaimit.atomic_write import check_writable_folder
    from pcaimit.errors import OutputError

    assert check_writable_folder(tmp_path / "runs" / "table") == tmp_path / "runs" / "table"
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "runs").write_text("not a folder")
    with pytest.raises(OutputError, match=r"runs is a file, not a folder"):
        check_writable_folder(tmp_path / "runs" / "table")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_check_writable_folder_refuses_a_read_only_folder(tmp_path):
    from pcaimit.atomic_write import check_writable_folder
    from pcaimit.errors import OutputError

    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="cannot write outputs here"):
            check_writable_folder(ro / "table")
    finally:
        ro.chmod(0o755)


def test_an_unwritable_place_is_an_output_error_naming_the_folder(tmp_path, monkeypatch):
    """As root every folder is writable, so the refusal of the file system is simulated."""
    import tempfile

    from pcaimit.atomic_write import check_writable_folder
    from pcaimit.errors import OutputError

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "TemporaryFile", refuse)
    with pytest.raises(OutputError, match=r"out: cannot write outputs here \(Permission denied\)"):
        check_writable_folder(tmp_path / "out")
