"""The paper's baselines in training: building each family's model from a run config, and what Speech2Gesture
(L1 + LSGAN motion discriminator) and MoGlow (exact negative log-likelihood) minimise.

Audio to Body Dynamics needs nothing of its own here: it trains with L1 like a plain generator.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn
from torch.func import functional_call

from ..keypoints import SpeakerStats
from ..models.config import GeneratorConfig, ModelConfig
from ..models.motion_discriminator import lsgan_discriminator_loss, lsgan_generator_loss
from ..models.registry import describe, model_from_config
from ..models.sdt import SDTModel
from ..models.speech2gesture import Speech2GestureConfig
from .config import TrainConfig
from .modules import CLIP_FRAMES, GeneratorTraining, Losses


def build_baseline(cfg: TrainConfig, stats: SpeakerStats) -> SDTModel:
    """A fresh Speech2Gesture, Audio to Body Dynamics or MoGlow model for ``cfg.variant``.

    ``stats`` are the training split's statistics: global ones for Speech2Gesture (the reference trains it on
    global poses), hierarchical ones for the others.
    """
    common: dict[str, Any] = {  # ModelConfig's fields shared by the families
        "name": cfg.run_name, "template_kind": "none", "num_templates": 0, "speaker": stats.to_flat(),
        "family": cfg.variant, "notes": f"trained with variant {cfg.variant}: {describe(cfg.variant)}"}
    if cfg.variant == "s2g":
        config = ModelConfig(generator=GeneratorConfig(template_dim=0, channels=cfg.channels, norm="bn"),
                             family_config=Speech2GestureConfig(discriminator=cfg.discriminator), **common)
    elif cfg.variant == "abd":
        config = ModelConfig(generator=None, family_config=cfg.abd, **common)
    elif cfg.variant == "moglow":
        config = ModelConfig(generator=None, family_config=cfg.moglow, **common)
    else:
        raise ValueError(f"variant {cfg.variant!r} is not a baseline")
    return model_from_config(config)


class Speech2GestureTraining(nn.Module):
    """L1 on global normalised poses + LSGAN: the generator fools the motion discriminator, which learns to tell.

    Both updates come from one backward pass: the generator's adversarial term goes through a copy of the
    discriminator's parameters detached from the graph (so it moves the generator only), and the discriminator's
    term sees the prediction detached (so it moves the discriminator only). With Adam this is exactly the
    reference's G-then-D step: both use the discriminator as it was before the step.
    """

    def __init__(self, model: SDTModel, cfg: TrainConfig) -> None:
        super().__init__()
        self.model, self.cfg = model, cfg

    def forward(self, audio: torch.Tensor, poses: torch.Tensor, clip_index: torch.Tensor) -> Losses:
        del clip_index  # no templates
        pred = self.model.generator(self.model.mel(audio), None, num_frames=CLIP_FRAMES)  # (B, 64, 2, 121)
        l1 = (pred - poses).abs().mean()
        disc = self.model.discriminator
        frozen = {name: p.detach() for name, p in disc.named_parameters()}
        adversarial = lsgan_generator_loss(functional_call(disc, frozen, (pred,)))  # (B, 15) scores inside
        discriminator = lsgan_discriminator_loss(disc(poses), disc(pred.detach()))
        gan = self.cfg.loss.gan
        total = self.cfg.loss.l1 * l1 + gan * adversarial + gan * discriminator
        return Losses(total, l1, l1.new_zeros(()), {"adv": adversarial, "disc": discriminator})


class MoGlowTraining(nn.Module):
    """Negative log-likelihood per coordinate (nats) of the real poses under the flow, teacher-forced."""

    def __init__(self, model: SDTModel, cfg: TrainConfig) -> None:
        super().__init__()
        self.model, self.cfg = model, cfg

    def forward(self, audio: torch.Tensor, poses: torch.Tensor, clip_index: torch.Tensor, *,
                keep: torch.Tensor | None = None) -> Losses:
        """``keep`` ``(B, T)``: the data-dropout mask of the pose context, drawn by the caller for the whole
        global batch (so 1 and N processes, and a resumed run, see the same one)."""
        del clip_index  # no templates
        nll = self.model.generator.log_prob(poses, self.model.mel(audio), keep).nll_per_dim
        zero = nll.new_zeros(())
        return Losses(nll, zero, zero, {"nll": nll})


def baseline_training_module(model: SDTModel, cfg: TrainConfig) -> nn.Module:
    """What ``cfg.variant`` minimises; Audio to Body Dynamics trains as a plain generator (L1)."""
    if cfg.variant == "s2g":
        return Speech2GestureTraining(model, cfg)
    return MoGlowTraining(model, cfg) if cfg.variant == "moglow" else GeneratorTraining(model, cfg)


def pose_dropout_mask(cfg: TrainConfig, generator: torch.Generator) -> torch.Tensor | None:
    """MoGlow's data dropout for one global batch: ``(B, 64)``, False where the pose context is zeroed."""
    if cfg.variant != "moglow" or cfg.moglow.pose_dropout == 0:
        return None
    return torch.rand(cfg.batch_size, CLIP_FRAMES, generator=generator) >= cfg.moglow.pose_dropout
