"""Typed configs of the paper's baselines, one frozen dataclass per family (and the shared discriminator).

They live apart from their models, without torch, so that ``ModelConfig.from_dict`` can rebuild any model file's
config (the numpy engine reads configs too) and the model modules can import ``config.py`` without a cycle.
Each model module re-exports its own config.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from ..errors import ConfigError
from ..keypoints import NUM_POINTS


@dataclass(frozen=True)
class MotionDiscriminatorConfig:
    """Widths of the three hidden conv layers (k4 s2, k4 s2, k3 s1), their norm and LeakyReLU slope."""

    channels: tuple[int, ...] = (256, 512, 1024)
    norm: Literal["bn", "in", "none"] = "bn"
    leaky_slope: float = 0.2
    motion: bool = True  # score frame differences (the reference's MOTION=True); False: the poses themselves

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(int(c) for c in self.channels))
        if len(self.channels) != 3 or min(self.channels) < 1:
            raise ConfigError(f"discriminator channels must be three positive widths, got {list(self.channels)}")
        if self.norm not in ("bn", "in", "none"):
            raise ConfigError(f"discriminator norm must be 'bn', 'in' or 'none', got {self.norm!r}")


@dataclass(frozen=True)
class Speech2GestureConfig:
    """What Speech2Gesture adds to the plain regressor (``ModelConfig.generator``): its discriminator."""

    discriminator: MotionDiscriminatorConfig = field(default_factory=MotionDiscriminatorConfig)

    def __post_init__(self) -> None:
        if isinstance(self.discriminator, dict):  # rebuilt from a file's JSON
            try:
                object.__setattr__(self, "discriminator", MotionDiscriminatorConfig(**self.discriminator))
            except TypeError as exc:
                raise ConfigError(f"bad discriminator config: {exc}") from exc


@dataclass(frozen=True)
class AudioBodyDynamicsConfig:
    """Sizes of the three part LSTMs and their input."""

    mfcc: int = 28  # MFCC coefficients per frame (the input channels)
    hidden: int = 800  # LSTM units per part (the original: 200)
    layers: int = 1  # stacked LSTM layers per part
    delay: int = 6  # frames the output lags the audio (0.4 s at 15 fps)
    num_points: int = NUM_POINTS  # the 121-point layout of keypoints.py

    def __post_init__(self) -> None:
        for name in ("mfcc", "hidden", "layers"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"audio-body-dynamics {name} must be at least 1, got {getattr(self, name)}")
        if self.delay < 0:
            raise ConfigError(f"audio-body-dynamics delay must be 0 or more frames, got {self.delay}")
        if self.num_points != NUM_POINTS:
            raise ConfigError(f"audio-body-dynamics predicts the 121-point layout, got num_points={self.num_points}")


@dataclass(frozen=True)
class MoGlowConfig:
    """Sizes of the flow and of its condition."""

    hidden: int = 800  # H: LSTM units of each coupling's conditioner
    steps: int = 12  # K: Glow steps
    pose_context: int = 5  # previous frames in the condition (1/3 s at 15 fps)
    audio_past: int = 2  # mel frames (at the keypoint rate) before t in the condition
    audio_future: int = 4  # and after t: the pose may anticipate the speech
    cond_dim: int = 256  # the condition's shared projection
    temperature: float = 1.0  # default τ of the sampling noise
    pose_dropout: float = 0.1  # share of training frames whose pose context is zeroed (MoGlow's data dropout)
    num_points: int = NUM_POINTS  # the 121-point layout of keypoints.py
    n_mels: int = 80

    def __post_init__(self) -> None:
        for name in ("hidden", "steps", "pose_context", "cond_dim", "n_mels"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"moglow {name} must be at least 1, got {getattr(self, name)}")
        if self.audio_past < 0 or self.audio_future < 0:
            raise ConfigError(f"moglow audio context must be 0 or more frames, got past={self.audio_past} "
                              f"future={self.audio_future}")
        if not self.temperature > 0:
            raise ConfigError(f"moglow temperature must be positive, got {self.temperature}")
        if not 0 <= self.pose_dropout < 1:
            raise ConfigError(f"moglow pose_dropout must be within [0, 1), got {self.pose_dropout}")
        if self.num_points != NUM_POINTS:
            raise ConfigError(f"moglow predicts the 121-point layout, got num_points={self.num_points}")

    @property
    def channels(self) -> int:
        return 2 * self.num_points  # D, the flow's width


# family -> the typed config of its ``ModelConfig.family_config`` (the SDT family has none)
FAMILY_CONFIGS: dict[str, type] = {"s2g": Speech2GestureConfig, "abd": AudioBodyDynamicsConfig,
                                   "moglow": MoGlowConfig}
