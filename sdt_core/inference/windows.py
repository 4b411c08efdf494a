"""Generation for audio of any length with the torch model: overlapping windows, blended so that no seam shows.

The plan, the sample buffer and the cross-fade live in ``window_plan.py`` (numpy only), which the numpy engine
drives too; this module runs each window through the torch model's mel front-end and generator.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch

from ..audio.rate import SAMPLE_RATE
from ..models.sdt import SDTModel
from .template_drift import TemplateDrift
from .window_plan import (
    MIN_WINDOW_FRAMES,
    InferFn,
    ProgressFn,
    WindowConfig,
    frame_to_sample,
    frames_in,
    generate_windows,
    window_length,
)

__all__ = ["MIN_WINDOW_FRAMES", "SAMPLE_RATE", "WindowConfig", "frame_to_sample", "frames_in",
           "generate_normalised", "window_length"]


def _window_infer(model: SDTModel, noise: dict | None) -> InferFn:
    """One window of audio (already padded to at least :data:`MIN_WINDOW_FRAMES`) and its template -> raw
    generator output ``(frames, 2·K)`` in normalised space.

    ``noise``: a stochastic family's sampling arguments (``models.registry.generator_kwargs``)."""
    @torch.no_grad()
    def infer(samples: np.ndarray, frames: int, template: np.ndarray | None) -> np.ndarray:
        mel = model.mel(torch.from_numpy(samples))  # (1, 80, T_mel)
        code = torch.from_numpy(np.asarray(template, np.float32))[None] if template is not None else None
        return model.require_generator().forward_raw(mel, frames, code, **(noise or {}))[0].T.numpy()  # (T, 2K)

    return infer


def generate_normalised(model: SDTModel, blocks: Iterable[np.ndarray],
                        template: np.ndarray | TemplateDrift | None, *, expected_samples: int,
                        windows: WindowConfig | None = None, progress: ProgressFn | None = None,
                        noise: dict | None = None) -> np.ndarray:
    """Stream of mono blocks at the model's sample rate -> normalised hierarchical keypoints ``(F, 2, K)``.

    Args:
        template: one ``(C,)`` vector for the whole take, or a drifting style (``ResolvedTemplate.plan``).
        expected_samples: the stream's length as probed from the file (see ``window_plan.generate_windows``).
        noise: passed to every window of a stochastic model (MoGlow): one seeded generator, drawn in order.

    Audio that fits one window goes through the generator whole, exactly as the reference's demo does.
    """
    rates = model.config.audio
    raw = generate_windows(_window_infer(model, noise), blocks, fps=rates.fps, sample_rate=rates.sample_rate,
                           expected_samples=expected_samples, template=template, windows=windows,
                           progress=progress)  # (F, 2K)
    return raw.reshape(raw.shape[0], 2, -1)  # (F, 2, K)
