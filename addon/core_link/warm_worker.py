"""The warm worker: one ``python -m sdt_core worker --serve`` process per core Python, kept for the session.

A Blender without torch runs the core in the project's Python. Starting that process costs Python, torch and the
model (1.5-2 s here) on every take; the warm worker pays it once. ``submit`` sends a request line with an id and
returns a :class:`~.job.Job` that this worker's reader thread feeds; the job ends on the request's ``result`` /
``error`` line. Cancelling a job terminates the worker (the next request starts a new one), so Esc stays
immediate. The worker exits by itself after ``IDLE_EXIT_S`` without requests or when Blender goes (its stdin
closes). ``submit`` returns None while the worker is busy; ``launch`` then starts a one-shot process. bpy-free.
"""

from __future__ import annotations

import atexit
import contextlib
import logging
import subprocess
import threading
from collections import deque

from sdt_core.worker.protocol import Failure, Reply, Request, Result, request_line

from .job import OUTPUT_LINES, Job
from .process import read_replies, read_stderr, start_worker_process

log = logging.getLogger(__name__)

IDLE_EXIT_S = 900.0
MODE = "subprocess (warm)"


class WarmWorker:
    """One warm worker process and the job it is working on."""

    def __init__(self, python: str) -> None:
        self.python = python
        self.proc = start_worker_process(python, ["--serve", "--idle-exit", f"{IDLE_EXIT_S:g}"], stdin=True)
        self._lock = threading.Lock()
        self._job: Job | None = None
        self._id = 0
        self._output: deque[str] = deque(maxlen=OUTPUT_LINES)
        self._stderr = threading.Thread(target=read_stderr, args=(self.proc, self._output),
                                        name="sdt-warm-worker-err", daemon=True)
        self._stderr.start()
        threading.Thread(target=self._read, name="sdt-warm-worker", daemon=True).start()

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def busy(self) -> bool:
        return self._job is not None

    def submit(self, request: Request) -> Job | None:
        """Send ``request``; its Job, or None when busy or the process has gone (the caller starts another)."""
        with self._lock:
            if self._job is not None or not self.alive:
                return None
            self._id += 1
            try:
                self.proc.stdin.write(request_line(request, self._id))
                self.proc.stdin.flush()
            except (OSError, ValueError):  # it exited (idle) just now, and its input is closed
                return None
            self._job = Job(mode=MODE, process=self.proc, output=self._output)
            return self._job

    def _on_reply(self, request_id: int | None, reply: Reply) -> None:
        """A reply line: passed to the current job when it carries its id; a result or an error ends the job."""
        with self._lock:
            job = self._job if request_id == self._id else None
            if job is not None and isinstance(reply, Result | Failure):
                self._job = None
        if job is None:
            return
        job.put(reply)
        if isinstance(reply, Result | Failure):
            job.put_exit(0 if isinstance(reply, Result) else 2)

    def _read(self) -> None:
        read_replies(self.proc, self._on_reply, self._output)
        code = self.proc.wait()
        self._stderr.join(timeout=5)  # the last stderr lines belong in a crash report
        with self._lock:
            with contextlib.suppress(OSError):  # a broken pipe: the worker has gone anyway
                self.proc.stdin.close()
            job, self._job = self._job, None
        if job is not None:  # it died (or was cancelled) during a request: the job reports it
            job.put_exit(code)

    def close(self) -> None:
        """Let the worker finish (end of its input), then make sure it has gone."""
        if self.alive:
            try:
                with self._lock:
                    self.proc.stdin.close()
                self.proc.wait(timeout=3)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()


_WORKERS: dict[str, WarmWorker] = {}
_POOL_LOCK = threading.Lock()


def submit(request: Request, python: str) -> Job | None:
    """``request`` on the warm worker of ``python`` (started if needed); None when that worker is busy."""
    for _ in range(2):  # a worker that has just gone is replaced once
        with _POOL_LOCK:
            worker = _WORKERS.get(python)
            if worker is None or not worker.alive:
                worker = _WORKERS[python] = WarmWorker(python)
                log.debug("warm worker started: %s (pid %d)", python, worker.proc.pid)
        if worker.busy:
            return None
        job = worker.submit(request)
        if job is not None:
            return job
    return None


def workers() -> dict[str, WarmWorker]:
    """The warm workers by core Python (for tests and diagnostics)."""
    return dict(_WORKERS)


@atexit.register
def close_all() -> None:
    with _POOL_LOCK:
        for worker in _WORKERS.values():
            worker.close()
        _WORKERS.clear()
