"""A request being worked on (``Job``): fed replies by whoever runs it, polled by the operator; bpy-free.

Whoever runs the request (a reader thread of a worker process, the warm worker's reader, or the thread of the
in-process mode) calls :meth:`Job.put` for each reply (``sdt_core.worker.protocol``: Progress, Result, Failure)
and :meth:`Job.put_exit` once, last, when the work has ended. Blender's side calls :meth:`Job.poll` from a timer
(never blocks) or :meth:`Job.wait`; ``progress``, ``result`` and ``error`` then say where it stands.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import threading
from collections import deque
from dataclasses import dataclass

from sdt_core.worker.protocol import Failure, Progress, Reply, Result

from .errors import RunnerError

OUTPUT_LINES = 20  # the worker's last output lines kept for a crash report


@dataclass(frozen=True)
class _Exit:
    code: int


class Job:
    """One request, run by a worker process (``process``) or a thread here; ends with ``result`` or ``error``."""

    def __init__(self, mode: str, process: subprocess.Popen | None = None,
                 output: deque[str] | None = None) -> None:
        self.mode = mode  # "in-process" (torch), "numpy" (the numpy engine), "subprocess" (one-shot) or
        # "subprocess (warm)"
        self.progress = Progress()
        self.stages: list[str] = []  # every stage reported so far, in order (a poll may take several at once)
        self.result: str | None = None  # the file written
        self.error: str | None = None  # a message for the user
        self._process = process
        self._output: deque[str] = output if output is not None else deque(maxlen=OUTPUT_LINES)
        self._queue: queue.Queue[Reply | _Exit] = queue.Queue()
        self._cancelled = threading.Event()
        self._finished = False

    @property
    def process(self) -> subprocess.Popen | None:
        """The worker process doing the work (None in-process)."""
        return self._process

    @property
    def output(self) -> deque[str]:
        """The worker's last lines that were not replies (stderr, stray prints); readers append to it."""
        return self._output

    @property
    def finished(self) -> bool:
        return self._finished

    @property
    def cancelled(self) -> bool:
        return self._cancelled.is_set()

    # --- fed by the thread running the request -----------------------------------------------------------------

    def put(self, reply: Reply) -> None:
        """A reply of the worker (thread-safe)."""
        self._queue.put(reply)

    def put_exit(self, code: int) -> None:
        """The work has ended with exit status ``code`` (the last call; thread-safe)."""
        self._queue.put(_Exit(code))

    # --- read by Blender's side --------------------------------------------------------------------------------

    def poll(self) -> bool:
        """Handle every message waiting (never blocks); True once the job has ended (result or error set)."""
        while not self._finished:
            try:
                message = self._queue.get_nowait()
            except queue.Empty:
                break
            self._take(message)
        return self._finished

    def wait(self, timeout: float | None = None) -> None:
        """Block until the job ends (background mode); RunnerError (and the job cancelled) after ``timeout`` s."""
        while not self._finished:
            try:
                message = self._queue.get(timeout=timeout)
            except queue.Empty as exc:
                self.cancel()
                raise RunnerError(f"the core did not finish within {timeout} s") from exc
            self._take(message)

    def cancel(self) -> None:
        """Stop the work: terminate the worker process (in-process work stops at its next progress report)."""
        self._cancelled.set()
        proc = self._process
        if proc is None or proc.poll() is not None:
            return
        if hasattr(os, "killpg"):  # the worker runs in its own session: stop its children too
            try:
                os.killpg(proc.pid, signal.SIGTERM)
            except OSError:
                proc.terminate()
        else:
            proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()

    def _take(self, message: Reply | _Exit) -> None:
        if isinstance(message, Progress):
            self.progress = message
            if message.stage and (not self.stages or self.stages[-1] != message.stage):
                self.stages.append(message.stage)
        elif isinstance(message, Result):
            self.result = message.path
        elif isinstance(message, Failure):
            self.error = message.message
        else:
            self._end(message.code)

    def _end(self, code: int) -> None:
        if self._cancelled.is_set():
            self.error = self.error or "cancelled"
        elif self.result is None and self.error is None:
            tail = "\n".join(self._output) or "(no output)"
            self.error = f"the core process crashed (exit code {code}); last output:\n{tail}"
        elif code != 0 and self.error is None:
            self.error = f"the core process exited with code {code}"
        self._finished = True


__all__ = ["Job", "Progress"]
