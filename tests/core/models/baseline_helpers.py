"""Tiny configurations of the baseline families, shared by their contract tests (seconds each on a CPU)."""

from __future__ import annotations

import numpy as np
import torch

from sdt_core.audio.decode import load_audio
from sdt_core.keypoints import SpeakerStats
from sdt_core.models.audio_body_dynamics import AudioBodyDynamicsConfig
from sdt_core.models.config import GeneratorConfig, ModelConfig
from sdt_core.models.moglow import MoGlowConfig
from sdt_core.models.motion_discriminator import MotionDiscriminatorConfig
from sdt_core.models.registry import model_from_config
from sdt_core.models.speech2gesture import Speech2GestureConfig
from tests.conftest import SPEECH

FRAMES = 64  # one training clip
SAMPLES = 68266  # its audio at 16 kHz


def tiny_config(family: str) -> ModelConfig:
    """A model config of ``family`` small enough for a unit test, with identity speaker statistics."""
    stats = SpeakerStats(np.zeros((121, 2)), np.ones((121, 2)), 1.0, hierarchical=family != "s2g", name="t")
    common = {"name": f"tiny-{family}", "template_kind": "none", "num_templates": 0, "family": family,
              "speaker": stats.to_flat()}
    if family == "s2g":
        return ModelConfig(generator=GeneratorConfig(template_dim=0, channels=16, norm="bn"),
                           family_config=Speech2GestureConfig(MotionDiscriminatorConfig(channels=(8, 8, 8))),
                           **common)
    if family == "abd":
        return ModelConfig(generator=None, family_config=AudioBodyDynamicsConfig(hidden=8, delay=2), **common)
    return ModelConfig(generator=None, family_config=MoGlowConfig(hidden=8, steps=2, pose_context=2, cond_dim=8),
                       **common)


def tiny_model(family: str, seed: int = 0):
    torch.manual_seed(seed)
    return model_from_config(tiny_config(family))


def speech_batch(batch: int = 2, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Real speech ``(B, 68266)`` (4.3 s crops of the reference's demo audio) and smooth poses ``(B, 64, 2, 121)``."""
    wave = load_audio(SPEECH / "sdt_demo_audio.wav")
    g = torch.Generator().manual_seed(seed)
    starts = torch.randint(0, wave.size - SAMPLES, (batch,), generator=g).tolist()
    audio = torch.from_numpy(np.stack([wave[s : s + SAMPLES] for s in starts]).astype(np.float32))
    phase = torch.rand(batch, 1, 1, 121, generator=g) * 6
    frames = torch.arange(FRAMES, dtype=torch.float32)[None, :, None, None]
    poses = torch.sin(frames / 6 + phase) + 0.1 * torch.randn(batch, FRAMES, 2, 121, generator=g)
    return audio, poses
