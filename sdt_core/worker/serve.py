"""``python -m sdt_core worker REQUEST.json``: the core as a separate process, for a Blender without torch.

The add-on writes a request (JSON), starts the project's Python with it and reads JSON lines on stdout:
``{"progress": [done, total], "stage": "..."}`` while it works, then ``{"result": "<path>"}`` or
``{"error": "<message>"}``. The result is a take file (see docs/take_format.md); a request with a ``rig`` gets the
lifted tracks beside it (``<take>.lifted.npz``). The process exits 0 on success, 2 on a user-facing error.

A request ``{"task": "write_usd", "scene": "<scene.npz>", "output": "<file.usd>"}`` writes a skeleton scene saved
by the add-on (``sdt_core.usdskel.SkelScene``) as UsdSkel instead, with the same replies; the result is the USD
file (see docs/usd_export.md). A request without ``task``, or with ``"task": "generate"``, is a generation.

``python -m sdt_core worker --serve`` keeps one process warm for many requests (the add-on's runner uses it, so
torch and the model load once per Blender session, not once per take): each line on stdin is a request object
with an ``"id"``, each reply line carries that id, and a request ends with its ``result`` or ``error`` line. A
failed request does not end the process; end of input, or ``--idle-exit`` seconds without a request, does.
"""

from __future__ import annotations

import json
import sys
import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SdtError

TASK_GENERATE = "generate"
TASK_WRITE_USD = "write_usd"


@dataclass(frozen=True)
class WorkerRequest:
    audio: str
    output: str
    model: str = ""  # empty: the default model
    template: str = "random"
    seed: int | None = None
    rig: dict[str, Any] | None = None  # RigMeasurements.to_dict(), for lifting
    fps: float = 0.0  # scene frame rate for the lifted tracks (0: the take's own)
    smoothing: float = 0.5
    strength: float = 1.0

    @classmethod
    def read(cls, path: str | Path) -> WorkerRequest:
        request = read_request(path)
        if not isinstance(request, cls):
            raise SdtError(f"worker request {path} is not a generation (task {TASK_WRITE_USD!r})")
        return request

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str | Path) -> WorkerRequest:
        return _from_dict(cls, data, where, "worker request", ("audio", "output"))


@dataclass(frozen=True)
class UsdRequest:
    """``{"task": "write_usd", "scene": ..., "output": ...}``: a saved SkelScene -> a UsdSkel file."""

    scene: str
    output: str

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str | Path) -> UsdRequest:
        return _from_dict(cls, data, where, "write_usd request", ("scene", "output"))


def _from_dict(cls, data: dict[str, Any], where: str | Path, what: str, required: tuple[str, ...]):
    """``cls(**data)`` when ``data`` has every required key and no other than the dataclass's fields."""
    unknown = sorted(set(data) - set(cls.__dataclass_fields__))
    if unknown or any(key not in data for key in required):
        missing = "/".join(f"'{key}'" for key in required)
        raise SdtError(f"bad {what} {where}: unknown keys {unknown}, or {missing} missing")
    return cls(**data)


def read_request(path: str | Path) -> WorkerRequest | UsdRequest:
    """The request in a JSON file: a generation (no ``task``, or ``"generate"``) or a ``"write_usd"``."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SdtError(f"cannot read worker request {path}: {exc}") from exc
    return parse_request(data, path)


def parse_request(data: Any, path: str | Path) -> WorkerRequest | UsdRequest:
    """A decoded request object (``path`` names it in errors)."""
    if not isinstance(data, dict):
        raise SdtError(f"bad worker request {path}: expected a JSON object, got {type(data).__name__}")
    data = dict(data)
    task = data.pop("task", TASK_GENERATE)
    if task == TASK_GENERATE:
        return WorkerRequest.from_dict(data, path)
    if task == TASK_WRITE_USD:
        return UsdRequest.from_dict(data, path)
    raise SdtError(f"bad worker request {path}: unknown task {task!r}; expected {TASK_GENERATE!r} or "
                   f"{TASK_WRITE_USD!r}")


def _emit(**message: Any) -> None:
    sys.stdout.write(json.dumps(message) + "\n")
    sys.stdout.flush()


def _emit_progress(stage: str, done: int, total: int) -> None:
    _emit(stage=stage, progress=[done, total])


_MODELS: dict[tuple[str, int, int], Any] = {}  # (path, mtime, size) -> model, for the warm worker


def _cached_model(path: Path, load: Callable[[Path], Any]) -> Any:
    """The model in ``path``, loaded once while the file is unchanged (the last two kept)."""
    try:
        stat = Path(path).stat()
    except OSError:
        return load(path)  # load_model names the missing file
    key = (str(Path(path).resolve()), stat.st_mtime_ns, stat.st_size)
    if key not in _MODELS:
        while len(_MODELS) >= 2:
            _MODELS.pop(next(iter(_MODELS)))
        _MODELS[key] = load(path)
    return _MODELS[key]


def run_request(request: WorkerRequest, progress: Callable[[str, int, int], None] = _emit_progress) -> Path:
    """Generate (and lift) as asked; returns the take file written.

    ``progress(stage, done, total)`` reports each step: JSON lines on stdout by default; the add-on's in-process
    mode passes its own.
    """
    from ..data import resolve_model_path
    from ..formats.checkpoint import load_model, model_id
    from ..formats.take_file import save_take
    from ..inference.generate_file import generate_take
    from ..inference.template_choice import TemplateChoice

    model_file = resolve_model_path(request.model or None)
    progress("loading model", 0, 1)
    model = _cached_model(model_file, load_model)
    take = generate_take(model, request.audio, template=TemplateChoice.parse(request.template), seed=request.seed,
                         model_id=model_id(model_file),
                         progress=lambda done, total: progress("generating", done, total))
    out = save_take(take, request.output)
    if request.rig is not None:
        from ..lifting.take_files import lift_take_file

        progress("lifting", 0, 1)
        lift_take_file(take, request.rig, out.with_suffix(".lifted.npz"), fps=request.fps or take.fps,
                       smoothing=request.smoothing, strength=request.strength)
    return out


def write_usd_request(scene_path: str | Path, output: str | Path,
                      progress: Callable[[str, int, int], None] = _emit_progress) -> Path:
    """Load the skeleton scene the add-on saved and write it as UsdSkel; returns the USD file written.

    The add-on calls this in-process where its Python has ``pxr`` and through the worker otherwise.
    """
    from ..usdskel.scene import SkelScene
    from ..usdskel.writer import write_usd

    progress("writing USD", 0, 1)
    out = write_usd(SkelScene.load(scene_path), output)
    progress("writing USD", 1, 1)
    return out


def handle(request: WorkerRequest | UsdRequest,
           progress: Callable[[str, int, int], None] = _emit_progress) -> Path:
    """Do what a request asks: a generation or a USD write; returns the file written."""
    if isinstance(request, UsdRequest):
        return write_usd_request(request.scene, request.output, progress)
    return run_request(request, progress)


class _IdleExit:
    """Ends the process after ``seconds`` without a request (0: never); ``touch`` restarts the count."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self._timer: threading.Timer | None = None

    def touch(self, busy: bool) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if self.seconds > 0 and not busy:
            import os

            self._timer = threading.Timer(self.seconds, lambda: os._exit(0))
            self._timer.daemon = True
            self._timer.start()


def serve(lines=None, idle_exit: float = 0.0) -> int:
    """Answer request lines (see the module docstring) until the input ends; returns 0."""
    idle = _IdleExit(idle_exit)
    idle.touch(busy=False)
    for line in lines if lines is not None else sys.stdin:
        if not line.strip():
            continue
        idle.touch(busy=True)
        request_id = None
        try:
            data = json.loads(line)
            request_id = data.pop("id", None) if isinstance(data, dict) else None
            request = parse_request(data, f"request {request_id}")
            out = handle(request, lambda stage, done, total, i=request_id: _emit(id=i, stage=stage,
                                                                                  progress=[done, total]))
            _emit(id=request_id, result=str(out))
        except SdtError as exc:
            _emit(id=request_id, error=str(exc))
        except ValueError as exc:  # not JSON
            _emit(id=request_id, error=f"bad request line: {exc}")
        except Exception as exc:  # keep serving; the traceback goes to stderr for the crash report
            traceback.print_exc()
            _emit(id=request_id, error=f"the core failed: {type(exc).__name__}: {exc}")
        idle.touch(busy=False)
    return 0


def main(argv: list[str]) -> int:
    if argv[:1] == ["--serve"]:
        idle = 0.0
        if argv[1:2] == ["--idle-exit"] and len(argv) == 3 and argv[2].replace(".", "", 1).isdigit():
            idle = float(argv[2])
        elif len(argv) != 1:
            _emit(error="usage: python -m sdt_core worker --serve [--idle-exit SECONDS]")
            return 2
        return serve(idle_exit=idle)
    if len(argv) != 1:
        _emit(error="usage: python -m sdt_core worker REQUEST.json | --serve [--idle-exit SECONDS]")
        return 2
    try:
        out = handle(read_request(argv[0]))
    except SdtError as exc:
        _emit(error=str(exc))
        return 2
    _emit(result=str(out))
    return 0
