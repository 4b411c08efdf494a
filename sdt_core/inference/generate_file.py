"""Audio file -> take file: the one pipeline behind ``sdt generate``, the worker (add-on, batch) and ``sdt demo``.

:func:`generate_file` loads the model (:class:`ModelCache` keeps it, and its identity, while its file is
unchanged), chooses the template, generates the keypoints window by window (:func:`generate_take`) and writes the
take atomically. :func:`generate_take` is the in-memory step for callers that hold a model already (bench, tests).
"""

from __future__ import annotations

import secrets
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..audio.decode import audio_sha256, probe_audio, stream_probed
from ..data import resolve_model_path
from ..errors import CheckpointError, ConfigError
from ..formats.atomic import check_can_write, check_not_input
from ..formats.checkpoint import load_model, model_id
from ..formats.take_file import Take, save_take
from ..models.registry import generator_kwargs, is_stochastic
from ..models.sdt import SDTModel
from .keypoint_check import check_generated
from .template_choice import TemplateChoice, resolve_template
from .windows import WindowConfig, generate_normalised

StageProgress = Callable[[str, int, int], None]  # (stage, done, total): "loading model" 0/1, "generating" i/n


def new_seed() -> int:
    """A fresh random seed for a new take (recorded in the take, so it can be replayed)."""
    return secrets.randbelow(2**31)


@dataclass(frozen=True)
class LoadedModel:
    """A model and the file it came from; ``model_id`` is ``<name>-<sha256 prefix>`` of that file."""

    path: Path
    model: SDTModel
    model_id: str


def load_model_file(path: str | Path | None = None) -> LoadedModel:
    """The model in ``path`` (None: the shipped default model), loaded and identified (the file hashed once)."""
    file = resolve_model_path(path)
    model = load_model(file)
    return LoadedModel(file, model, model_id(file))


class ModelCache:
    """Models kept while their files are unchanged (same path, mtime and size), the last ``size`` files.

    The warm worker answers many requests with one model: loading it and hashing its file for the take's model id
    happen once per file version, not once per request.
    """

    def __init__(self, size: int = 2) -> None:
        self.size = size
        self._models: dict[tuple[str, int, int], LoadedModel] = {}

    def get(self, path: str | Path | None = None) -> LoadedModel:
        """The model in ``path`` (None: the default model), loaded now or earlier from the same file."""
        file = resolve_model_path(path)
        try:
            stat = file.stat()
        except OSError:
            return load_model_file(file)  # load_model names the missing file
        key = (str(file.resolve()), stat.st_mtime_ns, stat.st_size)
        if key not in self._models:
            while len(self._models) >= self.size:
                self._models.pop(next(iter(self._models)))
            self._models[key] = load_model_file(file)
        return self._models[key]


def generate_take(model: SDTModel, audio_path: str | Path, *, template: TemplateChoice | None = None,
                  seed: int | None = None, model_id: str = "", windows: WindowConfig | None = None,
                  progress: Callable[[int, int], None] | None = None, temperature: float | None = None) -> Take:
    """Generate keypoints for a speech file.

    Args:
        template: how to choose the template (default: a random row of the table, drawn from ``seed``).
        seed: makes the take reproducible; a fresh one is drawn when None.
        progress: called as ``progress(frames_done, frames_total)``.
        temperature: τ of a stochastic model's noise (MoGlow; default: the model's own); the noise is drawn
            from ``seed``, so seed and temperature replay a take.

    Returns:
        A :class:`Take` with ``(F, 121, 2)`` neck-relative pixel keypoints at the model's frame rate.
    """
    if model.generator is None:
        raise CheckpointError(f"model {model.config.name!r} is a pose VAE without a generator: it cannot make "
                              "keypoints from audio")
    audio_path = Path(audio_path)
    info = probe_audio(audio_path)  # once: the stream below decodes what was probed here
    seed = new_seed() if seed is None else int(seed)
    choice = template or TemplateChoice()
    table = model.template_table().numpy() if model.templates is not None else None
    resolved = resolve_template(choice, table, model.template_dim, seed, model.config.draw_rows)
    noise, description = None, resolved.record(info.duration)
    if temperature is not None and not (is_stochastic(model) and temperature > 0):
        raise ConfigError(f"temperature {temperature}: it must be positive and applies only to a stochastic model "
                          f"(moglow); model {model.config.name!r} is of family {model.config.family!r}")
    if is_stochastic(model):
        noise = generator_kwargs(model, generator=torch.Generator().manual_seed(seed), temperature=temperature)
        used = model.generator.cfg.temperature if temperature is None else float(temperature)
        description = {**description, "noise_seed": seed, "temperature": used}
    rates = model.config.audio  # the model's own frame and sample rates
    total = int(info.duration * rates.fps)
    report = (lambda done: progress(min(done, total), total)) if progress else None
    expected = round(info.frames * rates.sample_rate / info.sample_rate)
    normalised = generate_normalised(model, stream_probed(info, sample_rate=rates.sample_rate),
                                     resolved.plan, expected_samples=expected, windows=windows,
                                     progress=report, noise=noise)
    keypoints = model.to_pixels(normalised)  # (F, 121, 2)
    check_generated(keypoints, model.speaker, model.config.name)
    if progress:
        progress(total, total)
    return Take(keypoints=keypoints, fps=float(rates.fps),
                template=resolved.vector if resolved.vector is not None else np.zeros(0, np.float32),
                template_info=description, model_id=model_id or model.config.name,
                audio_sha256=audio_sha256(audio_path), audio_name=audio_path.name,
                duration=info.duration)


@dataclass(frozen=True)
class GeneratedFile:
    """What :func:`generate_file` wrote: the take file, the take, and the model that made it."""

    path: Path
    take: Take
    model: LoadedModel


def generate_file(audio: str | Path, output: str | Path, *, model: str | Path | None = None,
                  models: ModelCache | None = None, template: TemplateChoice | None = None, seed: int | None = None,
                  windows: WindowConfig | None = None, temperature: float | None = None, fmt: str | None = None,
                  progress: StageProgress | None = None) -> GeneratedFile:
    """Speech file -> take file: load the model, choose the template, generate, write the take atomically.

    Args:
        model: the model file; None or empty: the shipped default model.
        models: where to get the model from (the warm worker's cache); None: load it here.
        template, seed, windows, temperature: as in :func:`generate_take`.
        fmt: ``"npz"`` or ``"json"``; None: from ``output``'s suffix.
        progress: ``progress(stage, done, total)`` for "loading model" and then "generating" (frames).

    An ``output`` that is the audio or the model file, or that cannot be written, is refused (OutputError)
    before the model is loaded.
    """
    report = progress or (lambda _stage, _done, _total: None)
    file = resolve_model_path(model or None)
    check_can_write(check_not_input(output, [audio, file], "take file"))  # before any work, not after it
    report("loading model", 0, 1)
    loaded = models.get(file) if models is not None else load_model_file(file)
    take = generate_take(loaded.model, audio, template=template, seed=seed, model_id=loaded.model_id,
                         windows=windows, temperature=temperature,
                         progress=lambda done, total: report("generating", done, total))
    return GeneratedFile(save_take(take, output, fmt), take, loaded)
