"""Real file-system failures for the adversarial suite: a read-only and a full file system (tiny tmpfs
mounts, which need root; a read-only folder falls back to permissions for other users), a symlink
loop, a dangling link and a name longer than the file system allows."""

from __future__ import annotations

import contextlib
import errno
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest


def _mount(path: Path, options: str) -> None:
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")


def _unmount(path: Path) -> None:
    """Unmount, lazily where a file is still open in it (a failed command's handle)."""
    if subprocess.run(["umount", str(path)], capture_output=True).returncode != 0:
        subprocess.run(["umount", "-l", str(path)], check=False)


@contextlib.contextmanager
def full_fs(path: Path, size: str = "64k") -> Iterator[Path]:
    """A tmpfs of ``size`` at ``path`` (grow it with :func:`grow`); unmounted afterwards."""
    path.mkdir(parents=True, exist_ok=True)
    _mount(path, f"size={size}")
    try:
        yield path
    finally:
        _unmount(path)


def grow(path: Path, size: str = "32m") -> None:
    """Give the tmpfs at ``path`` room again (the user freed space)."""
    subprocess.run(["mount", "-o", f"remount,size={size}", str(path)], check=True)


def fill(path: Path) -> Path:
    """A file that takes every free byte of the file system holding ``path``."""
    pad = path / "pad"
    with open(pad, "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\0" * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    return pad


@contextlib.contextmanager
def readonly_dir(path: Path) -> Iterator[Path]:
    """A folder nothing can be written into: a read-only tmpfs as root, else a folder without write
    permission."""
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() == 0:
        _mount(path, "ro,size=16k")
        try:
            yield path
        finally:
            _unmount(path)
    else:
        path.chmod(0o555)
        try:
            yield path
        finally:
            path.chmod(0o755)


def symlink_loop(folder: Path, name: str = "loop") -> Path:
    """``folder/name``, a symbolic link that resolves to itself through a second link."""
    a, b = folder / name, folder / f"{name}.other"
    os.symlink(b, a)
    os.symlink(a, b)
    return a


def dangling(folder: Path, name: str = "gone.json") -> Path:
    link = folder / name
    os.symlink(folder / "no-such-target", link)
    return link


def too_long(folder: Path, suffix: str = "") -> Path:
    """A name of 300 characters (file systems allow 255)."""
    return folder / ("n" * 300 + suffix)
