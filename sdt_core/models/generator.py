"""The speech-to-keypoints generator: 2-D audio encoder, template concatenation, 1-D UNet, head.

Layer tables: ``shared/notes/sdt_reference.md`` §3.2-3.3 (the reference's ``SequenceGeneratorCNN``).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from .config import AudioConfig, GeneratorConfig
from .layers import ConvNormAct, Head1d, upsample_to


class AudioEncoder(nn.Module):
    """Mel ``(B, 80, T_mel)`` -> per-frame audio features ``(B, C, T)``.

    Eight 2-D conv blocks bring the 80 mel bins down to 5 rows; a bilinear resize to ``(1, T)`` then picks the
    middle row and resamples time to the keypoint frame rate, so any audio length works.
    """

    def __init__(self, cfg: GeneratorConfig) -> None:
        super().__init__()
        norm, slope, c = cfg.norm, cfg.leaky_slope, cfg.channels
        q, h = c // 4, c // 2  # 64 and 128 at the reference's width of 256
        spec = [  # (in, out, downsample); the last layer collapses 10 mel rows to 5 with a (6, 3) kernel
            (1, q, False), (q, q, True), (q, h, False), (h, h, True),
            (h, c, False), (c, c, True), (c, c, False),
        ]
        layers = [ConvNormAct(i, o, dims=2, downsample=d, norm=norm, leaky_slope=slope) for i, o, d in spec]
        layers.append(ConvNormAct(c, c, dims=2, kernel=(6, 3), stride=1, padding=0, norm=norm, leaky_slope=slope))
        self.layers = nn.Sequential(*layers)

    def forward(self, mel: torch.Tensor, num_frames: int) -> torch.Tensor:
        # channels-last lets oneDNN pick faster 2-D kernels here: the encoder runs ~20% faster on the CPU and
        # the generator's output moves by ~3e-5 relative (measured against the reference vectors).
        x = mel.unsqueeze(1).contiguous(memory_format=torch.channels_last)  # (B, 1, 80, T_mel)
        x = self.layers(x).contiguous()  # (B, C, 5, T')
        x = F.interpolate(x, size=(1, num_frames), mode="bilinear", align_corners=False)  # (B, C, 1, T)
        return x.squeeze(2)  # (B, C, T)


class UNet1d(nn.Module):
    """Seven encoder convs (two at full length, five halving it) and five decoder convs with additive skips."""

    def __init__(self, in_ch: int, cfg: GeneratorConfig) -> None:
        super().__init__()
        norm, slope, c = cfg.norm, cfg.leaky_slope, cfg.channels
        self.down = nn.ModuleList(
            [ConvNormAct(in_ch, c, norm=norm, leaky_slope=slope), ConvNormAct(c, c, norm=norm, leaky_slope=slope)]
            + [ConvNormAct(c, c, downsample=True, norm=norm, leaky_slope=slope) for _ in range(5)]
        )
        self.up = nn.ModuleList(ConvNormAct(c, c, norm=norm, leaky_slope=slope) for _ in range(5))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for layer in self.down:  # lengths T, T, T/2, T/4, T/8, T/16, T/32
            x = layer(x)
            skips.append(x)
        x = skips.pop()
        for layer in self.up:  # d5 .. d1: upsample to the skip's length, add it, convolve
            skip = skips.pop()
            x = layer(upsample_to(x, skip.shape[-1]) + skip)
        return x  # (B, C, T)


MIN_FRAMES = 32  # five halvings must leave at least one time step


class Generator(nn.Module):
    """Mel spectrogram + template -> normalised hierarchical keypoints.

    ``audio`` is the front-end the mel comes from (hop, sample rate) and the keypoint frame rate: it sets the frame
    count when none is given.
    """

    def __init__(self, cfg: GeneratorConfig, audio: AudioConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        self.audio = audio or AudioConfig()
        self.audio_encoder = AudioEncoder(cfg)
        self.unet = UNet1d(cfg.channels + cfg.template_dim, cfg)
        self.head = Head1d(cfg.channels, 2 * cfg.num_points, norm=cfg.norm, leaky_slope=cfg.leaky_slope)

    def forward_raw(self, mel: torch.Tensor, num_frames: int, template: torch.Tensor | None = None) -> torch.Tensor:
        """Like :meth:`forward` but returns the head's raw ``(B, 2·K, T)`` output: channels 0..K-1 are x."""
        if num_frames < MIN_FRAMES:
            raise ValueError(f"the generator needs at least {MIN_FRAMES} frames per window, got {num_frames}")
        return self.decode_raw(self.audio_encoder(mel, num_frames), template)

    def decode_raw(self, features: torch.Tensor, template: torch.Tensor | None = None) -> torch.Tensor:
        """The part after the audio encoder: its features ``(B, C, T)`` + template -> raw ``(B, 2·K, T)``.

        Training with a frozen audio encoder feeds cached features here (``sdt train --set freeze_audio=true``).
        """
        x = features
        if self.cfg.template_dim:
            x = torch.cat([x, self._template_track(template, x.shape[0], x.shape[-1]).to(x.dtype)], dim=1)
        return self.head(self.unet(x))  # (B, 2K, T)

    def _template_track(self, template: torch.Tensor | None, batch: int, num_frames: int) -> torch.Tensor:
        """Template ``(B, D)`` repeated over time, or a frame-wise ``(B, D, T')`` resampled to T -> ``(B, D, T)``."""
        dim = self.cfg.template_dim
        if template is None:
            raise ValueError(f"this generator needs a ({batch}, {dim}) template")
        if template.ndim == 2 and template.shape == (batch, dim):
            return template[:, :, None].expand(-1, -1, num_frames)
        if template.ndim == 3 and template.shape[:2] == (batch, dim):  # frame-wise templates (Table 1 ablation)
            return template if template.shape[2] == num_frames else upsample_to(template, num_frames)
        raise ValueError(f"template must be ({batch}, {dim}) or ({batch}, {dim}, frames), got "
                         f"{tuple(template.shape)}")

    def forward(self, mel: torch.Tensor, template: torch.Tensor | None = None,
                num_frames: int | None = None) -> torch.Tensor:
        """Args:
            mel: ``(B, n_mels, T_mel)`` linear-power mel at 100 frames/s.
            template: ``(B, template_dim)``; ignored shape check when the model has no template input.
            num_frames: keypoint frames to produce; default: the frame count of the audio that gave this mel
                (:func:`frames_for_mel` with the generator's audio config: ``round((T_mel - 1) · 0.15)`` at
                16 kHz, hop 160, 15 fps).

        Returns:
            ``(B, T, 2, K)`` normalised hierarchical coordinates, ``[..., 0, k]`` x and ``[..., 1, k]`` y.
        """
        if num_frames is None:
            num_frames = frames_for_mel(mel.shape[-1], self.audio)
        raw = self.forward_raw(mel, num_frames, template)
        b, _, t = raw.shape
        return raw.permute(0, 2, 1).reshape(b, t, 2, self.cfg.num_points)  # (B, T, 2, K)


def frames_for_mel(mel_frames: int, audio: AudioConfig | None = None) -> int:
    """Keypoint frames matching a mel of ``mel_frames`` frames at ``audio``'s hop and rates (default: the
    reference's, 427 -> 64, 1201 -> 180, 6001 -> 900)."""
    audio = audio or AudioConfig()
    return round((mel_frames - 1) * audio.hop_length * audio.fps / audio.sample_rate)
