"""sdt_core/models/sdt.py: the contract of the assembled model (mel front-end, generator, template bank, pose VAE)
on a tiny config: audio and a clip index in, normalised keypoints out, trained as template-BP trains it."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from sdt_core.inference.windows import frame_to_sample
from sdt_core.models.config import GeneratorConfig, ModelConfig, VAEConfig
from sdt_core.models.sdt import SDTModel
from tests.core.models.contract import ModelContract

CONFIG = ModelConfig(name="tiny", num_templates=5, generator=GeneratorConfig(template_dim=4, channels=16),
                     vae=VAEConfig(code_dim=4, channels=16), vae_decoder=True)
FRAMES = 32


class TestSDTModel(ModelContract):
    def make_model(self) -> SDTModel:
        return SDTModel(CONFIG)

    def make_inputs(self, generator):
        samples = frame_to_sample(FRAMES, CONFIG.audio.fps, CONFIG.audio.sample_rate)  # 2.13 s at 16 kHz
        return {"audio": 0.1 * torch.randn(2, samples, generator=generator), "index": torch.tensor([1, 4]),
                "target": 0.5 + 0.1 * torch.randn(2, FRAMES, 2, 121, generator=generator)}  # a pose, a little motion

    def forward(self, model, inputs):
        mel = model.mel(inputs["audio"])  # (B, 80, T_mel)
        return model.generator(mel, model.templates(inputs["index"]), num_frames=FRAMES)  # (B, T, 2, 121)

    def output_shape(self, inputs):
        return (2, FRAMES, 2, 121)

    def loss(self, model, inputs):  # the keypoint L1 trains the generator and, through it, the template rows
        return F.l1_loss(self.forward(model, inputs), inputs["target"])

    def holder(self, model):
        return model

    def part(self, holder):
        return holder


def test_the_pose_vae_parts_encode_and_decode_clips():
    """The model's pose encoder gives (mu, logvar) per clip, its decoder a 64-frame clip per code."""
    torch.manual_seed(0)
    model = SDTModel(CONFIG).eval()
    poses = torch.randn(3, 64, 2, 121)
    mu, logvar = model.vae_encode(poses)
    assert mu.shape == logvar.shape == (3, 4)
    assert model.vae_decode(mu).shape == (3, 64, 2, 121)
    assert model.template_dim == 4 and model.num_templates == 5
