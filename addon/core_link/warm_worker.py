"""The warm worker: one ``python -m sdt_core worker --serve`` process per core Python, kept for the session.

A Blender without torch runs the core in the project's Python. Starting that process costs Python, torch and the
model (1.5-2 s here) on every take; the warm worker pays it once. ``submit`` sends a request line with an id and
returns a ``runner.Job`` fed by this worker's reader thread; the job ends on the request's ``result`` / ``error``
line. Cancelling a job terminates the worker (the next request starts a new one), so Esc stays immediate. The
worker exits by itself after ``IDLE_EXIT_S`` without requests or when Blender goes (its stdin closes).
``submit`` returns None while the worker is busy; the runner then starts a one-shot process. bpy-free.
"""

from __future__ import annotations

import atexit
import json
import logging
import os
import subprocess
import threading
from collections import deque
from dataclasses import asdict

from . import runner

log = logging.getLogger(__name__)

IDLE_EXIT_S = 900.0


class CoreServer:
    """One warm worker process and the job it is working on."""

    def __init__(self, python: str) -> None:
        self.python = python
        try:
            self.proc = subprocess.Popen(
                [python, "-m", "sdt_core", "worker", "--serve", "--idle-exit", f"{IDLE_EXIT_S:g}"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                env=runner.worker_env(), cwd=runner.worker_cwd(), start_new_session=hasattr(os, "killpg"))
        except OSError as exc:
            raise runner.RunnerError(f"cannot start the core Python {python}: {exc}") from exc
        self._lock = threading.Lock()
        self._job: runner.Job | None = None
        self._id = 0
        self._stderr: deque = deque(maxlen=20)
        threading.Thread(target=self._read_stdout, name="sdt-core-server", daemon=True).start()
        threading.Thread(target=runner.read_stderr, args=(self.proc, self._stderr), name="sdt-core-server-err",
                         daemon=True).start()

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    @property
    def busy(self) -> bool:
        return self._job is not None

    def submit(self, request) -> runner.Job | None:
        """Send ``request``; its Job, or None when busy or the process has gone (the caller starts another)."""
        with self._lock:
            if self._job is not None or not self.alive:
                return None
            self._id += 1
            job = runner.Job(mode="subprocess (warm)", _proc=self.proc, _stderr=self._stderr)
            self._job = job
            request_id = self._id
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(json.dumps({"id": request_id, **asdict(request)}) + "\n")
            self.proc.stdin.flush()
        except OSError:  # it exited (idle) just now
            with self._lock:
                self._job = None
            return None
        return job

    def _read_stdout(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            try:
                message = json.loads(line)
            except ValueError:
                if line.strip():
                    self._stderr.append(line.rstrip())  # a stray print: kept for a crash report
                continue
            if not isinstance(message, dict):
                continue
            with self._lock:
                job, current = self._job, self._id
            if job is None or message.pop("id", None) != current:
                continue
            job._queue.put(message)
            if "result" in message or "error" in message:
                with self._lock:
                    self._job = None
                job._queue.put({"_exit": 0 if "result" in message else 2})
        code = self.proc.wait()
        with self._lock:
            job, self._job = self._job, None
        if job is not None:  # it died (or was cancelled) during a request: the job reports it
            job._queue.put({"_exit": code})

    def close(self) -> None:
        """Let the worker finish (end of its input), then make sure it has gone."""
        if self.alive:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.close()
                self.proc.wait(timeout=3)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()


_SERVERS: dict[str, CoreServer] = {}
_POOL_LOCK = threading.Lock()


def submit(request, python: str) -> runner.Job | None:
    """``request`` on the warm worker of ``python`` (started if needed); None when that worker is busy."""
    for _ in range(2):  # a worker that has just gone is replaced once
        with _POOL_LOCK:
            server = _SERVERS.get(python)
            if server is None or not server.alive:
                server = _SERVERS[python] = CoreServer(python)
        if server.busy:
            return None
        job = server.submit(request)
        if job is not None:
            return job
    return None


def servers() -> dict[str, CoreServer]:
    """The warm workers (for tests and diagnostics)."""
    return dict(_SERVERS)


@atexit.register
def close_all() -> None:
    with _POOL_LOCK:
        for server in _SERVERS.values():
            server.close()
        _SERVERS.clear()
