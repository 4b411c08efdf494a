"""Every template row of a model on one fixed probe of speech: the motion the style browser measures and draws.

The probe is the first :data:`PROBE_FRAMES` frames (4.3 s at 15 fps) of the shipped demo speech, so the same
model always gives the same measures. The audio encoder runs once; the template rows then go through the UNet
in batches (the encoder's features do not depend on the template), which makes all 3,585 rows of the default
model a matter of seconds on a CPU rather than the minutes a row-by-row generation would take.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np
import torch

from ..audio.decode import load_audio
from ..audio.rate import SAMPLE_RATE
from ..data import DEMO_SPEECH
from ..errors import TemplateError
from ..models.sdt import SDTModel

PROBE_FRAMES = 64  # keypoint frames of the probe (the reference's training window)
BATCH = 256  # template rows per UNet batch: about 60 MB of activations at 64 channels


def probe_wave(sample_rate: int, frames: int = PROBE_FRAMES, fps: int = 15) -> np.ndarray:
    """The probe speech: the start of the shipped demo speech, ``frames`` keypoint frames long ``(S,)`` float32."""
    wave = load_audio(DEMO_SPEECH)
    if sample_rate != SAMPLE_RATE:
        raise TemplateError(f"the probe is {SAMPLE_RATE} Hz speech; this model reads {sample_rate} Hz")
    need = round(frames * sample_rate / fps)
    if wave.size < need:
        raise TemplateError(f"{DEMO_SPEECH}: the probe needs {need / sample_rate:.1f} s of speech, the file has "
                            f"{wave.size / sample_rate:.1f} s")
    return np.ascontiguousarray(wave[:need], np.float32)


def probe_batches(model: SDTModel, rows: Sequence[int] | None = None, *,
                  frames: int = PROBE_FRAMES) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """The probe's motion, a batch of rows at a time -> (rows ``(B,)``, neck-relative pixels ``(B, frames, 121, 2)``).

    ``rows``: the template rows to probe (all of the table when None). A batch at a time, because all 3,585 rows
    at once would be half a gigabyte of keypoints.
    """
    generator = model.require_generator()
    table = model.template_table()  # (N, D) or frame-wise (N, D, F)
    chosen = np.arange(table.shape[0]) if rows is None else np.asarray(rows, int)
    if chosen.size and (chosen.min() < 0 or chosen.max() >= table.shape[0]):
        raise TemplateError(f"probe rows must lie in 0..{table.shape[0] - 1}, got {chosen.min()}..{chosen.max()}")
    audio = model.config.audio
    with torch.no_grad():
        mel = model.mel(torch.from_numpy(probe_wave(audio.sample_rate, frames, audio.fps)))  # (1, 80, T_mel)
        features = generator.audio_encoder(mel, frames)  # (1, C, T)
        for start in range(0, chosen.size, BATCH):
            part = chosen[start:start + BATCH]
            raw = generator.decode_raw(features.expand(part.size, -1, -1), table[torch.from_numpy(part)])
            b, _, t = raw.shape  # (B, 2K, T)
            yield part, model.to_pixels(raw.permute(0, 2, 1).reshape(b, t, 2, -1))  # (B, T, 121, 2)


__all__ = ["BATCH", "PROBE_FRAMES", "probe_batches", "probe_wave"]
