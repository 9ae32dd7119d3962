"""File problems raise the built-in OSError subclass of their OS error kind (and FileError), with
the Rust message naming the file: a missing file, a folder the OS refuses, a path in the way."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

import boombox_rs
from boombox_rs import FileAlreadyExistsError, FileError, FilePermissionError, NoSuchFileError


def test_a_missing_file_is_a_file_not_found_error(tmp_path: Path) -> None:
    missing = tmp_path / "missing.mcap"
    with pytest.raises(FileNotFoundError, match="missing.mcap") as err:
        boombox_rs.read_session(missing)
    assert isinstance(err.value, NoSuchFileError) and isinstance(err.value, FileError)
    assert err.value.errno == errno.ENOENT
    with pytest.raises(FileNotFoundError, match="no_such_folder"):
        boombox_rs.simulate_session(tmp_path / "no_such_folder" / "s.mcap", drops=1)


def forbidden_path(tmp_path: Path) -> Path:
    """A path the OS refuses to create a file at: in a read-only folder, or (root ignores file
    modes) in sysfs, which refuses new files even to root."""
    if os.geteuid() != 0:
        folder = tmp_path / "read_only"
        folder.mkdir()
        folder.chmod(0o500)
        return folder / "s.mcap"
    path = Path("/sys") / f"boombox_test_{os.getpid()}.mcap"
    try:
        with path.open("w"):
            pass
    except PermissionError:
        return path
    except OSError as e:
        pytest.skip(f"running as root, and /sys refuses new files with {e!r}, not a PermissionError")
    path.unlink()
    pytest.skip("running as root, which ignores file modes, and /sys lets root create files here")


def test_a_forbidden_folder_is_a_permission_error(tmp_path: Path) -> None:
    path = forbidden_path(tmp_path)
    with pytest.raises(PermissionError, match=path.name) as err:
        boombox_rs.simulate_session(path, drops=1)
    assert isinstance(err.value, FilePermissionError) and isinstance(err.value, FileError)
    assert err.value.errno == errno.EACCES


def test_a_file_where_the_output_folder_goes_is_a_file_exists_error(tmp_path: Path) -> None:
    in_the_way = tmp_path / "dataset"
    in_the_way.write_text("a file, not a folder")
    with pytest.raises(FileExistsError, match="dataset") as err:
        boombox_rs.simulate_dataset(in_the_way, sessions=1, drops=1, progress=False)
    assert isinstance(err.value, FileAlreadyExistsError) and isinstance(err.value, FileError)
    assert err.value.errno == errno.EEXIST


def test_other_file_problems_are_a_plain_file_error(tmp_path: Path) -> None:
    with pytest.raises(FileError, match="Is a directory") as err:
        boombox_rs.read_session(tmp_path)
    assert not isinstance(err.value, (FileNotFoundError, PermissionError, FileExistsError))
    assert err.value.errno == errno.EISDIR
