"""What is trained for each variant, as one module whose forward returns the losses (so DDP can wrap it)."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
import torch.distributed as dist
from torch import nn

from ..errors import ConfigError
from ..keypoints import (
    BODY_LIMBS,
    FACE_OFFSET,
    L_SHOULDER,
    LEFT_HAND_LIMBS,
    LEFT_HAND_OFFSET,
    NUM_POINTS,
    R_SHOULDER,
    RIGHT_HAND_LIMBS,
    RIGHT_HAND_OFFSET,
    SpeakerStats,
)
from ..models.config import GeneratorConfig, ModelConfig, TemplateKind, VAEConfig
from ..models.motion_discriminator import lsgan_generator_loss
from ..models.sdt import SDTModel
from ..models.template_bank import batch_kl
from ..models.vae import PoseVAE
from .config import LossConfig, TrainConfig

CLIP_FRAMES = 64


@dataclass
class Losses:
    total: torch.Tensor
    l1: torch.Tensor
    kl: torch.Tensor
    extra: dict[str, torch.Tensor] = field(default_factory=dict)  # a family's own terms (GAN, NLL), logged too
    pred: torch.Tensor | None = None  # the generated batch, for a separate discriminator's step (motion_gan)

    def items(self) -> dict[str, float]:
        return {"loss": self.total.item(), "l1": self.l1.item(), "kl": self.kl.item(),
                **{k: v.item() for k, v in self.extra.items()}}


def build_model(cfg: TrainConfig, num_templates: int, stats: SpeakerStats,
                vae_table: torch.Tensor | None = None) -> SDTModel:
    """A fresh model for ``cfg.variant`` with ``num_templates`` rows (the usable training clips); the baselines
    are built by ``baseline_modules.build_baseline``."""
    speaker = stats.to_flat()
    if cfg.variant == "vae":
        config = ModelConfig(name=cfg.run_name, template_kind="vae", num_templates=num_templates, generator=None,
                             vae=VAEConfig(code_dim=cfg.template_dim, channels=cfg.channels), vae_decoder=True,
                             speaker=speaker, notes=f"pose VAE trained with variant {cfg.variant}")
        return SDTModel(config)
    dim = 0 if cfg.variant == "none" else cfg.template_dim
    kinds: dict[str, TemplateKind] = {"none": "none", "bp": "bp", "bp-frame": "bp", "sdt-vae": "vae"}
    kind = kinds[cfg.variant]
    config = ModelConfig(name=cfg.run_name, template_kind=kind, num_templates=num_templates if dim else 0,
                         template_frames=cfg.template_frames if cfg.variant == "bp-frame" else 0,
                         generator=GeneratorConfig(template_dim=dim, channels=cfg.channels), speaker=speaker,
                         notes=f"trained with variant {cfg.variant}")
    model = SDTModel(config)
    if cfg.variant == "sdt-vae":
        table = model.require_templates().table
        if vae_table is None or vae_table.shape != table.shape:
            got = None if vae_table is None else tuple(vae_table.shape)
            raise ValueError(f"sdt-vae needs the VAE's code table of shape {tuple(table.shape)}, got {got}")
        with torch.no_grad():
            table.copy_(vae_table)
    return model


def _gather(x: torch.Tensor) -> torch.Tensor:
    """Concatenate ``x`` over processes along dim 0, keeping the gradient (identity on one process)."""
    if not (dist.is_available() and dist.is_initialized()) or dist.get_world_size() == 1:
        return x
    from torch.distributed.nn.functional import all_gather

    return torch.cat(all_gather(x), dim=0)


def motion_l1(pred: torch.Tensor, target: torch.Tensor, order: int) -> torch.Tensor:
    """Mean absolute difference of the ``order``-th frame differences of ``(B, T, ...)`` sequences."""
    for _ in range(order):
        pred, target = pred[:, 1:] - pred[:, :-1], target[:, 1:] - target[:, :-1]
    return (pred - target).abs().mean()


# The parts of the 121 layout (last axis of a pose), for the motion terms averaged by part.
PARTS: tuple[tuple[int, int], ...] = ((0, FACE_OFFSET), (FACE_OFFSET, LEFT_HAND_OFFSET),
                                      (LEFT_HAND_OFFSET, RIGHT_HAND_OFFSET), (RIGHT_HAND_OFFSET, NUM_POINTS))


def _mean(diff: torch.Tensor, by_part: bool) -> torch.Tensor:
    """Mean of ``(B, 2, 121)`` differences: over every coordinate, or over each part and then the parts."""
    if not by_part:
        return diff.mean()
    if diff.shape[-1] != NUM_POINTS:
        raise ConfigError(f"loss.motion_by_part needs poses of the {NUM_POINTS}-point layout, got {diff.shape[-1]}")
    return torch.stack([diff[..., a:b].mean() for a, b in PARTS]).mean()


def motion_std_l1(pred: torch.Tensor, target: torch.Tensor, by_part: bool = False) -> torch.Tensor:
    """Mean absolute difference of each clip's per-coordinate standard deviation over time, ``(B, T, ...)``:
    how much a clip moves, whatever the phase of the motion (a regression that hedges moves too little)."""
    return _mean((pred.std(dim=1) - target.std(dim=1)).abs(), by_part)


def motion_magnitude_l1(pred: torch.Tensor, target: torch.Tensor, order: int, by_part: bool = False) -> torch.Tensor:
    """Mean absolute difference of each clip's per-coordinate mean |``order``-th frame difference|, ``(B, T, ...)``:
    order 1 is how fast a clip moves, order 2 how sharply it changes direction, whatever the phase of the motion."""
    for _ in range(order):
        pred, target = pred[:, 1:] - pred[:, :-1], target[:, 1:] - target[:, :-1]
    return _mean((pred.abs().mean(dim=1) - target.abs().mean(dim=1)).abs(), by_part)


# The limbs whose 2-D length ``limb_length_l1`` holds to the real clip's: shoulder span, arms, finger bones. The
# face's lines are left out: a mouth that opens changes them. In the hierarchical space both ends of each of these
# lie in one frame of reference (the body's points neck-relative, a hand's relative to its wrist).
LENGTH_LIMBS = BODY_LIMBS + LEFT_HAND_LIMBS + RIGHT_HAND_LIMBS


class LimbLengths(nn.Module):
    """Per-frame 2-D lengths of :data:`LENGTH_LIMBS` from normalised ``(B, T, 2, 121)`` poses, in units of the
    speaker's mean shoulder span (``stats`` undoes the normalisation)."""

    mean: torch.Tensor
    std: torch.Tensor
    a: torch.Tensor
    b: torch.Tensor

    def __init__(self, stats: SpeakerStats) -> None:
        super().__init__()
        mean = torch.as_tensor(stats.mean, dtype=torch.float32).T  # (2, 121)
        std = torch.as_tensor(stats.std, dtype=torch.float32).T
        span = float(torch.linalg.vector_norm(mean[:, R_SHOULDER] - mean[:, L_SHOULDER]))
        if span <= 0.0:
            raise ConfigError("limb_length: the speaker's mean shoulders coincide; the stats are not of a body")
        self.register_buffer("mean", mean / span, persistent=False)
        self.register_buffer("std", std / span, persistent=False)
        self.register_buffer("a", torch.tensor([a for a, _ in LENGTH_LIMBS]), persistent=False)
        self.register_buffer("b", torch.tensor([b for _, b in LENGTH_LIMBS]), persistent=False)

    def forward(self, poses: torch.Tensor) -> torch.Tensor:
        points = poses * self.std + self.mean  # (B, T, 2, 121) in shoulder spans
        return torch.linalg.vector_norm(points[..., self.b] - points[..., self.a], dim=-2)  # (B, T, limbs)


def limb_length_l1(lengths: LimbLengths, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean absolute difference of the generated and real limb lengths, frame by frame (shoulder spans): the
    motion terms alone let a take move its points apart, a forearm stretching and shrinking by a third, which a
    lift to 3-D reads as the arm turning toward the camera."""
    return (lengths(pred) - lengths(target)).abs().mean()


def motion_terms(pred: torch.Tensor, poses: torch.Tensor, weights: LossConfig,
                 lengths: LimbLengths | None = None) -> dict[str, torch.Tensor]:
    """The motion terms ``weights`` switches on, for ``(B, T, ...)`` generated and real clips: the velocity and
    acceleration L1 over the whole clip, the std, speed and acceleration matching on its interior
    (``weights.motion_margin`` frames off each end), per coordinate or by part (``weights.motion_by_part``)."""
    extra: dict[str, torch.Tensor] = {}
    if weights.limb_length:
        if lengths is None:
            raise ConfigError("loss.limb_length needs the speaker's normalisation stats (the model has none)")
        extra["limb_length"] = limb_length_l1(lengths, pred, poses)
    if weights.velocity:
        extra["velocity"] = motion_l1(pred, poses, 1)
    if weights.acceleration:
        extra["acceleration"] = motion_l1(pred, poses, 2)
    m = weights.motion_margin
    if m:
        pred, poses = pred[:, m:pred.shape[1] - m], poses[:, m:poses.shape[1] - m]
    by_part = weights.motion_by_part
    if weights.motion_std:
        extra["motion_std"] = motion_std_l1(pred, poses, by_part)
    if weights.motion_speed:
        extra["motion_speed"] = motion_magnitude_l1(pred, poses, 1, by_part)
    if weights.motion_accel:
        extra["motion_accel"] = motion_magnitude_l1(pred, poses, 2, by_part)
    return extra


class GeneratorTraining(nn.Module):
    """Generator variants: L1 on normalised hierarchical poses, plus the batch KL of template-BP codes, plus the
    optional motion terms (``loss.velocity``, ``acceleration``, ``motion_std``, ``motion_speed``,
    ``motion_accel``), the limb-length term (``loss.limb_length``) and the adversarial term of a
    motion discriminator (``loss.motion_gan``; the discriminator steps on its own, in the loop)."""

    def __init__(self, model: SDTModel, cfg: TrainConfig, discriminator: nn.Module | None = None,
                 features: torch.Tensor | None = None) -> None:
        super().__init__()
        self.model, self.cfg = model, cfg
        self.discriminator = discriminator
        self.features = features  # (N, C, 64) frozen audio-encoder output per training clip, or None
        speaker = model.speaker
        self.lengths = LimbLengths(speaker) if cfg.loss.limb_length and speaker is not None else None

    def forward(self, audio: torch.Tensor, poses: torch.Tensor, clip_index: torch.Tensor) -> Losses:
        bank = self.model.templates
        template = bank(clip_index) if bank is not None else None  # (B, C)
        generator = self.model.require_generator()
        if self.features is not None:  # frozen audio encoder: its cached output for these clips
            raw = generator.decode_raw(self.features[clip_index], template)  # (B, 2K, 64)
            b, _, t = raw.shape
            pred = raw.permute(0, 2, 1).reshape(b, t, 2, generator.cfg.num_points)
        else:
            pred = generator(self.model.mel(audio), template, num_frames=CLIP_FRAMES)  # (B, 64, 2, 121)
        l1 = (pred - poses).abs().mean()
        kl = l1.new_zeros(())
        if template is not None and self.cfg.variant in ("bp", "bp-frame"):
            kl = batch_kl(_gather(template))  # over the global batch, so 1 and N processes agree
        weights = self.cfg.loss
        extra = motion_terms(pred, poses, weights, self.lengths)
        if weights.motion_gan and self.discriminator is not None:
            extra["adv"] = lsgan_generator_loss(self.discriminator(pred))
        total = weights.l1 * l1 + weights.template_kl * kl
        for key, weight in (("velocity", weights.velocity), ("acceleration", weights.acceleration),
                            ("motion_std", weights.motion_std), ("motion_speed", weights.motion_speed),
                            ("motion_accel", weights.motion_accel), ("limb_length", weights.limb_length),
                            ("adv", weights.motion_gan)):
            if key in extra:
                total = total + weight * extra[key]
        return Losses(total, l1, kl, extra, pred=pred)


class VAETraining(nn.Module):
    """The pose VAE: L1 reconstruction + KL to N(0, I); each step writes the batch's μ into the code table."""

    def __init__(self, model: SDTModel, cfg: TrainConfig) -> None:
        super().__init__()
        self.model, self.cfg = model, cfg
        if model.config.vae is None or model.pose_encoder is None or model.pose_decoder is None:
            raise ConfigError(f"model {model.config.name!r} is not a whole pose VAE (encoder and decoder)")
        self.vae = PoseVAE(model.config.vae)
        self.vae.encoder, self.vae.decoder = model.pose_encoder, model.pose_decoder

    def forward(self, audio: torch.Tensor, poses: torch.Tensor, clip_index: torch.Tensor, *,
                eps: torch.Tensor | None = None) -> Losses:
        """``eps`` ``(B, D)``: the reparameterisation noise, drawn by the caller for the whole global batch."""
        del audio  # the pose VAE does not hear the speech
        posterior = self.vae.encoder(poses)
        eps = torch.randn_like(posterior.mean) if eps is None else eps
        recon = self.vae.decoder(posterior.mean + torch.exp(0.5 * posterior.logvar) * eps)
        l1 = (recon - poses).abs().mean()
        kl = posterior.kl()
        with torch.no_grad():  # the reference's clip_code_mu buffer: the templates of template-VAE
            self.model.require_templates().table[_gather(clip_index)] = _gather(posterior.mean.detach())
        return Losses(self.cfg.loss.l1 * l1 + self.cfg.loss.vae_kl * kl, l1, kl)


def training_module(model: SDTModel, cfg: TrainConfig, discriminator: nn.Module | None = None,
                    features: torch.Tensor | None = None) -> nn.Module:
    if cfg.variant == "vae":
        return VAETraining(model, cfg)
    return GeneratorTraining(model, cfg, discriminator, features)
