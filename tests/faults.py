"""Real faults for the tests: a read-only folder and a full disk, made with the operating system's own means.

Root ignores permission bits, and the tests run as root in CI, so both faults are small tmpfs file systems
mounted over a test's own folder (read-only, or a few kB in size) and unmounted afterwards. An ordinary user gets
the read-only folder from ``chmod``; a full disk needs root, and the test is skipped without it.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest


def _mount_tmpfs(folder: Path, options: str) -> None:
    result = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True,
                            text=True, check=False)
    if result.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({result.stderr.strip() or result.returncode})")


def _unmount(folder: Path) -> None:
    subprocess.run(["umount", str(folder)], check=True)


@contextlib.contextmanager
def read_only_folder(folder: Path) -> Iterator[Path]:
    """``folder`` (created empty) where nothing can be written, for the duration of the block."""
    folder.mkdir()
    if os.geteuid() != 0:
        folder.chmod(0o555)
        try:
            yield folder
        finally:
            folder.chmod(0o755)
        return
    _mount_tmpfs(folder, "ro,size=64k")
    try:
        yield folder
    finally:
        _unmount(folder)


@contextlib.contextmanager
def full_disk(folder: Path, kib: int = 8) -> Iterator[Path]:
    """``folder`` (created empty) on a file system of ``kib`` KiB: a larger write fails with ENOSPC."""
    if os.geteuid() != 0:
        pytest.skip("a full disk needs root (a tiny tmpfs)")
    folder.mkdir()
    _mount_tmpfs(folder, f"size={kib}k")
    try:
        yield folder
    finally:
        _unmount(folder)
