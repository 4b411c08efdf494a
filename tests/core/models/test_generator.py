"""sdt_core/models/generator.py: the contract of the speech-to-keypoints generator on a tiny config, and its frame
count taken from its audio config."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from sdt_core.models.config import AudioConfig, GeneratorConfig, ModelConfig
from sdt_core.models.generator import MIN_FRAMES, Generator, frames_for_mel
from sdt_core.models.sdt import SDTModel
from tests.core.models.contract import ModelContract

CONFIG = GeneratorConfig(template_dim=4, channels=16, num_points=7)
MEL_FRAMES = 214  # 2.13 s of mel at 100 frames/s: 32 keypoint frames at 15 fps, the generator's minimum


class TestGenerator(ModelContract):
    def make_model(self) -> Generator:
        return Generator(CONFIG)

    def make_inputs(self, generator):
        return {"mel": torch.rand(2, 80, MEL_FRAMES, generator=generator),  # (B, n_mels, T_mel), linear power
                "template": torch.randn(2, CONFIG.template_dim, generator=generator),
                "target": torch.randn(2, MIN_FRAMES, 2, CONFIG.num_points, generator=generator)}

    def forward(self, model, inputs):
        return model(inputs["mel"], inputs["template"])

    def output_shape(self, inputs):
        return (2, MIN_FRAMES, 2, CONFIG.num_points)  # (B, T, 2, K)

    def loss(self, model, inputs):
        return F.l1_loss(self.forward(model, inputs), inputs["target"])

    def holder(self, model):
        holder = SDTModel(ModelConfig(name="tiny", generator=CONFIG))
        holder.generator.load_state_dict(model.state_dict())
        return holder

    def part(self, holder):
        return holder.generator


def test_the_frame_count_follows_the_audio_config():
    """Without num_frames the generator makes the frames its audio config implies (15 fps: 32, 30 fps: 64)."""
    mel = torch.rand(1, 80, MEL_FRAMES)
    torch.manual_seed(0)
    assert Generator(CONFIG)(mel, torch.zeros(1, 4)).shape[1] == 32
    assert Generator(CONFIG, AudioConfig(fps=30))(mel, torch.zeros(1, 4)).shape[1] == 64
    assert frames_for_mel(427, AudioConfig()) == 64 and frames_for_mel(1201, AudioConfig()) == 180
