"""Runs a request of the core for the add-on without blocking Blender: in-process, on the warm worker, or one-shot.

:func:`start` picks the mode:

* **in-process** when Blender's own Python can ``import torch, sdt_core`` with its data (the bpy-module virtual
  environment): the worker's handler runs in a thread here;
* otherwise the core's Python (``discovery.find_core_python``) as a worker process: its **warm worker**
  (``warm_worker.py``) when that is free, else a **one-shot** ``python -m sdt_core worker REQUEST.json``.

Each returns a :class:`~.job.Job` to poll. :func:`write_usd` writes a USD file here when ``pxr`` imports and
through the worker otherwise. bpy-free.
"""

from __future__ import annotations

import logging
import os
import threading
from collections import deque
from pathlib import Path

from sdt_core.worker.protocol import Failure, GenerateRequest, Progress, Request, Result, UsdRequest, write_request

from . import warm_worker
from .discovery import find_core_python
from .errors import RunnerError
from .job import OUTPUT_LINES, Job
from .process import read_replies, read_stderr, start_worker_process

log = logging.getLogger(__name__)

ENV_FORCE_SUBPROCESS = "SDT_FORCE_SUBPROCESS"  # "1": never run in-process (tests of the worker path)
ENV_ONESHOT = "SDT_WORKER_ONESHOT"  # "1": a fresh worker process per request, no warm worker


def in_process_available() -> bool:
    """True when this Python (Blender's) has torch and a full sdt_core (with its data: the copy vendored into the
    add-on zip has Python files only, enough for the lifting but not for generation)."""
    if os.environ.get(ENV_FORCE_SUBPROCESS) == "1":
        return False
    try:
        import torch  # noqa: F401

        import sdt_core
    except ImportError:
        return False
    return (Path(sdt_core.__file__).parent / "data" / "speakers_stat.json").is_file()


def usd_in_process_available() -> bool:
    """True when this Python can import the USD bindings (``pxr``: usd-core, or the one Blender 4+ ships)."""
    if os.environ.get(ENV_FORCE_SUBPROCESS) == "1":
        return False
    from sdt_core.errors import SdtError
    from sdt_core.usdskel.writer import import_pxr  # sets how USD writes new files before pxr starts

    try:
        import_pxr()
    except SdtError:
        return False
    return True


def start(request: GenerateRequest, work_dir: Path, python_preference: str = "") -> Job:
    """Start a generation: in-process when possible, else in the core's Python (warm worker or one-shot)."""
    if in_process_available():
        return start_in_process(request)
    python = find_core_python(python_preference)
    log.debug("core Python: %s", python)
    return start_worker(request, python, work_dir / "request.json")


def start_worker(request: Request, python: str, request_path: Path) -> Job:
    """The warm worker of ``python`` when it is free, else a one-shot worker process (its request file at
    ``request_path``)."""
    if os.environ.get(ENV_ONESHOT) != "1":
        job = warm_worker.submit(request, python)
        if job is not None:
            return job
    return start_one_shot(request, python, request_path)


def start_one_shot(request: Request, python: str, request_path: Path) -> Job:
    """A worker process for ``request`` alone (``python -m sdt_core worker REQUEST.json``)."""
    write_request(request, request_path)
    proc = start_worker_process(python, [str(request_path)])
    job = Job(mode="subprocess", process=proc, output=deque(maxlen=OUTPUT_LINES))

    def watch() -> None:
        err = threading.Thread(target=read_stderr, args=(proc, job.output), daemon=True)
        err.start()
        read_replies(proc, lambda _id, reply: job.put(reply), job.output)
        err.join()
        job.put_exit(proc.wait())

    threading.Thread(target=watch, name="sdt-worker-watch", daemon=True).start()
    return job


class _Cancelled(Exception):
    """Raised from the progress report of in-process work once its job is cancelled."""


def start_in_process(request: Request) -> Job:
    """The worker's handler (``sdt_core.worker.handlers.handle``) in a thread here, reporting to the job."""
    job = Job(mode="in-process")

    def progress(stage: str, done: int, total: int) -> None:
        if job.cancelled:
            raise _Cancelled
        job.put(Progress(stage, done, total))

    def work() -> None:
        code = 0
        try:
            from sdt_core.errors import SdtError
            from sdt_core.worker.handlers import handle

            try:
                job.put(Result(str(handle(request, progress))))
            except SdtError as exc:
                job.put(Failure(str(exc)))
                code = 2
        except _Cancelled:
            code = 1
        except Exception as exc:  # reported like a crashed worker, with the traceback logged
            log.exception("in-process generation failed")
            job.put(Failure(f"the core failed: {type(exc).__name__}: {exc}"))
            code = 1
        job.put_exit(code)

    threading.Thread(target=work, name="sdt-generate", daemon=True).start()
    return job


def write_usd(scene, output: Path, work_dir: Path, python_preference: str = "", timeout: float = 600.0) -> Path:
    """Write ``scene`` (a ``SkelScene``) to ``output`` with ``sdt_core.usdskel``: here when ``pxr`` imports, else
    in the core's Python (which has usd-core). Raises RunnerError with the writer's message on failure."""
    if usd_in_process_available():
        from sdt_core.errors import SdtError
        from sdt_core.usdskel.writer import write_usd as write

        try:
            return Path(write(scene, output))
        except SdtError as exc:
            raise RunnerError(str(exc)) from exc
    python = find_core_python(python_preference)
    scene_path = work_dir / "scene.npz"
    scene.save(scene_path)
    job = start_worker(UsdRequest(scene=str(scene_path), output=str(output)), python, work_dir / "usd.json")
    job.wait(timeout=timeout)
    if job.error is not None or job.result is None:
        raise RunnerError(f"USD export failed: {job.error}")
    return Path(job.result)
