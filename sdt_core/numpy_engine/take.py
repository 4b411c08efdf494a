"""Audio file -> take with the numpy engine: the same steps and the same :class:`Take` as the torch path's
``sdt_core.inference.generate_file.generate_take``, so the lifting and the bake downstream are unchanged."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..formats.take_file import Take
from ..inference.keypoint_check import check_generated
from ..inference.template_choice import TemplateChoice, resolve_template
from ..inference.template_drift import TemplateDrift
from ..inference.window_plan import WindowConfig, generate_windows
from .model import NumpyModel
from .speech import SAMPLE_RATE, Backend, Speech, audio_sha256, read_speech


def new_seed() -> int:
    """A fresh random seed for a new take (recorded in the take, so it can be replayed)."""
    import secrets

    return secrets.randbelow(2**31)


def generate_normalised(model: NumpyModel, samples: np.ndarray, template: np.ndarray | TemplateDrift | None, *,
                        expected_samples: int | None = None, windows: WindowConfig | None = None,
                        progress: Callable[[int], None] | None = None) -> np.ndarray:
    """16 kHz mono samples -> normalised hierarchical keypoints ``(F, 2, K)``, window by window as the core.

    ``template``: one ``(C,)`` vector, or a drifting style (``ResolvedTemplate.plan``).
    ``expected_samples`` plans the windows as the torch path does from the file's header (default: the samples
    themselves; see ``window_plan.generate_windows``).
    """
    fps = model.config.audio.fps

    def infer(wave: np.ndarray, frames: int, vector: np.ndarray | None) -> np.ndarray:
        return model.generator.forward_raw(model.mel(wave), frames, vector)  # (frames, 2K)

    expected = samples.size if expected_samples is None else expected_samples
    raw = generate_windows(infer, [samples], fps=fps, expected_samples=expected, template=template,
                           windows=windows, progress=progress)  # (F, 2K)
    return raw.reshape(raw.shape[0], 2, -1)


def generate_take(model: NumpyModel, audio_path: str | Path, *, template: TemplateChoice | None = None,
                  seed: int | None = None, model_id: str = "", windows: WindowConfig | None = None,
                  audio_backend: Backend = "auto", speech: Speech | None = None,
                  progress: Callable[[int, int], None] | None = None) -> Take:
    """Generate keypoints for a speech file (see ``sdt_core.inference.generate_file.generate_take``).

    Args:
        template: how to choose the template (default: a random row of the table, drawn from ``seed``).
        seed: makes the take reproducible; a fresh one is drawn when None.
        audio_backend: which reader decodes the file (``speech.read_speech``).
        speech: ``audio_path`` already decoded by :func:`~.speech.read_speech` (then it is not read again).
        progress: called as ``progress(frames_done, frames_total)``.

    Returns:
        A :class:`Take` with ``(F, 121, 2)`` neck-relative pixel keypoints at the model's frame rate.
    """
    audio_path = Path(audio_path)
    speech = read_speech(audio_path, backend=audio_backend) if speech is None else speech
    seed = new_seed() if seed is None else int(seed)
    resolved = resolve_template(template or TemplateChoice(), model.table, model.template_dim, seed,
                                model.config.draw_rows)
    fps = model.config.audio.fps
    total = int(speech.duration * fps)
    report = (lambda done: progress(min(done, total), total)) if progress else None
    expected = round(speech.frames * SAMPLE_RATE / speech.sample_rate)  # the torch path's window plan
    normalised = generate_normalised(model, speech.samples, resolved.plan, expected_samples=expected,
                                     windows=windows, progress=report)
    keypoints = model.to_pixels(normalised)  # (F, 121, 2)
    check_generated(keypoints, model.speaker, model.config.name)
    if progress:
        progress(total, total)
    return Take(keypoints=keypoints, fps=float(fps),
                template=resolved.vector if resolved.vector is not None else np.zeros(0, np.float32),
                template_info=resolved.record(speech.duration), model_id=model_id or model.config.name,
                audio_sha256=audio_sha256(audio_path), audio_name=audio_path.name, duration=speech.duration)


__all__ = ["SAMPLE_RATE", "generate_normalised", "generate_take", "new_seed"]
