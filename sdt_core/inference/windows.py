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
from .window_plan import (
    MIN_WINDOW_FRAMES,
    ProgressFn,
    WindowConfig,
    frame_to_sample,
    frames_in,
    generate_windows,
    run_padded,
    window_length,
)

__all__ = ["MIN_WINDOW_FRAMES", "SAMPLE_RATE", "WindowConfig", "frame_to_sample", "frames_in",
           "generate_normalised", "window_length"]


@torch.no_grad()
def _run_window(model: SDTModel, wave: np.ndarray, frames: int, template: torch.Tensor | None,
                noise: dict | None = None) -> np.ndarray:
    """One window of audio -> raw generator output ``(frames, 2·K)`` in normalised space.

    ``noise``: a stochastic family's sampling arguments (``models.registry.generator_kwargs``)."""
    def infer(samples: np.ndarray, padded: int) -> np.ndarray:
        mel = model.mel(torch.from_numpy(samples))  # (1, 80, T_mel)
        return model.require_generator().forward_raw(mel, padded, template, **(noise or {}))[0].T.numpy()  # (T, 2K)

    return run_padded(infer, wave, frames, model.config.audio.fps, model.config.audio.sample_rate)


def generate_normalised(model: SDTModel, blocks: Iterable[np.ndarray], template: np.ndarray | None, *,
                        expected_samples: int, windows: WindowConfig | None = None,
                        progress: ProgressFn | None = None, noise: dict | None = None) -> np.ndarray:
    """Stream of mono blocks at the model's sample rate -> normalised hierarchical keypoints ``(F, 2, K)``.

    Args:
        expected_samples: the stream's length as probed from the file (see ``window_plan.generate_windows``).
        noise: passed to every window of a stochastic model (MoGlow): one seeded generator, drawn in order.

    Audio that fits one window goes through the generator whole, exactly as the reference's demo does.
    """
    code = torch.from_numpy(np.asarray(template, np.float32))[None] if template is not None else None
    raw = generate_windows(lambda wave, frames: _run_window(model, wave, frames, code, noise), blocks,
                           fps=model.config.audio.fps, sample_rate=model.config.audio.sample_rate,
                           expected_samples=expected_samples, windows=windows, progress=progress)  # (F, 2K)
    return raw.reshape(raw.shape[0], 2, -1)  # (F, 2, K)
