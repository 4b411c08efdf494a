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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from sdt_core.worker.protocol import (
    Failure,
    GenerateRequest,
    PreviewRequest,
    Progress,
    Request,
    Result,
    UsdRequest,
    write_request,
)

from . import warm_worker
from .discovery import ENV_PYTHON, find_core_python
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


def preview_in_process_available() -> bool:
    """True when this Python can also write videos (PyAV) and draw them (OpenCV): the 2-D preview runs here."""
    if not in_process_available():
        return False
    try:
        import av  # noqa: F401
        import cv2  # noqa: F401
    except ImportError:
        return False
    return True


IN_PROCESS, WORKER, NUMPY = "in-process", "worker", "numpy"


@dataclass(frozen=True)
class PathChoice:
    """Which path a generation takes (``IN_PROCESS``, ``WORKER`` or ``NUMPY``), the core Python of a worker, and
    why, in words for the user (the preferences' "Check setup" shows it)."""

    kind: str
    python: str | None
    reason: str


def choose_path(python_preference: str = "") -> PathChoice:
    """torch here, else a core Python that is set or found, else the numpy engine here.

    A core Python set in the preferences or ``$SDT_PYTHON`` that cannot run the core is an error (RunnerError), not
    a quiet switch to the slower numpy engine.
    """
    if in_process_available():
        return PathChoice(IN_PROCESS, None, "Blender's Python has torch and the full core")
    try:
        python = find_core_python(python_preference)
    except RunnerError:
        if python_preference or os.environ.get(ENV_PYTHON):
            raise
        return PathChoice(NUMPY, None, "Blender's Python has no torch and no core Python is set or found")
    return PathChoice(WORKER, python, f"Blender's Python has no torch and the core Python {python} can run the core")


def start(request: GenerateRequest, work_dir: Path, python_preference: str = "") -> Job:
    """Start a generation on the path :func:`choose_path` picks."""
    choice = choose_path(python_preference)
    log.debug("generation path: %s (%s)", choice.kind, choice.reason)
    if choice.kind == IN_PROCESS:
        return start_in_process(request)
    if choice.kind == WORKER:
        return start_worker(request, choice.python, work_dir / "request.json")
    return start_numpy(request)


def start_preview(request: PreviewRequest, work_dir: Path, python_preference: str = "") -> Job:
    """Write a take's 2-D preview: here when this Python has the core, PyAV and OpenCV, else in the core's Python.

    The numpy engine cannot: the preview needs PyAV and OpenCV, which only the core's environment has.
    """
    if preview_in_process_available():
        return start_in_process(request)
    try:
        python = find_core_python(python_preference)
    except RunnerError as exc:
        raise RunnerError(f"the 2-D preview needs the core Python (PyAV, OpenCV): {exc}") from exc
    return start_worker(request, python, work_dir / "preview.json")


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
    def handle(progress: Callable[[str, int, int], None]) -> Path:
        from sdt_core.worker.handlers import handle

        return handle(request, progress)

    return _start_thread(handle, "in-process")


def start_numpy(request: GenerateRequest) -> Job:
    """The numpy engine (``sdt_core.numpy_engine.handler``) in a thread here: no torch, no core Python."""
    def handle(progress: Callable[[str, int, int], None]) -> Path:
        from sdt_core.numpy_engine.handler import generate

        return generate(request, progress)

    return _start_thread(handle, NUMPY)


def _start_thread(handle: Callable[[Callable[[str, int, int], None]], Path], mode: str) -> Job:
    """``handle(progress)`` in a thread, its result, error and progress reported to the returned job."""
    job = Job(mode=mode)

    def progress(stage: str, done: int, total: int) -> None:
        if job.cancelled:
            raise _Cancelled
        job.put(Progress(stage, done, total))

    def work() -> None:
        code = 0
        try:
            from sdt_core.errors import SdtError

            try:
                job.put(Result(str(handle(progress))))
            except SdtError as exc:
                job.put(Failure(str(exc)))
                code = 2
        except _Cancelled:
            code = 1
        except Exception as exc:  # reported like a crashed worker, with the traceback logged
            log.exception("%s generation failed", mode)
            job.put(Failure(f"the core failed: {type(exc).__name__}: {exc}"))
            code = 1
        job.put_exit(code)

    threading.Thread(target=work, name=f"sdt-generate-{mode}", daemon=True).start()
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
