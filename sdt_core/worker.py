"""``python -m sdt_core worker REQUEST.json``: the core as a separate process, for a Blender without torch.

The add-on writes a request (JSON), starts the project's Python with it and reads JSON lines on stdout:
``{"progress": [done, total], "stage": "..."}`` while it works, then ``{"result": "<path>"}`` or
``{"error": "<message>"}``. The result is a take file (see docs/take_format.md); a request with a ``rig`` gets the
lifted tracks beside it (``<take>.lifted.npz``). The process exits 0 on success, 2 on a user-facing error.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import SdtError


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
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise SdtError(f"cannot read worker request {path}: {exc}") from exc
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown or "audio" not in data or "output" not in data:
            raise SdtError(f"bad worker request {path}: unknown keys {unknown}, or 'audio'/'output' missing")
        return cls(**data)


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


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        _emit(error="usage: python -m sdt_core worker REQUEST.json")
        return 2
    try:
        out = run_request(WorkerRequest.read(argv[0]))
    except SdtError as exc:
        _emit(error=str(exc))
        return 2
    _emit(result=str(out))
    return 0
