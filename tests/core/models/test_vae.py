"""sdt_core/models/vae.py: the contract of the pose VAE (encoder + decoder) on a tiny config, and its posterior."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from sdt_core.models.config import ModelConfig, VAEConfig
from sdt_core.models.sdt import SDTModel
from sdt_core.models.vae import DiagonalGaussian, PoseVAE
from tests.core.models.contract import ModelContract, seeded

CONFIG = VAEConfig(code_dim=4, channels=16, num_points=7)


class TestPoseVAE(ModelContract):
    def make_model(self) -> PoseVAE:
        return PoseVAE(CONFIG)

    def make_inputs(self, generator):
        return {"poses": torch.randn(4, CONFIG.clip_frames, 2, CONFIG.num_points, generator=generator)}

    def forward(self, model, inputs):
        recon, _posterior = model(inputs["poses"])  # eval: the posterior's mode, no sampling
        return recon

    def output_shape(self, inputs):
        return (4, CONFIG.clip_frames, 2, CONFIG.num_points)  # (B, 64, 2, K)

    def loss(self, model, inputs):
        recon, posterior = model(inputs["poses"], generator=seeded(7))  # the same draw every step
        return F.l1_loss(recon, inputs["poses"]) + 0.1 * posterior.kl()  # the reference's weights

    def holder(self, model):
        holder = SDTModel(ModelConfig(name="tiny-vae", generator=None, vae=CONFIG, vae_decoder=True))
        holder.pose_encoder.load_state_dict(model.encoder.state_dict())
        holder.pose_decoder.load_state_dict(model.decoder.state_dict())
        return holder

    def part(self, holder):
        vae = PoseVAE(CONFIG)
        vae.encoder, vae.decoder = holder.pose_encoder, holder.pose_decoder  # as training/modules.py joins them
        return vae


def test_the_posterior_samples_reproducibly_about_its_mean():
    """A seeded sample is repeatable; samples spread by exp(logvar / 2) about the mean; KL(N(0, I)) is 0."""
    mean, logvar = torch.full((2048, 4), 1.5), torch.full((2048, 4), -2.0)
    posterior = DiagonalGaussian(mean, logvar)
    a, b = posterior.sample(seeded()), posterior.sample(seeded())
    assert torch.equal(a, b) and torch.equal(posterior.mode(), mean)
    assert abs(float(a.mean()) - 1.5) < 0.02 and abs(float(a.std()) - float(torch.exp(torch.tensor(-1.0)))) < 0.02
    assert float(DiagonalGaussian(torch.zeros(3, 4), torch.zeros(3, 4)).kl()) == 0.0
