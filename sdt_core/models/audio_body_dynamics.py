"""Audio to Body Dynamics (Shlizerman et al., CVPR 2018) as the SDT paper compares it: recurrent regression from
MFCCs, with separate LSTMs for the body, the hands and the face.

Each part has its own single-layer LSTM (hidden size 800 as in the SDT paper's comparison; the original used 200)
reading the same 28 MFCCs per keypoint frame, and a linear read-out of that part's coordinates. The LSTMs run
``delay`` frames ahead of their output, the original's time delay: the pose of frame t is read after the network
has heard the audio up to frame t + delay.

The MFCCs come from librosa (``librosa.feature.mfcc``: type-II orthonormal DCT of the log mel energies) applied
to the model's own mel spectrogram, then normalised per coefficient over the window (cepstral mean and variance
normalisation) and averaged down to the keypoint frame rate.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ..errors import ConfigError
from ..keypoints import BODY, FACE, LEFT_HAND, RIGHT_HAND
from .baseline_configs import AudioBodyDynamicsConfig
from .config import ModelConfig
from .generator import frames_for_mel
from .layers import standardise_over_time
from .sdt import SDTModel

PARTS: dict[str, tuple[int, ...]] = {"body": BODY, "hands": LEFT_HAND + RIGHT_HAND, "face": FACE}


def mfcc_from_mel(mel: torch.Tensor, n_mfcc: int) -> torch.Tensor:
    """Linear-power mel ``(B, n_mels, T_mel)`` -> MFCC ``(B, n_mfcc, T_mel)`` with librosa.

    The log is taken against a fixed reference (1.0) and without librosa's ``top_db`` clipping, so that a frame's
    coefficients do not depend on the loudest frame of its window.
    """
    import librosa  # imported here: only this model family needs it, and it takes a while to load

    n_mels = mel.shape[1]
    if n_mfcc > n_mels:
        raise ConfigError(f"{n_mfcc} MFCCs need at least as many mel bands, the front-end has {n_mels}")
    power = mel.detach().cpu().double().numpy()
    log_mel = librosa.power_to_db(power, ref=1.0, amin=1e-10, top_db=None)
    mfcc = librosa.feature.mfcc(S=log_mel, n_mfcc=n_mfcc, dct_type=2, norm="ortho")  # (B, n_mfcc, T_mel)
    return torch.from_numpy(np.ascontiguousarray(mfcc, np.float32)).to(mel.device)


class AudioBodyDynamicsNetwork(nn.Module):
    """Mel ``(B, 80, T_mel)`` -> normalised hierarchical keypoints, one LSTM per body part."""

    def __init__(self, cfg: AudioBodyDynamicsConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.lstms = nn.ModuleDict({name: nn.LSTM(cfg.mfcc, cfg.hidden, cfg.layers, batch_first=True)
                                    for name in PARTS})
        self.heads = nn.ModuleDict({name: nn.Linear(cfg.hidden, 2 * len(points)) for name, points in PARTS.items()})
        k = cfg.num_points
        for name, points in PARTS.items():  # the part's x channels, then its y channels, in the raw (2K,) layout
            idx = torch.tensor([*points, *(k + p for p in points)])
            self.register_buffer(f"channels_{name}", idx, persistent=False)

    def features(self, mel: torch.Tensor, num_frames: int) -> torch.Tensor:
        """MFCC per keypoint frame, normalised, with ``delay`` repeated last frames: ``(B, T + delay, mfcc)``."""
        mfcc = standardise_over_time(mfcc_from_mel(mel, self.cfg.mfcc))  # (B, C, T_mel)
        x = F.adaptive_avg_pool1d(mfcc, num_frames)  # (B, C, T): the ~6.7 mel frames of each keypoint frame
        if self.cfg.delay:
            x = F.pad(x, (0, self.cfg.delay), mode="replicate")  # (B, C, T + delay)
        return x.transpose(1, 2)

    def forward_raw(self, mel: torch.Tensor, num_frames: int, template: torch.Tensor | None = None) -> torch.Tensor:
        """Like :meth:`forward` but returns the raw ``(B, 2·K, T)`` layout: channels 0..K-1 are x."""
        del template  # no template input
        x = self.features(mel, num_frames)
        out = x.new_zeros(x.shape[0], 2 * self.cfg.num_points, num_frames)
        for name, lstm in self.lstms.items():
            h, _ = lstm(x)  # (B, T + delay, H)
            part = self.heads[name](h[:, self.cfg.delay:])  # (B, T, 2·|part|)
            out[:, getattr(self, f"channels_{name}")] = part.transpose(1, 2)
        return out

    def forward(self, mel: torch.Tensor, template: torch.Tensor | None = None,
                num_frames: int | None = None) -> torch.Tensor:
        """Args: mel ``(B, n_mels, T_mel)``; num_frames (default: the frames of the audio behind the mel).

        Returns ``(B, T, 2, K)`` normalised hierarchical coordinates.
        """
        num_frames = frames_for_mel(mel.shape[-1]) if num_frames is None else num_frames
        raw = self.forward_raw(mel, num_frames, template)
        b, _, t = raw.shape
        return raw.permute(0, 2, 1).reshape(b, t, 2, self.cfg.num_points)


class AudioToBodyDynamics(SDTModel):
    """SDT's model interface (mel front-end, speaker mapping, no templates) around the part LSTMs."""

    def __init__(self, config: ModelConfig) -> None:
        if config.generator is not None:
            raise ConfigError("an audio-body-dynamics model has no SDT generator config")
        super().__init__(config)
        self.generator = AudioBodyDynamicsNetwork(config.family_config or AudioBodyDynamicsConfig())


__all__ = ["AudioBodyDynamicsConfig", "AudioBodyDynamicsNetwork", "AudioToBodyDynamics", "mfcc_from_mel"]
