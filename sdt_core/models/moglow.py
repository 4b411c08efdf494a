"""MoGlow (Alexanderson et al., 2020): an autoregressive normalising flow over poses, conditioned on speech.

Each frame's pose ``x_t`` (the 242 normalised hierarchical coordinates) is the image of a Gaussian latent
``z_t`` under K invertible Glow steps, each step conditioned on the same vector ``c_t``: the last
``pose_context`` poses and a window of the mel spectrogram around t. One Glow step is

1. ActNorm: a learned per-channel affine (identity at the start: the poses are already standardised, and a
   data-dependent start would differ between DDP processes);
2. an invertible 1x1 convolution, i.e. a 242x242 matrix in the LU parametrisation (log-determinant: the sum of
   the log-magnitudes of U's diagonal);
3. an affine coupling: the first half of the channels passes unchanged, the second half is shifted and scaled by
   amounts an LSTM computes from the first half and ``c_t``; the LSTM's state runs over time, which is what
   makes the flow a sequence model.

Training maximises the exact log-likelihood (teacher forcing: the context holds the real previous poses).
Sampling draws ``z_t ~ N(0, τ²I)`` frame by frame and runs the steps backwards; the seed of the noise and the
temperature τ choose the take, so the same speech gives varied takes.

The conditioning vector is projected once to ``cond_dim`` channels shared by all K couplings: a rank-limited
factorisation of the LSTMs' input weights, which keeps a 12-step flow with 800-unit LSTMs trainable on a CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ..errors import ConfigError
from .baseline_configs import MoGlowConfig
from .config import ModelConfig
from .generator import frames_for_mel
from .layers import standardise_over_time
from .sdt import SDTModel

LOG_2PI = math.log(2 * math.pi)


@dataclass
class Sampling:
    """The noise of a stochastic model's take: a seeded generator (None: torch's global one) and τ."""

    generator: torch.Generator | None = None
    temperature: float | None = None  # None: the model's default


# ----------------------------------------------------------------------------------------------------------------
# Glow step parts. ``forward`` maps data to latent over a whole sequence ``(B, T, D)`` and returns the per-sample
# log-determinant ``(B,)``; ``reverse_frame`` maps one latent frame ``(B, D)`` back.


class ActNorm(nn.Module):
    """``y = (x + bias) · exp(logscale)`` per channel."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.bias = nn.Parameter(torch.zeros(channels))
        self.logscale = nn.Parameter(torch.zeros(channels))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logdet = x.shape[1] * self.logscale.sum()
        return (x + self.bias) * torch.exp(self.logscale), logdet.expand(x.shape[0])

    def reverse_frame(self, y: torch.Tensor) -> torch.Tensor:
        return y * torch.exp(-self.logscale) - self.bias


class InvertibleLinear(nn.Module):
    """An invertible D x D channel mixing (Glow's 1x1 convolution), ``W = P · L · (U + diag(sign · exp(log_s)))``.

    Starts as a random rotation; ``P`` and the signs stay fixed, L (unit lower), U (strict upper) and log_s learn.
    """

    def __init__(self, channels: int) -> None:
        super().__init__()
        w, _ = torch.linalg.qr(torch.randn(channels, channels))
        p, lower, upper = torch.linalg.lu(w)
        s = torch.diagonal(upper)
        self.register_buffer("perm", p)
        self.register_buffer("sign", torch.sign(s))
        self.register_buffer("lower_mask", torch.tril(torch.ones(channels, channels), -1), persistent=False)
        self.lower = nn.Parameter(lower * self.lower_mask)
        self.upper = nn.Parameter(torch.triu(upper, 1))
        self.log_s = nn.Parameter(torch.log(s.abs()))

    def weight(self) -> torch.Tensor:
        eye = torch.eye(self.perm.shape[0], dtype=self.lower.dtype, device=self.lower.device)
        lower = self.lower * self.lower_mask + eye
        upper = self.upper * self.lower_mask.T + torch.diag(self.sign * torch.exp(self.log_s))
        return self.perm @ lower @ upper  # (D, D)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logdet = x.shape[1] * self.log_s.sum()
        return x @ self.weight().T, logdet.expand(x.shape[0])

    def reverse_frame(self, y: torch.Tensor, inverse: torch.Tensor) -> torch.Tensor:
        """``inverse`` is ``weight()``'s inverse, computed once per take by the caller."""
        return y @ inverse.T


class AffineCoupling(nn.Module):
    """The second half of the channels shifted and scaled from the first half and the condition, by an LSTM."""

    def __init__(self, channels: int, cond_dim: int, hidden: int) -> None:
        super().__init__()
        self.split = channels // 2
        self.lstm = nn.LSTM(self.split + cond_dim, hidden, batch_first=True)
        self.out = nn.Linear(hidden, 2 * (channels - self.split))
        nn.init.zeros_(self.out.weight)  # every coupling starts as the same fixed scaling
        nn.init.zeros_(self.out.bias)

    def _shift_scale(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        shift, raw = self.out(h).chunk(2, dim=-1)
        return shift, torch.sigmoid(raw + 2.0)  # scale in (0, 1), 0.88 at the start: Glow's stable choice

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        xa, xb = x[..., : self.split], x[..., self.split :]
        h, _ = self.lstm(torch.cat([xa, cond], dim=-1))  # (B, T, H)
        shift, scale = self._shift_scale(h)
        return torch.cat([xa, (xb + shift) * scale], dim=-1), torch.log(scale).sum(dim=(1, 2))

    def reverse_frame(self, y: torch.Tensor, cond: torch.Tensor, state):
        ya, yb = y[:, : self.split], y[:, self.split :]
        h, state = self.lstm(torch.cat([ya, cond], dim=-1)[:, None], state)  # (B, 1, H)
        shift, scale = self._shift_scale(h[:, 0])
        return torch.cat([ya, yb / scale - shift], dim=-1), state


class GlowStep(nn.Module):
    def __init__(self, channels: int, cond_dim: int, hidden: int) -> None:
        super().__init__()
        self.actnorm = ActNorm(channels)
        self.mix = InvertibleLinear(channels)
        self.coupling = AffineCoupling(channels, cond_dim, hidden)

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x, ld1 = self.actnorm(x)
        x, ld2 = self.mix(x)
        x, ld3 = self.coupling(x, cond)
        return x, ld1 + ld2 + ld3

    def reverse_frame(self, y: torch.Tensor, cond: torch.Tensor, state, inverse: torch.Tensor):
        x, state = self.coupling.reverse_frame(y, cond, state)
        return self.actnorm.reverse_frame(self.mix.reverse_frame(x, inverse)), state


# ----------------------------------------------------------------------------------------------------------------
# The conditioned flow


@dataclass
class FlowOutput:
    """Latents ``(B, T, D)`` of a sequence and its exact log-likelihood per sample ``(B,)`` in nats."""

    z: torch.Tensor
    log_likelihood: torch.Tensor
    logdet: torch.Tensor  # (B,): log |det dz/dx| of the whole sequence map

    @property
    def nll_per_dim(self) -> torch.Tensor:
        """The training loss: mean negative log-likelihood per coordinate and frame (nats)."""
        b, t, d = self.z.shape
        return -self.log_likelihood.sum() / (b * t * d)


class MoGlowFlow(nn.Module):
    """Mel ``(B, 80, T_mel)`` + noise -> normalised hierarchical keypoints; ``log_prob`` trains it."""

    def __init__(self, cfg: MoGlowConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d = cfg.channels
        audio_dim = (cfg.audio_past + 1 + cfg.audio_future) * cfg.n_mels
        self.condition = nn.Linear(cfg.pose_context * d + audio_dim, cfg.cond_dim)
        self.steps = nn.ModuleList(GlowStep(d, cfg.cond_dim, cfg.hidden) for _ in range(cfg.steps))

    # -- the condition
    def audio_context(self, mel: torch.Tensor, num_frames: int) -> torch.Tensor:
        """Log-mel, normalised per band over the window, at the keypoint rate, with its context:
        ``(B, T, (past + 1 + future) · n_mels)``."""
        if mel.shape[1] != self.cfg.n_mels:
            raise ValueError(f"moglow expects {self.cfg.n_mels} mel bands, got {mel.shape[1]}")
        x = standardise_over_time(torch.log(mel + 1e-6))  # (B, M, T_mel)
        x = F.adaptive_avg_pool1d(x, num_frames)  # (B, M, T)
        x = F.pad(x, (self.cfg.audio_past, self.cfg.audio_future), mode="replicate")  # (B, M, T + past + future)
        x = x.unfold(2, self.cfg.audio_past + 1 + self.cfg.audio_future, 1)  # (B, M, T, W)
        return x.permute(0, 2, 3, 1).reshape(x.shape[0], num_frames, -1)  # (B, T, W·M), oldest frame first

    def pose_context(self, poses: torch.Tensor) -> torch.Tensor:
        """``(B, T, D)`` -> the previous ``pose_context`` frames of each frame, zeros before the start,
        ``(B, T, pose_context · D)`` oldest first."""
        n = self.cfg.pose_context
        padded = F.pad(poses, (0, 0, n, 0))  # (B, n + T, D)
        ctx = padded.unfold(1, n, 1)[:, : poses.shape[1]]  # (B, T, D, n)
        return ctx.transpose(2, 3).reshape(poses.shape[0], poses.shape[1], -1)

    # -- density
    def log_prob(self, poses: torch.Tensor, mel: torch.Tensor, keep: torch.Tensor | None = None) -> FlowOutput:
        """Exact log-likelihood of ``poses`` ``(B, T, 2, K)`` given their speech ``mel``.

        Args:
            keep: ``(B, T)`` booleans; frames where it is False see a zeroed pose context (data dropout).
        """
        b, t = poses.shape[:2]
        x = poses.reshape(b, t, -1)  # (B, T, D), x channels then y
        ctx = self.pose_context(x)
        if keep is not None:
            ctx = ctx * keep[..., None].to(ctx.dtype)
        cond = self.condition(torch.cat([ctx, self.audio_context(mel, t)], dim=-1))  # (B, T, C)
        logdet = x.new_zeros(b)
        for step in self.steps:
            x, ld = step(x, cond)
            logdet = logdet + ld
        log_pz = -0.5 * (x.pow(2) + LOG_2PI).sum(dim=(1, 2))
        return FlowOutput(x, log_pz + logdet, logdet)

    # -- sampling
    @torch.no_grad()
    def decode(self, mel: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """The inverse of :meth:`log_prob`'s map: latents ``(B, T, D)`` -> poses ``(B, T, D)``, frame by frame,
        each frame's pose context made of the poses decoded before it."""
        b, num_frames, d = z.shape
        audio = self.audio_context(mel, num_frames)  # (B, T, A)
        inverses = [torch.linalg.inv(step.mix.weight()) for step in self.steps]
        history = z.new_zeros(b, self.cfg.pose_context, d)  # the previous frames, oldest first
        states: list = [None] * len(self.steps)
        frames = []
        for t in range(num_frames):
            cond = self.condition(torch.cat([history.reshape(b, -1), audio[:, t]], dim=-1))  # (B, C)
            x = z[:, t]
            for k in reversed(range(len(self.steps))):
                x, states[k] = self.steps[k].reverse_frame(x, cond, states[k], inverses[k])
            frames.append(x)
            history = torch.cat([history[:, 1:], x[:, None]], dim=1)
        return torch.stack(frames, dim=1)  # (B, T, D)

    @torch.no_grad()
    def forward_raw(self, mel: torch.Tensor, num_frames: int, template: torch.Tensor | None = None, *,
                    sampling: Sampling | None = None) -> torch.Tensor:
        """Sample a take, ``z ~ N(0, τ²I)``: ``(B, 2·K, T)`` in the raw layout (channels 0..K-1 are x)."""
        del template  # no template input
        sampling = sampling or Sampling()
        tau = self.cfg.temperature if sampling.temperature is None else float(sampling.temperature)
        if not tau > 0:
            raise ValueError(f"the sampling temperature must be positive, got {tau}")
        z = torch.randn(mel.shape[0], num_frames, self.cfg.channels, generator=sampling.generator)
        return self.decode(mel, (tau * z).to(mel.device, mel.dtype)).transpose(1, 2)  # (B, D, T)

    def forward(self, mel: torch.Tensor, template: torch.Tensor | None = None, num_frames: int | None = None, *,
                sampling: Sampling | None = None) -> torch.Tensor:
        """A sampled take ``(B, T, 2, K)`` of normalised hierarchical coordinates for ``mel`` ``(B, 80, T_mel)``."""
        num_frames = frames_for_mel(mel.shape[-1]) if num_frames is None else num_frames
        raw = self.forward_raw(mel, num_frames, template, sampling=sampling)
        b, _, t = raw.shape
        return raw.permute(0, 2, 1).reshape(b, t, 2, self.cfg.num_points)


class MoGlow(SDTModel):
    """SDT's model interface (mel front-end, speaker mapping, no templates) around the conditioned flow.

    ``generator(mel, None, sampling=Sampling(generator, temperature))`` samples a take; ``generator.log_prob``
    gives the training objective.
    """

    def __init__(self, config: ModelConfig) -> None:
        if config.generator is not None:
            raise ConfigError("a moglow model has no SDT generator config")
        family = config.family_config or MoGlowConfig()
        if family.n_mels != config.audio.n_mels:
            raise ConfigError(f"moglow n_mels {family.n_mels} differs from the front-end's {config.audio.n_mels}")
        super().__init__(config)
        self.generator = MoGlowFlow(family)


__all__ = ["FlowOutput", "MoGlow", "MoGlowConfig", "MoGlowFlow", "Sampling"]
