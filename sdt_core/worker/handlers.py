"""What the worker does for each request: generate a take (and lift it onto the rig), or write a USD file.

The serving loop (``serve.py``) and the add-on's in-process mode both call :func:`handle`; ``progress(stage, done,
total)`` reports each step (JSON lines on stdout in the worker, the job's queue in-process). torch and the model
load lazily, on the first generation.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from .protocol import GenerateRequest, Request, UsdRequest

ProgressFn = Callable[[str, int, int], None]  # (stage, done, total)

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


def generate(request: GenerateRequest, progress: ProgressFn) -> Path:
    """Generate the take (and lift it when the request has a rig); returns the take file written."""
    from ..data import resolve_model_path
    from ..formats.checkpoint import load_model, model_id
    from ..formats.take_file import save_take
    from ..inference.generate_file import generate_take

    model_file = resolve_model_path(request.model or None)
    progress("loading model", 0, 1)
    model = _cached_model(model_file, load_model)
    take = generate_take(model, request.audio, template=request.template, seed=request.seed,
                         model_id=model_id(model_file),
                         progress=lambda done, total: progress("generating", done, total))
    out = save_take(take, request.output)
    if request.lifted is not None:
        from ..lifting.take_files import lift_take_file

        progress("lifting", 0, 1)
        lift_take_file(take, request.rig, request.lifted, fps=request.fps or take.fps,
                       smoothing=request.smoothing, strength=request.strength)
    return out


def write_usd(request: UsdRequest, progress: ProgressFn) -> Path:
    """Load the skeleton scene the add-on saved and write it as UsdSkel; returns the USD file written.

    The add-on calls the writer itself where its Python has ``pxr`` and sends this request otherwise.
    """
    from ..usdskel.scene import SkelScene
    from ..usdskel.writer import write_usd as write

    progress("writing USD", 0, 1)
    out = write(SkelScene.load(request.scene), request.output)
    progress("writing USD", 1, 1)
    return Path(out)


def handle(request: Request, progress: ProgressFn) -> Path:
    """Do what ``request`` asks; returns the file written. Errors meant for the user are ``SdtError``."""
    if isinstance(request, UsdRequest):
        return write_usd(request, progress)
    return generate(request, progress)
