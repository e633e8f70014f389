"""The atomic writer and the file-system error texts."""

from __future__ import annotations

import errno
import os

import pytest

from evaltool.errors import FileSystemError
from evaltool.io.files import why_missing, write_atomic
from tests.adversarial.fs import dangling, fill, full_fs, symlink_loop, too_long


def test_write_atomic_replaces_the_file_and_leaves_no_temporary(tmp_path):
    p = write_atomic(tmp_path / "a.json", "old")
    write_atomic(p, b"new")
    assert p.read_text() == "new"
    assert sorted(os.listdir(tmp_path)) == ["a.json"]


@pytest.mark.bad_input("filesystem", "library")
def test_write_atomic_on_a_full_disk_keeps_the_old_file(tmp_path):
    with full_fs(tmp_path / "disk") as disk:
        p = write_atomic(disk / "a.json", "old")
        fill(disk)
        with pytest.raises(FileSystemError) as info:
            write_atomic(p, "x" * 100_000)
        assert info.value.path == str(p) and "no space left" in info.value.message
        assert p.read_text() == "old"
        assert sorted(os.listdir(disk)) == ["a.json", "pad"]


@pytest.mark.bad_input("filesystem", "library")
def test_write_atomic_names_the_target_not_its_temporary_file(tmp_path):
    target = too_long(tmp_path)
    with pytest.raises(FileSystemError) as info:
        write_atomic(target, "x")
    assert info.value.path == str(target) and info.value.message == "file name or path too long"


def test_a_name_of_250_bytes_is_written(tmp_path):
    """The temporary name is short enough wherever the target's own name fits."""
    p = write_atomic(tmp_path / ("n" * 250), "x")
    assert p.read_text() == "x"


def test_a_target_that_is_not_a_regular_file_is_written_in_place(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    try:
        write_atomic(fifo, "through the pipe")
        assert os.read(reader, 100) == b"through the pipe"
        assert fifo.exists() and not fifo.is_file()  # still the pipe, never replaced by a file
    finally:
        os.close(reader)


@pytest.mark.bad_input("filesystem", "library")
def test_why_a_named_path_cannot_be_opened(tmp_path):
    assert why_missing(symlink_loop(tmp_path)) == "too many levels of symbolic links (a symlink loop?)"
    assert why_missing(dangling(tmp_path)).startswith("a symbolic link to a missing target")
    assert why_missing(tmp_path / "none", "no such table file") == "no such table file"
    (tmp_path / "file").write_text("")
    assert why_missing(tmp_path / "file" / "below") == "a part of the path is a file, not a folder"


def test_an_os_error_without_a_known_hint_keeps_its_own_words():
    err = FileSystemError.from_os_error(OSError(errno.EBUSY, os.strerror(errno.EBUSY), "/mnt/x"))
    assert err.format() == f"/mnt/x: {os.strerror(errno.EBUSY).lower()}"
