"""Starting a job off Blender's main thread, so that the first click never freezes the window.

Choosing the path (``launch.choose_path``) may import torch here or run the core Python once to check it, which
takes seconds the first time; :class:`StartingJob` does that and the start itself in a thread, and the modal
operator polls it like the job it becomes. A cancel that comes while it starts cancels the job as soon as it
exists. bpy-free.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

from .errors import RunnerError
from .job import Job

log = logging.getLogger(__name__)


class StartingJob:
    """``start()`` (which returns a :class:`Job`) run in a thread; :attr:`job` or :attr:`error` once it is done."""

    def __init__(self, start: Callable[[], Job]) -> None:
        self._start = start
        self.job: Job | None = None
        self.error: str | None = None
        self._cancelled = False
        self._thread = threading.Thread(target=self._run, name="sdt-start", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            job = self._start()
        except RunnerError as exc:
            self.error = str(exc)
            return
        except Exception as exc:  # a bug: reported to the user as a failed start, logged with its traceback
            log.exception("starting the generation failed")
            self.error = f"the core failed to start: {type(exc).__name__}: {exc}"
            return
        self.job = job
        if self._cancelled:  # cancelled while it started (cancel() may have missed the job)
            job.cancel()

    def done(self) -> bool:
        return not self._thread.is_alive()

    def cancel(self) -> None:
        """Cancel the job now if it exists, else as soon as it does."""
        self._cancelled = True
        if self.job is not None:
            self.job.cancel()

    def wait(self, timeout: float | None = None) -> Job:
        """The started job (background mode); raises RunnerError when the start failed or took too long."""
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise RunnerError(f"the core did not start within {timeout:g} s")
        if self.job is None:
            raise RunnerError(self.error or "the core did not start")
        return self.job


__all__ = ["StartingJob"]
