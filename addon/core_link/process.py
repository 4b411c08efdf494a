"""Starting the core's worker processes and reading what they write; bpy-free.

A worker (``python -m sdt_core worker ...``) runs in its own session, so that cancelling a job ends the whole
process group. Its stdout carries reply lines (``sdt_core.worker.protocol``); any other line, and everything on
stderr, goes to a short tail kept for the crash report.
"""

from __future__ import annotations

import os
import subprocess
from collections import deque
from collections.abc import Callable

from sdt_core.worker.protocol import Reply, parse_reply

from .core_path import worker_cwd, worker_env
from .errors import RunnerError


def start_worker_process(python: str, args: list[str], *, stdin: bool = False) -> subprocess.Popen:
    """``python -m sdt_core worker ARGS`` with pipes for stdout and stderr (and stdin when ``stdin``)."""
    try:
        return subprocess.Popen([python, "-m", "sdt_core", "worker", *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, stdin=subprocess.PIPE if stdin else subprocess.DEVNULL,
                                text=True, env=worker_env(), cwd=worker_cwd(), start_new_session=hasattr(os, "killpg"))
    except OSError as exc:
        raise RunnerError(f"cannot start the core Python {python}: {exc}") from exc


def read_replies(proc: subprocess.Popen, on_reply: Callable[[int | None, Reply], None], tail: deque[str]) -> None:
    """Call ``on_reply(request id, reply)`` for each reply line on ``proc``'s stdout until it closes; other lines
    go to ``tail``."""
    assert proc.stdout is not None
    with proc.stdout:  # closed at its end: Blender runs for hours, its file descriptors should not pile up
        for line in proc.stdout:
            if not line.strip():
                continue
            try:
                parsed = parse_reply(line)
            except ValueError:
                tail.append(line.rstrip())  # a stray print: kept for the crash report
                continue
            if parsed is not None:
                on_reply(*parsed)


def read_stderr(proc: subprocess.Popen, tail: deque[str]) -> None:
    """Keep ``proc``'s stderr lines in ``tail`` until it closes."""
    assert proc.stderr is not None
    with proc.stderr:
        for line in proc.stderr:
            if line.strip():
                tail.append(line.rstrip())
