"""``python -m sdt_core worker REQUEST.json``: the core as a separate process, for a Blender without torch.

The add-on writes a request (JSON), starts the project's Python with it and reads JSON lines on stdout:
``{"progress": [done, total], "stage": "..."}`` while it works, then ``{"result": "<path>"}`` or
``{"error": "<message>"}``. The result is a take file (see docs/take_format.md); a request with a ``rig`` gets the
lifted tracks beside it (``<take>.lifted.npz``). The process exits 0 on success, 2 on a user-facing error.

A request ``{"task": "write_usd", "scene": "<scene.npz>", "output": "<file.usd>"}`` writes a skeleton scene saved
by the add-on (``sdt_core.usdskel.SkelScene``) as UsdSkel instead, with the same replies; the result is the USD
file (see docs/usd_export.md). A request without ``task``, or with ``"task": "generate"``, is a generation.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import SdtError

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
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown or "audio" not in data or "output" not in data:
            raise SdtError(f"bad worker request {where}: unknown keys {unknown}, or 'audio'/'output' missing")
        return cls(**data)


@dataclass(frozen=True)
class UsdRequest:
    """``{"task": "write_usd", "scene": ..., "output": ...}``: a saved SkelScene -> a UsdSkel file."""

    scene: str
    output: str

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str | Path) -> UsdRequest:
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown or "scene" not in data or "output" not in data:
            raise SdtError(f"bad write_usd request {where}: unknown keys {unknown}, or 'scene'/'output' missing")
        return cls(**data)


def read_request(path: str | Path) -> WorkerRequest | UsdRequest:
    """The request in a JSON file: a generation (no ``task``, or ``"generate"``) or a ``"write_usd"``."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise SdtError(f"cannot read worker request {path}: {exc}") from exc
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


def run_request(request: WorkerRequest, progress: Callable[[str, int, int], None] = _emit_progress) -> Path:
    """Generate (and lift) as asked; returns the take file written.

    ``progress(stage, done, total)`` reports each step: JSON lines on stdout by default; the add-on's in-process
    mode passes its own.
    """
    from .checkpoint import load_model, model_id
    from .generate import generate_take
    from .paths import resolve_model_path
    from .takefile import save_take
    from .templates import TemplateChoice

    model_file = resolve_model_path(request.model or None)
    progress("loading model", 0, 1)
    model = load_model(model_file)
    take = generate_take(model, request.audio, template=TemplateChoice.parse(request.template), seed=request.seed,
                         model_id=model_id(model_file),
                         progress=lambda done, total: progress("generating", done, total))
    out = save_take(take, request.output)
    if request.rig is not None:
        from .lifting.io import lift_take_file

        progress("lifting", 0, 1)
        lift_take_file(take, request.rig, out.with_suffix(".lifted.npz"), fps=request.fps or take.fps,
                       smoothing=request.smoothing, strength=request.strength)
    return out


def write_usd_request(scene_path: str | Path, output: str | Path,
                      progress: Callable[[str, int, int], None] = _emit_progress) -> Path:
    """Load the skeleton scene the add-on saved and write it as UsdSkel; returns the USD file written.

    The add-on calls this in-process where its Python has ``pxr`` and through the worker otherwise.
    """
    from .usdskel.scene import SkelScene
    from .usdskel.writer import write_usd

    progress("writing USD", 0, 1)
    out = write_usd(SkelScene.load(scene_path), output)
    progress("writing USD", 1, 1)
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        _emit(error="usage: python -m sdt_core worker REQUEST.json")
        return 2
    try:
        request = read_request(argv[0])
        if isinstance(request, UsdRequest):
            out = write_usd_request(request.scene, request.output)
        else:
            out = run_request(request)
    except SdtError as exc:
        _emit(error=str(exc))
        return 2
    _emit(result=str(out))
    return 0
