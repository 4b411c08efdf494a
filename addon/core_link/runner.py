"""Runs the core (speech -> take -> lifted tracks) for the add-on, without blocking Blender; bpy-free.

Two modes, chosen by :func:`start`:

* **in-process** when Blender's own Python can ``import torch, sdt_core`` (the bpy-module virtual environment):
  the work runs in a thread;
* **subprocess** otherwise (a Blender binary, whose Python has no torch): ``python -m sdt_core worker REQUEST.json``
  with the core's Python (:func:`find_core_python`), read by a thread into a queue.

Either way the caller polls :meth:`Job.poll` (non-blocking) from a timer, or calls :meth:`Job.wait`.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import shutil
import signal
import subprocess
import threading
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .core_path import ADDON_DIR, ensure_importable, source_repo

log = logging.getLogger(__name__)

ENV_PYTHON = "SDT_PYTHON"
ENV_FORCE_SUBPROCESS = "SDT_FORCE_SUBPROCESS"  # "1": never run in-process (tests of the subprocess path)
ENV_ONESHOT = "SDT_WORKER_ONESHOT"  # "1": a fresh worker process per request, no warm worker (core_server)
_CHECK = "import sdt_core, torch"


class RunnerError(Exception):
    """The core could not run or failed; the message is meant for the user."""


@dataclass(frozen=True)
class Request:
    """What the worker should do (the fields of ``sdt_core.worker.WorkerRequest``)."""

    audio: str
    output: str
    model: str = ""
    template: str = "random"
    seed: int | None = None
    rig: dict[str, Any] | None = None
    fps: float = 0.0
    smoothing: float = 0.5
    strength: float = 1.0


@dataclass(frozen=True)
class UsdRequest:
    """Write a USD file from a saved ``SkelScene`` (the worker's ``write_usd`` task)."""

    scene: str
    output: str
    task: str = "write_usd"


@dataclass
class Progress:
    stage: str = "starting"
    done: int = 0
    total: int = 1

    @property
    def fraction(self) -> float:
        return min(max(self.done / self.total, 0.0), 1.0) if self.total > 0 else 0.0


def _can_import_core(python: str) -> bool:
    try:
        proc = subprocess.run([python, "-c", _CHECK], capture_output=True, timeout=120, cwd=worker_cwd())
    except (OSError, subprocess.SubprocessError):
        return False
    return proc.returncode == 0


def worker_cwd() -> str | None:
    repo = source_repo()
    return str(repo) if repo is not None else None


def python_candidates(preference: str = "") -> list[tuple[str, str]]:
    """(where it came from, path) in the order they are tried."""
    found: list[tuple[str, str]] = []
    if preference:
        found.append(("preferences", preference))
    if os.environ.get(ENV_PYTHON):
        found.append((f"${ENV_PYTHON}", os.environ[ENV_PYTHON]))
    for base in (ADDON_DIR.parent, ADDON_DIR):
        for rel in (".venv/bin/python", ".venv/Scripts/python.exe"):
            if (base / rel).is_file():
                found.append(("the .venv beside the add-on", str(base / rel)))
    on_path = shutil.which("python3") or shutil.which("python")
    if on_path:
        found.append(("PATH", on_path))
    return found


_VERIFIED: dict[tuple, str] = {}  # candidate list -> the Python that passed the import check (it takes ~1.5 s)


def find_core_python(preference: str = "") -> str:
    """The first candidate that can ``import sdt_core, torch``; an explicit preference or $SDT_PYTHON must work.

    The answer is remembered for the same candidate list while that Python still exists, so that pressing
    "Generate" again does not freeze Blender for the import check.
    """
    candidates = python_candidates(preference)
    key = tuple(candidates)
    known = _VERIFIED.get(key)
    if known is not None and Path(known).is_file():
        return known
    tried = []
    for origin, python in candidates:
        if _can_import_core(python):
            _VERIFIED[key] = python
            return python
        tried.append(f"{python} ({origin})")
        if origin in ("preferences", f"${ENV_PYTHON}"):
            raise RunnerError(f"the core Python {python} from {origin} cannot run '{_CHECK}'; fix the path or "
                              "install the project there (pip install -e .)")
    raise RunnerError("no Python with the SDT core found; tried: " + (", ".join(tried) or "nothing")
                      + f". Set the add-on preference 'Core Python' or ${ENV_PYTHON} to the project's "
                      ".venv/bin/python")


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


@dataclass
class Job:
    """One running generation. ``poll()`` drains progress; ``result`` / ``error`` are set when it ends."""

    mode: str
    progress: Progress = field(default_factory=Progress)
    result: str | None = None
    error: str | None = None
    _queue: queue.Queue = field(default_factory=queue.Queue)
    _proc: subprocess.Popen | None = None
    _threads: list[threading.Thread] = field(default_factory=list)
    _stderr: deque = field(default_factory=lambda: deque(maxlen=20))
    _cancelled: threading.Event = field(default_factory=threading.Event)
    _finished: bool = False

    @property
    def finished(self) -> bool:
        return self._finished

    def poll(self) -> bool:
        """Handle every message waiting (never blocks); True once the job has ended (result or error set)."""
        while not self._finished:
            try:
                message = self._queue.get_nowait()
            except queue.Empty:
                break
            self._handle(message)
        return self._finished

    def wait(self, timeout: float | None = None) -> None:
        """Block until the job ends (background mode)."""
        while not self._finished:
            try:
                message = self._queue.get(timeout=timeout)
            except queue.Empty as exc:
                self.cancel()
                raise RunnerError(f"the core did not finish within {timeout} s") from exc
            self._handle(message)

    def _handle(self, message: dict[str, Any]) -> None:
        if "progress" in message:
            done, total = message["progress"]
            self.progress = Progress(str(message.get("stage", "")), int(done), int(total))
        if "result" in message:
            self.result = str(message["result"])
        if "error" in message:
            self.error = str(message["error"])
        if "_exit" in message:
            self._finish(int(message["_exit"]))

    def _finish(self, code: int) -> None:
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=5)
        # the stderr reader may have queued nothing more; drain result/error lines that arrived before the exit
        while True:
            try:
                message = self._queue.get_nowait()
            except queue.Empty:
                break
            if "_exit" not in message:
                self._handle(message)
        if self._cancelled.is_set():
            self.error = self.error or "cancelled"
        elif self.result is None and self.error is None:
            tail = "\n".join(self._stderr) or "(no output)"
            self.error = f"the core process crashed (exit code {code}); last output:\n{tail}"
        elif code != 0 and self.error is None:
            self.error = f"the core process exited with code {code}"
        self._finished = True

    def cancel(self) -> None:
        """Stop the work: terminate the worker process (in-process work stops at its next progress call)."""
        self._cancelled.set()
        proc = self._proc
        if proc is not None and proc.poll() is None:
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

    @property
    def cancelled(self) -> bool:
        return self._cancelled.is_set()


def _read_stdout(proc: subprocess.Popen, out: queue.Queue, stderr: deque) -> None:
    assert proc.stdout is not None
    for line in proc.stdout:
        line = line.strip()
        if not line:
            continue
        try:
            message = json.loads(line)
        except ValueError:
            stderr.append(line)  # a stray print: keep it for the crash report
            continue
        if isinstance(message, dict):
            out.put(message)


def read_stderr(proc: subprocess.Popen, stderr: deque) -> None:
    assert proc.stderr is not None
    for line in proc.stderr:
        if line.strip():
            stderr.append(line.rstrip())


def worker_env() -> dict[str, str]:
    """The worker's environment: this one, plus the source checkout on PYTHONPATH when the add-on runs from one."""
    env = dict(os.environ)
    repo = source_repo()
    if repo is not None:  # a source checkout: the worker imports the same sdt_core as the add-on
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(repo), env.get("PYTHONPATH", "")) if p)
    return env


def start_subprocess(request: Request | UsdRequest, python: str, request_path: Path) -> Job:
    """A one-shot worker process for ``request`` (``python -m sdt_core worker REQUEST.json``)."""
    request_path.write_text(json.dumps(asdict(request)))
    env = worker_env()
    try:
        proc = subprocess.Popen([python, "-m", "sdt_core", "worker", str(request_path)], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True, env=env,
                                cwd=worker_cwd(), start_new_session=hasattr(os, "killpg"))
    except OSError as exc:
        raise RunnerError(f"cannot start the core Python {python}: {exc}") from exc
    job = Job(mode="subprocess", _proc=proc)

    def watch() -> None:
        readers = [threading.Thread(target=_read_stdout, args=(proc, job._queue, job._stderr), daemon=True),
                   threading.Thread(target=read_stderr, args=(proc, job._stderr), daemon=True)]
        for reader in readers:
            reader.start()
        for reader in readers:
            reader.join()
        job._queue.put({"_exit": proc.wait()})

    watcher = threading.Thread(target=watch, name="sdt-worker-watch", daemon=True)
    job._threads.append(watcher)
    watcher.start()
    return job


class _Cancelled(Exception):
    pass


def start_in_process(request: Request) -> Job:
    """The worker's steps (``sdt_core.worker.run_request``, with progress to the job's queue) in a thread here."""
    job = Job(mode="in-process")

    def progress(stage: str, done: int, total: int) -> None:
        if job._cancelled.is_set():
            raise _Cancelled
        job._queue.put({"stage": stage, "progress": [done, total]})

    def work() -> None:
        code = 0
        try:
            from sdt_core.errors import SdtError
            from sdt_core.worker.serve import WorkerRequest, run_request

            try:
                out = run_request(WorkerRequest(**asdict(request)), progress=progress)
                job._queue.put({"result": str(out)})
            except SdtError as exc:
                job._queue.put({"error": str(exc)})
                code = 2
        except _Cancelled:
            code = 1
        except Exception as exc:  # reported like a crashed worker, with the traceback logged
            log.exception("in-process generation failed")
            job._queue.put({"error": f"the core failed: {type(exc).__name__}: {exc}"})
            code = 1
        job._queue.put({"_exit": code})

    thread = threading.Thread(target=work, name="sdt-generate", daemon=True)
    job._threads.append(thread)
    thread.start()
    return job


def start(request: Request, work_dir: Path, python_preference: str = "") -> Job:
    """Start a generation: in-process when possible, else the core's Python as a worker process."""
    if in_process_available():
        return start_in_process(request)
    python = find_core_python(python_preference)
    log.debug("core Python: %s", python)
    return _start_worker(request, python, work_dir / "request.json")


def _start_worker(request: Request | UsdRequest, python: str, request_path: Path) -> Job:
    """The warm worker of ``python`` when it is free (``core_server``), else a one-shot worker process."""
    if os.environ.get(ENV_ONESHOT) != "1":
        from . import warm_worker

        job = warm_worker.submit(request, python)
        if job is not None:
            return job
    return start_subprocess(request, python, request_path)


def usd_in_process_available() -> bool:
    """True when this Python can import the USD bindings (``pxr``: usd-core, or the one Blender 4+ ships)."""
    if os.environ.get(ENV_FORCE_SUBPROCESS) == "1":
        return False
    ensure_importable()
    from sdt_core.errors import SdtError
    from sdt_core.usdskel.writer import import_pxr  # sets how USD writes new files before pxr starts

    try:
        import_pxr()
    except SdtError:
        return False
    return True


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
    job = _start_worker(UsdRequest(scene=str(scene_path), output=str(output)), python, work_dir / "usd.json")
    job.wait(timeout=timeout)
    if job.error is not None or job.result is None:
        raise RunnerError(f"USD export failed: {job.error}")
    return Path(job.result)


def lifted_path(take_path: str) -> Path:
    """Where the worker wrote the lifted tracks of a take."""
    return Path(take_path).with_suffix(".lifted.npz")


__all__ = [
    "ENV_PYTHON",
    "Job",
    "Progress",
    "Request",
    "RunnerError",
    "UsdRequest",
    "find_core_python",
    "in_process_available",
    "lifted_path",
    "python_candidates",
    "start",
    "usd_in_process_available",
    "write_usd",
]
