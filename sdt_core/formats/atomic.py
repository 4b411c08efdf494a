"""Atomic file writing: a temp file in the target folder, then a rename, so a failure never leaves half a file.

A failure to write (unwritable folder, full disk, a path under a regular file) is one :class:`OutputError` that
names the target; the temp file is removed and whatever was at the target before is left as it was.
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

from ..errors import OutputError, SdtError

if TYPE_CHECKING:
    import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, write: Callable[[BinaryIO], object]) -> Path:
    """Call ``write(f)`` on a temp file beside ``path`` and rename it over ``path`` when it succeeds.

    The result gets ordinary permissions (0666 less the umask), not mkstemp's private 0600. Any
    :class:`OSError` becomes an :class:`OutputError` naming ``path``; nothing is left behind.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {_reason(exc)}; nothing was written") from exc
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        Path(tmp).chmod(0o666 & ~_umask())
        Path(tmp).replace(path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, SdtError):
            raise OutputError(f"cannot write {path}: {_reason(exc)}; nothing was written") from exc
        raise
    return path


def write_npz(f: BinaryIO, arrays: dict[str, np.ndarray], *, compress: bool = True) -> None:
    """What ``np.savez_compressed(f, **arrays)`` writes, but closing the zip even when a write fails.

    numpy leaves its zip open when the disk fills up; that zip then complains when it is collected, long after
    the clear error was given. Pickles are never written. (numpy is imported here, not above: Blender's own
    Python, which writes the batch summary through this module, may have none.)
    """
    import numpy as np

    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(f, "w", compression=method, allowZip64=True) as zf:
        for key, value in arrays.items():
            with zf.open(f"{key}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def _reason(exc: OSError) -> str:
    """The system's words for ``exc`` ("No space left on device"), without Python's decoration."""
    return exc.strerror or str(exc)


def check_can_write(path: str | Path) -> Path:
    """Raise :class:`OutputError` now, before any work, when ``path`` could not be written atomically.

    Creates and removes a probe file in the nearest existing folder above ``path`` (the folders missing below it
    would be made by :func:`atomic_write`), so an unwritable folder, a read-only disk or a path under a regular
    file is found out at once, even for root, whom permission bits do not stop. Creates nothing that stays.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a folder")
    folder = path.parent
    while not folder.exists() and not folder.is_symlink() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OutputError(f"cannot write {path}: {folder} is a file, not a folder")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=folder)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {_reason(exc)}") from exc
    os.close(fd)
    Path(tmp).unlink()
    return path


def check_not_input(output: str | Path, inputs: list[str | Path], what: str = "output") -> Path:
    """Raise :class:`OutputError` when ``output`` is one of ``inputs`` (the same file by any path, links too).

    ``sdt generate talk.flac -o talk.flac`` would otherwise replace the speech with the take.
    """
    output = Path(output)
    for source in inputs:
        source = Path(source)
        same = output.resolve() == source.resolve()
        if not same and output.exists() and source.exists():
            same = output.samefile(source)
        if same:
            raise OutputError(f"the {what} {output} is the input file {source}; choose another {what} path")
    return output
