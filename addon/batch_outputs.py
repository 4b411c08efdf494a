"""The batch's output folder: checked before any work, locked for one batch, names that never replace what is there,
one file's outputs rolled back, and which earlier results ``--resume`` may keep.

No bpy here (Blender 3.4's own Python runs it, and pytest does too): ``addon/batch.py`` calls these around its
Blender work. See docs/batch.md, "Outputs, interrupts and resuming".
"""

from __future__ import annotations

import datetime
import json
import os
import shutil
import socket
import tempfile
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

fcntl: Any
try:
    import fcntl
except ImportError:  # Windows: the lock is the file's exclusive creation alone
    fcntl = None

LOCK_NAME = ".sdt-batch.lock"
SUMMARY_STEM, SUMMARY_SUFFIX = "summary", ".json"


class OutFolderError(Exception):
    """OUT cannot take this batch's outputs (not a folder, not writable, in use); the message is for the user."""


def check_out_folder(out: Path) -> Path:
    """``out`` resolved and created, after proving a file can be written in it; OutFolderError otherwise.

    Run before any work, so that an unwritable OUT or an OUT under a regular file fails in a second rather than
    after a whole file has been generated and baked. A probe file is created and removed: permission bits do not
    stop root, a read-only disk does.
    """
    out = Path(out).expanduser().resolve()
    if out.exists() and not out.is_dir():
        raise OutFolderError(f"--out {out} is a file, not a folder")
    blocker = next((p for p in out.parents if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        raise OutFolderError(f"--out {out}: {blocker} is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".sdt-batch-probe.", dir=out)
    except OSError as exc:
        raise OutFolderError(f"--out {out} is not writable: {exc.strerror or exc}") from exc
    os.close(fd)
    Path(probe).unlink()
    return out


class OutLock:
    """OUT/.sdt-batch.lock, held (``flock``) by one batch at a time; a second batch into OUT is refused.

    The lock file says who holds it (pid, host, start time); the operating system releases the lock when the
    holder dies, so a killed batch never blocks OUT for good. Removed when released.
    """

    def __init__(self, out: Path) -> None:
        self.path = Path(out) / LOCK_NAME
        self._fd: int | None = None

    def acquire(self) -> None:
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | (0 if fcntl else os.O_EXCL), 0o644)
            if fcntl is None or self._lock(fd):
                break
        os.ftruncate(fd, 0)
        now = datetime.datetime.now().isoformat(timespec="seconds")
        os.write(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": now}).encode())
        self._fd = fd

    def _lock(self, fd: int) -> bool:
        """Lock ``fd``; False when the file was replaced meanwhile (try again); OutFolderError when held."""
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _read_holder(fd)
            os.close(fd)
            raise OutFolderError(f"--out {self.path.parent} is in use by another batch ({holder}); wait for it to "
                                 "finish or choose another folder") from None
        try:
            same = os.fstat(fd).st_ino == self.path.stat().st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the holder removed the file between our open and our lock
            os.close(fd)
        return same

    def release(self) -> None:
        if self._fd is None:
            return
        self.path.unlink(missing_ok=True)
        os.close(self._fd)
        self._fd = None


def _read_holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return f"pid {info['pid']} on {info['host']}, since {info['since']}"
    except (OSError, ValueError, KeyError, TypeError):
        return "its lock file is unreadable"


def unique_names(stems: list[str], taken: Callable[[str], bool]) -> list[str]:
    """One output name per input, unique within the run and never one that ``taken`` says is in use.

    A file keeps its own stem when no earlier file of the run claimed it and nothing in OUT uses it; the others get
    the first free ``stem_1``, ``stem_2``, ... in input order. So ``d1/x.flac``, ``d2/x.flac`` and ``x_2.flac``
    become ``x``, ``x_1`` and ``x_2``; with ``x.usd`` already in OUT, ``x_1``, ``x_3`` and ``x_2``.
    """
    names: list[str | None] = [None] * len(stems)
    used: set[str] = set()
    for i, stem in enumerate(stems):
        if stem not in used and not taken(stem):
            names[i] = stem
            used.add(stem)
    for i, stem in enumerate(stems):
        n = 1
        while names[i] is None:
            candidate = f"{stem}_{n}"
            if candidate not in used and not taken(candidate):
                names[i] = candidate
                used.add(candidate)
            n += 1
    return [name for name in names if name is not None]


def first_free(folder: Path, stem: str, suffix: str, *, overwrite: bool = False) -> Path:
    """``folder/stem+suffix``, or ``stem_1+suffix``, ``stem_2+suffix``... when taken (unless ``overwrite``)."""
    path, n = folder / f"{stem}{suffix}", 1
    while path.exists() and not overwrite:
        path, n = folder / f"{stem}_{n}{suffix}", n + 1
    return path


class Rollback:
    """What one file added to OUT, so that a failed or interrupted file leaves OUT as it was before it.

    ``mark()`` notes OUT's entries before the file starts; ``undo()`` removes every entry added since (outputs,
    their temp files, Blender's ``.NAME.PID.tmp.blend@``), except the names in ``keep`` (the lock, the summary).
    """

    def __init__(self, out: Path, keep: Iterable[str] = ()) -> None:
        self.out, self.keep = Path(out), set(keep)
        self._before: set[str] = set()

    def mark(self) -> None:
        self._before = {p.name for p in self.out.iterdir()}

    def undo(self) -> list[str]:
        """Remove what was added; returns the removed names (sorted)."""
        added = sorted({p.name for p in self.out.iterdir()} - self._before - self.keep)
        for name in added:
            path = self.out / name
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)
        return added


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file (``sdt_core.file_hash``: standard library, so Blender's own Python runs it)."""
    from sdt_core.file_hash import file_sha256

    return file_sha256(path)


def checksums(outputs: Mapping[str, str]) -> dict[str, str]:
    """``{kind: sha256}`` of each output file, recorded in the summary so ``--resume`` can tell a complete one."""
    return {kind: sha256(Path(path)) for kind, path in outputs.items()}


def _intact(entry: Mapping[str, Any]) -> bool:
    outputs, sums = entry.get("outputs"), entry.get("sha256")
    if not isinstance(outputs, dict) or not isinstance(sums, dict) or set(outputs) != set(sums):
        return False
    for kind, path in outputs.items():
        try:
            if sha256(Path(path)) != sums[kind]:
                return False
        except (OSError, TypeError):
            return False
    return True


def summary_files(out: Path) -> list[Path]:
    """Every ``summary*.json`` of earlier runs in OUT, oldest first."""
    found = [p for p in Path(out).glob(f"{SUMMARY_STEM}*{SUMMARY_SUFFIX}") if p.is_file()]
    return sorted(found, key=lambda p: p.stat().st_mtime)


def resumable(out: Path, request: Mapping[str, Any]) -> dict[tuple[str, str], dict]:
    """Earlier results that ``--resume`` keeps: (audio path, audio sha256) -> the summary entry of a complete take.

    Keyed by path and content both: two speech files with the same bytes are two takes, and a file changed since
    is done again.

    A take counts when its run's ``request`` equals this one (rig, map, model, template, seed, frame rate,
    settings, outputs asked for, Blender version, with the files' hashes), it is ``ok``, and every output it lists
    still exists with the hash recorded for it. Unreadable summaries are passed over.
    """
    kept: dict[tuple[str, str], dict] = {}
    for path in summary_files(out):
        try:
            summary = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if not isinstance(summary, dict) or summary.get("request") != dict(request):
            continue
        for entry in summary.get("takes", []):
            if isinstance(entry, dict) and entry.get("ok") and entry.get("audio_sha256") and _intact(entry):
                kept[(str(entry.get("audio")), entry["audio_sha256"])] = entry
    return kept
