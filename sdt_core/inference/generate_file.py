"""Audio file -> take: the one call behind ``sdt generate``, the add-on and the batch mode."""

from __future__ import annotations

import secrets
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from ..audio.decode import SAMPLE_RATE, audio_sha256, probe_audio, stream_audio
from ..errors import CheckpointError, ConfigError
from ..formats.take_file import Take
from ..models.registry import generator_kwargs, is_stochastic
from ..models.sdt import SDTModel
from .template_choice import TemplateChoice, resolve_template
from .windows import WindowConfig, generate_normalised


def new_seed() -> int:
    """A fresh random seed for a new take (recorded in the take, so it can be replayed)."""
    return secrets.randbelow(2**31)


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
    info = probe_audio(audio_path)
    seed = new_seed() if seed is None else int(seed)
    choice = template or TemplateChoice()
    table = model.template_table().numpy() if model.templates is not None else None
    resolved = resolve_template(choice, table, model.template_dim, seed)
    noise, description = None, resolved.description
    if temperature is not None and not (is_stochastic(model) and temperature > 0):
        raise ConfigError(f"temperature {temperature}: it must be positive and applies only to a stochastic model "
                          f"(moglow); model {model.config.name!r} is of family {model.config.family!r}")
    if is_stochastic(model):
        noise = generator_kwargs(model, generator=torch.Generator().manual_seed(seed), temperature=temperature)
        used = model.generator.cfg.temperature if temperature is None else float(temperature)
        description = {**description, "noise_seed": seed, "temperature": used}
    fps = model.config.audio.fps
    total = int(info.duration * fps)
    report = (lambda done: progress(min(done, total), total)) if progress else None
    expected = round(info.frames * SAMPLE_RATE / info.sample_rate)
    normalised = generate_normalised(model, stream_audio(audio_path), resolved.vector, expected_samples=expected,
                                     windows=windows, progress=report, noise=noise)
    keypoints = model.to_pixels(normalised)  # (F, 121, 2)
    if progress:
        progress(total, total)
    return Take(keypoints=keypoints, fps=float(fps),
                template=resolved.vector if resolved.vector is not None else np.zeros(0, np.float32),
                template_info=description, model_id=model_id or model.config.name,
                audio_sha256=audio_sha256(audio_path), audio_name=audio_path.name,
                duration=info.duration)
