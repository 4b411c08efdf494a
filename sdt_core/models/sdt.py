"""The whole speech-to-gesture model: mel front-end, generator, template bank, pose encoder/decoder, speaker."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..audio.mel import MelSpectrogram
from ..errors import CheckpointError, TemplateError
from ..keypoints import SpeakerStats, coords_to_points
from .config import ModelConfig
from .generator import Generator
from .template_bank import TemplateBank
from .vae import PoseDecoder, PoseEncoder


class SDTModel(nn.Module):
    """Speech Drives Templates.

    ``generator(mel, template)`` maps a mel ``(B, 80, T_mel)`` and a template ``(B, C)`` to normalised
    hierarchical keypoints ``(B, T, 2, 121)`` (a pose VAE saved on its own has no generator); ``templates`` is
    the table learned in training (one row per training clip); ``pose_encoder`` (if present) embeds 64-frame
    clips for FTD and template-VAE, ``pose_decoder`` maps codes back to clips.
    """

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.mel = MelSpectrogram(config.audio)
        self.generator = Generator(config.generator, config.audio) if config.generator else None
        dim = self.template_dim
        self.templates = (TemplateBank(config.num_templates, dim, frames=config.template_frames,
                                       trainable=config.template_kind == "bp")
                          if dim and config.num_templates else None)
        self.pose_encoder = PoseEncoder(config.vae) if config.vae else None
        self.pose_decoder = PoseDecoder(config.vae) if config.vae and config.vae_decoder else None
        self.speaker = SpeakerStats.from_dict(config.speaker) if config.speaker else None

    @property
    def template_dim(self) -> int:
        """Size of one template: the generator's template input, or the VAE's code size for a VAE on its own."""
        if self.config.generator is not None:
            return self.config.generator.template_dim
        return self.config.vae.code_dim if self.config.vae else 0

    @property
    def num_templates(self) -> int:
        return self.templates.num_templates if self.templates is not None else 0

    def require_generator(self) -> Generator:
        """The generator, for callers that make keypoints from audio (a pose VAE saved on its own has none)."""
        if self.generator is None:
            raise CheckpointError(f"model {self.config.name!r} is a pose VAE without a generator: it cannot make "
                                  "keypoints from audio")
        return self.generator

    def require_templates(self) -> TemplateBank:
        """The template table, for callers that train or read it (a model without templates has none)."""
        if self.templates is None:
            raise TemplateError(f"model {self.config.name!r} has no template table")
        return self.templates

    def template_table(self) -> torch.Tensor:
        if self.templates is None:
            raise TemplateError("this model has no template table")
        return self.templates.table.detach()

    @torch.no_grad()
    def vae_encode(self, poses: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised hierarchical poses ``(B, T, 2, 121)`` -> ``(mu, logvar)``, each ``(B, code_dim)``."""
        if self.pose_encoder is None:
            raise TemplateError("this model carries no pose encoder: load it with a VAE checkpoint")
        posterior = self.pose_encoder(poses)
        return posterior.mean, posterior.logvar

    @torch.no_grad()
    def vae_decode(self, code: torch.Tensor) -> torch.Tensor:
        """Codes ``(B, code_dim)`` -> normalised hierarchical poses ``(B, 64, 2, 121)``."""
        if self.pose_decoder is None:
            raise TemplateError("this model carries no pose decoder: load it with a whole VAE checkpoint")
        return self.pose_decoder(code)

    def to_pixels(self, normalised: torch.Tensor | np.ndarray) -> np.ndarray:
        """Model output ``(..., 2, 121)`` -> neck-relative pixels ``(..., 121, 2)`` (float64), y down.

        Uses the speaker statistics saved with the model; without them the normalised values are returned as is.
        """
        arr = normalised.detach().cpu().numpy() if isinstance(normalised, torch.Tensor) else np.asarray(normalised)
        points = coords_to_points(arr).astype(np.float64)
        return self.speaker.denormalise(points) if self.speaker is not None else points
