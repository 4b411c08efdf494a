"""Typed configuration of the model: one frozen dataclass per component, composed into :class:`ModelConfig`.

A checkpoint stores ``ModelConfig.to_dict()``; :meth:`ModelConfig.from_dict` rebuilds it and rejects unknown keys,
so that a typo or a file from another tool fails loudly instead of being ignored.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Literal

from ..audio.rate import SAMPLE_RATE
from ..errors import ConfigError
from ..keypoints import NUM_POINTS
from .baseline_configs import FAMILY_CONFIGS


@dataclass(frozen=True)
class AudioConfig:
    """Speech front-end: a linear-power mel spectrogram exactly as the reference computes it (no log)."""

    sample_rate: int = SAMPLE_RATE  # Hz
    fps: int = 15  # keypoint frames per second
    n_fft: int = 512
    win_length: int = 400  # periodic Hann, centred in n_fft
    hop_length: int = 160  # samples; 100 mel frames per second
    n_mels: int = 80
    f_min: float = 55.0  # Hz
    f_max: float = 7500.0  # Hz


@dataclass(frozen=True)
class GeneratorConfig:
    """Audio encoder + 1-D UNet + head (the reference's ``SequenceGeneratorCNN``)."""

    template_dim: int = 32  # C; 0 means no template input (plain regression)
    channels: int = 256
    num_points: int = NUM_POINTS  # the 121-point layout of keypoints.py
    norm: Literal["in", "bn"] = "in"
    leaky_slope: float = 0.2


@dataclass(frozen=True)
class VAEConfig:
    """Pose-sequence VAE ("Pose2Pose"): encoder for FTD and template-VAE, decoder for reconstruction."""

    code_dim: int = 32
    channels: int = 256
    num_points: int = NUM_POINTS  # the 121-point layout of keypoints.py
    clip_frames: int = 64  # the decoder always produces this many frames
    norm: Literal["bn", "in"] = "bn"
    leaky_slope: float = 0.2


TemplateKind = Literal["none", "bp", "vae"]
Family = Literal["sdt", "s2g", "abd", "moglow"]  # model families: sdt_core.models.registry maps each to its class


@dataclass(frozen=True)
class ModelConfig:
    """Everything needed to rebuild a model from its weights."""

    name: str = "sdt"
    template_kind: TemplateKind = "bp"  # which table the template bank came from
    num_templates: int = 0  # rows of the template bank (training clips)
    audio: AudioConfig = field(default_factory=AudioConfig)
    generator: GeneratorConfig | None = field(default_factory=GeneratorConfig)  # None: a pose VAE on its own
    template_frames: int = 0  # 0: one template per clip; F: frame-wise templates of F frames (ablation)
    vae: VAEConfig | None = None  # present when the checkpoint carries a pose encoder (FTD, template-VAE)
    vae_decoder: bool = False  # whether the pose decoder is carried too (a whole VAE, not just its encoder)
    speaker: dict[str, Any] | None = None  # SpeakerStats.to_flat(): maps model output to pixels
    notes: str = ""
    family: Family = "sdt"  # which model family the weights belong to (the paper's baselines besides SDT)
    family_config: Any = None  # the family's own typed config (baseline_configs.FAMILY_CONFIGS); None: sdt

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        d = dict(d)
        nested = {"audio": AudioConfig, "generator": GeneratorConfig, "vae": VAEConfig}
        for key, sub in nested.items():
            if d.get(key) is not None:
                d[key] = _build(sub, d[key], key)
        family = d.get("family", "sdt")
        if family != "sdt" or d.get("family_config") is not None:
            if family not in FAMILY_CONFIGS:
                raise ConfigError(f"unknown model family {family!r}; known: sdt, {', '.join(FAMILY_CONFIGS)}")
            d["family_config"] = _build(FAMILY_CONFIGS[family], d.get("family_config") or {}, "family_config")
        return _build(cls, d, "model")


def _build(cls: type, values: dict[str, Any], where: str) -> Any:
    if not isinstance(values, dict):
        raise ConfigError(f"config section {where!r} must be a mapping, got {type(values).__name__}")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"unknown config key(s) in {where!r}: {unknown}; known keys: {sorted(known)}")
    try:
        return cls(**values)
    except TypeError as exc:
        raise ConfigError(f"bad config section {where!r}: {exc}") from exc
