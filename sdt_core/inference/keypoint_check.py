"""The sanity check every generated take passes before it is written, lifted or baked.

A model file can be intact as a file and still be broken: NaN weights make every keypoint NaN, and weights
stored as one dtype but read as another give keypoints of 1e10 pixels. Such a take must never reach a rig or a
USD file as "ok". Generated keypoints must be finite and lie within :data:`MAX_EXTENT_MULTIPLE` times the
speaker's extent of the neck (``docs/reliability.md``). The speaker's extent is the farthest point of its mean
pose plus one standard deviation of every offset on the way there, in the take's pixels (about 300-400 px for
the shipped and reference speakers); a model without speaker statistics writes normalised values, whose extent
is 1. Trained and even random-weight models stay within 1.3 times it.
"""

from __future__ import annotations

import numpy as np

from ..errors import KeypointError
from ..keypoints import SpeakerStats

MAX_EXTENT_MULTIPLE = 10.0


def speaker_extent(speaker: SpeakerStats | None) -> float:
    """How far the speaker's points reach from the neck, in output units: mean pose plus one spread."""
    if speaker is None:
        return 1.0
    mean = speaker.denormalise(np.zeros((speaker.mean.shape[0], 2)))  # (121, 2) pixels
    spread = speaker.denormalise(np.ones_like(mean)) - mean
    return float((np.linalg.norm(mean, axis=-1) + np.linalg.norm(spread, axis=-1)).max())


def check_generated(keypoints: np.ndarray, speaker: SpeakerStats | None, model_name: str) -> None:
    """Raise :class:`KeypointError` unless ``keypoints`` ``(F, 121, 2)`` are finite and within reach.

    Args:
        keypoints: what the model produced, in output units (pixels with speaker statistics).
        speaker: the model's speaker statistics (None: normalised output).
        model_name: names the model in the message.
    """
    kp = np.asarray(keypoints)
    bad = int((~np.isfinite(kp)).sum())
    if bad:
        raise KeypointError(f"model {model_name!r} generated {bad} non-finite keypoint values (NaN or infinity) "
                            f"of {kp.size}: its weights are broken; the take is refused")
    if kp.size == 0:
        return
    reach = float(np.abs(kp).max())
    extent = speaker_extent(speaker)
    if reach > MAX_EXTENT_MULTIPLE * extent:
        raise KeypointError(f"model {model_name!r} generated keypoints {reach:.3g} units from the neck, more than "
                            f"{MAX_EXTENT_MULTIPLE:g} times the speaker's extent ({extent:.3g}): its weights are "
                            "broken; the take is refused")
