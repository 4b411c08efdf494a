"""sdt_core/models/template_bank.py: the contract of the template table, per clip and frame-wise, and its batch
KL regulariser."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from sdt_core.models.config import GeneratorConfig, ModelConfig
from sdt_core.models.sdt import SDTModel
from sdt_core.models.template_bank import TemplateBank, batch_kl
from tests.core.models.contract import ModelContract, seeded

ROWS, DIM, FRAMES = 6, 4, 3


class TestTemplateBank(ModelContract):
    frames = 0

    def make_model(self) -> TemplateBank:
        bank = TemplateBank(ROWS, DIM, frames=self.frames)  # zeros, as the reference starts template-BP
        with torch.no_grad():  # rows as training leaves them, so that the round trip has values to keep
            bank.table.copy_(torch.randn(bank.table.shape, generator=seeded(1)))
        return bank

    def make_inputs(self, generator):
        shape = (4, DIM, self.frames) if self.frames else (4, DIM)
        return {"index": torch.tensor([0, 3, 5, 3]), "target": torch.randn(shape, generator=generator)}

    def forward(self, model, inputs):
        return model(inputs["index"])

    def output_shape(self, inputs):
        return (4, DIM, self.frames) if self.frames else (4, DIM)  # (B, C) or (B, C, F)

    def loss(self, model, inputs):
        return F.mse_loss(self.forward(model, inputs), inputs["target"])

    def holder(self, model):
        holder = SDTModel(ModelConfig(name="tiny", num_templates=ROWS, template_frames=self.frames,
                                      generator=GeneratorConfig(template_dim=DIM, channels=16, num_points=7)))
        holder.templates.load_state_dict(model.state_dict())
        return holder

    def part(self, holder):
        return holder.templates


class TestFrameWiseTemplateBank(TestTemplateBank):
    frames = FRAMES


def test_a_vae_table_is_not_trained():
    """template-VAE's table is fixed: an SDTModel of that kind gives its bank no gradient."""
    model = SDTModel(ModelConfig(name="tiny", template_kind="vae", num_templates=ROWS,
                                 generator=GeneratorConfig(template_dim=DIM, channels=16, num_points=7)))
    assert not model.templates.table.requires_grad


def test_batch_kl_is_zero_for_a_standard_normal_batch_and_grows_away_from_it():
    codes = torch.randn(4096, DIM, generator=seeded())
    assert float(batch_kl(codes)) < 5e-3
    assert float(batch_kl(3.0 * codes + 2.0)) > 1.0
    assert float(batch_kl(torch.zeros(8, DIM))) == 0.0  # the first template-BP step: all rows still zero
