"""Typed training configuration, read from TOML or JSON and overridden with dotted ``key=value`` pairs.

Defaults are the paper's: Adam 1e-4, batch 32, 100 epochs, learning rate ×0.1 at epochs 90 and 98, 32-d templates,
L1 weight 1.0, template KL weight 0.1 (template-BP), VAE KL weight 0.1 (the reference after its fix).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args, get_type_hints

from ..errors import ConfigError
from ..models.baseline_configs import AudioBodyDynamicsConfig, MoGlowConfig, MotionDiscriminatorConfig

Variant = Literal["none", "bp", "bp-frame", "vae", "sdt-vae", "s2g", "abd", "moglow"]
VARIANTS: tuple[str, ...] = get_args(Variant)
BASELINES: tuple[str, ...] = ("s2g", "abd", "moglow")  # the paper's comparison methods, each a model family


@dataclass(frozen=True)
class DataConfig:
    root: str = "data/benchmark"  # folder that holds speaker folders (the S2G/SDT layout)
    speaker: str = "benchmark"
    num_workers: int = 0  # DataLoader workers; 0 keeps runs bit-reproducible on the CPU


@dataclass(frozen=True)
class OptimConfig:
    lr: float = 1e-4
    template_lr_scale: float = 1.0  # template-BP table: lr × this (the reference's LR_SCALING)
    weight_decay: float = 0.0
    milestones: tuple[int, ...] = (90, 98)  # epochs after which lr is multiplied by gamma
    gamma: float = 0.1
    # Clip the global norm of the gradient to this before each step (0 = off; the reference does not clip). A
    # normalising flow's loss can spike by orders of magnitude in one step (MoGlow at 3e-4 went from 0.1 to 2,457);
    # the step's norm before clipping is logged as ``grad_norm``.
    grad_clip: float = 0.0


@dataclass(frozen=True)
class LossConfig:
    l1: float = 1.0  # LAMBDA_REG
    template_kl: float = 0.1  # LAMBDA_CLIP_KL, batch KL of template-BP codes
    vae_kl: float = 0.1  # LAMBDA_KL of the pose VAE
    gan: float = 0.1  # LAMBDA_GAN: Speech2Gesture's LSGAN terms (generator and discriminator)
    # Motion terms of the template variants (issue 12; 0 = off): L1 on frame-to-frame differences and on second
    # differences, L1 between each clip's per-coordinate std over time (generated vs real), and the weight of
    # Speech2Gesture's motion discriminator (shaped by the `discriminator` section) beside their regression.
    # motion_speed matches each clip's per-coordinate mean speed (mean |first difference|) and motion_accel its
    # mean |second difference|: how fast a clip moves and how sharply, whatever the phase (a hedging regression
    # swings slowly; a jittery one has too much acceleration for its speed).
    velocity: float = 0.0
    acceleration: float = 0.0
    motion_std: float = 0.0
    motion_gan: float = 0.0
    motion_speed: float = 0.0
    motion_accel: float = 0.0
    # Frames left out at each end of a clip by motion_std, motion_speed and motion_accel. A 64-frame clip
    # generated on its own starts with a swing (the UNet's zero padding), which a whole take, generated in long
    # windows, never shows: with no margin those terms are met by that swing instead of by motion in the clip.
    motion_margin: int = 0
    # Average motion_std, motion_speed and motion_accel over each part (body, face, left hand, right hand), the
    # four parts counting equally, instead of over every coordinate: per coordinate, the body's 9 points (the
    # arms whose motion a viewer sees and the targets measure) are 7 % of each term and the face's 70 are 58 %.
    motion_by_part: bool = False
    # L1 between generated and real 2-D limb lengths (shoulder span, arms, finger bones) frame by frame, in
    # shoulder spans: keeps a moving take's limbs their length (0 = off).
    limb_length: float = 0.0


@dataclass(frozen=True)
class TrainConfig:
    variant: Variant = "bp"
    name: str = ""  # run and model name; default: the variant
    out_dir: str = "runs/run"
    epochs: int = 100
    batch_size: int = 32  # global batch, split across processes
    template_dim: int = 32  # C
    channels: int = 256  # generator / VAE width (the paper's 256)
    template_frames: int = 64  # frame-wise templates: frames per row (bp-frame only)
    vae_checkpoint: str = ""  # sdt-vae: the trained pose VAE whose code table gives the templates
    init_from: str = ""  # a model file whose weights start this run (same variant family and width; fine-tuning)
    freeze_audio: bool = False  # keep the audio encoder fixed (as init_from left it) and train on cached features
    feature_cache: str = ""  # freeze_audio: a file keeping those features between runs (made when missing)
    seed: int = 0
    max_steps: int = 0  # stop after this many optimiser steps (0: run every epoch); for smoke runs
    validate_every: int = 1  # epochs
    checkpoint_every: int = 1  # epochs
    log_every: int = 20  # steps
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    discriminator: MotionDiscriminatorConfig = field(default_factory=MotionDiscriminatorConfig)  # s2g, motion_gan
    abd: AudioBodyDynamicsConfig = field(default_factory=AudioBodyDynamicsConfig)  # abd
    moglow: MoGlowConfig = field(default_factory=MoGlowConfig)  # moglow

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ConfigError(f"unknown variant {self.variant!r}; expected one of {', '.join(VARIANTS)}")
        if self.batch_size < 2:
            raise ConfigError("batch_size must be at least 2 (the template KL needs batch statistics)")
        if self.epochs < 1:
            raise ConfigError("epochs must be at least 1")
        if not (math.isfinite(self.optim.grad_clip) and self.optim.grad_clip >= 0):
            raise ConfigError(f"optim.grad_clip must be a finite number >= 0 (0 = off), got {self.optim.grad_clip}")
        loss = self.loss
        motion = (loss.velocity, loss.acceleration, loss.motion_std, loss.motion_gan, loss.motion_speed,
                  loss.motion_accel, loss.limb_length)
        names = "velocity, acceleration, motion_std, motion_gan, motion_speed, motion_accel and limb_length"
        if min(motion) < 0:
            raise ConfigError(f"loss weights {names} must be >= 0")
        if not 0 <= loss.motion_margin <= 24:  # a 64-frame clip keeps at least 16 frames for the motion terms
            raise ConfigError(f"loss.motion_margin must be within 0..24 frames, got {loss.motion_margin}")
        matching = (loss.motion_std, loss.motion_speed, loss.motion_accel)
        if (loss.motion_margin or loss.motion_by_part) and not any(matching):
            raise ConfigError("loss.motion_margin and loss.motion_by_part shape the motion_std, motion_speed and "
                              "motion_accel terms, and all three are 0: set one of them, or leave these two off")
        if any(motion) and self.variant not in ("none", "bp", "bp-frame", "sdt-vae"):
            raise ConfigError(f"{names} are for the template variants (none, bp, bp-frame, sdt-vae), "
                              f"not {self.variant}")
        if self.freeze_audio and self.variant not in ("none", "bp", "bp-frame", "sdt-vae"):
            raise ConfigError(f"freeze_audio is for the template variants, not {self.variant}")
        if self.variant == "sdt-vae" and not self.vae_checkpoint:
            raise ConfigError("variant sdt-vae needs vae_checkpoint: the pose VAE trained on the same train split")

    @property
    def run_name(self) -> str:
        return self.name or self.variant

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_SECTIONS = {"data": DataConfig, "optim": OptimConfig, "loss": LossConfig,
             "discriminator": MotionDiscriminatorConfig, "abd": AudioBodyDynamicsConfig, "moglow": MoGlowConfig}


def _coerce(value: Any, annotation: Any, key: str) -> Any:
    """Bring a TOML/JSON/command-line value to the field's type (strings from ``--set`` included)."""
    origin = getattr(annotation, "__origin__", None)
    try:
        if annotation is bool:
            if isinstance(value, str):
                if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError(value)
                return value.lower() in ("true", "1", "yes")
            return bool(value)
        if annotation is int:
            return int(value)
        if annotation is float:
            return float(value)
        if origin is tuple:
            if isinstance(value, str):
                value = [v for v in value.replace("[", "").replace("]", "").split(",") if v.strip()]
            return tuple(int(v) for v in value)
        if annotation is str or origin is Literal:
            return str(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"config key {key!r}: cannot use {value!r} ({exc})") from exc
    return value


def _build(cls: type, values: dict[str, Any], where: str) -> Any:
    hints = get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"unknown config key(s) {[f'{where}{k}' for k in unknown]}; known in this section: "
                          f"{sorted(known)}")
    kwargs = {}
    for key, value in values.items():
        if key in _SECTIONS and cls is TrainConfig:
            if not isinstance(value, dict):
                raise ConfigError(f"config section {key!r} must be a table")
            kwargs[key] = _build(_SECTIONS[key], value, f"{key}.")
        else:
            kwargs[key] = _coerce(value, hints[key], f"{where}{key}")
    return cls(**kwargs)


def load_config(path: str | Path | None = None, overrides: list[str] | tuple[str, ...] = ()) -> TrainConfig:
    """Read ``path`` (TOML or JSON; none: the defaults) and apply ``key=value`` overrides (dotted for sections)."""
    values: dict[str, Any] = {}
    if path is not None:
        path = Path(path)
        try:
            text = path.read_text()
            values = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"cannot read training config {path}: {exc}") from exc
    for item in overrides:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"override {item!r} is not key=value")
        parts = key.strip().split(".")
        target = values
        for part in parts[:-1]:
            target = target.setdefault(part, {})
            if not isinstance(target, dict):
                raise ConfigError(f"override {item!r}: {part!r} is not a section")
        target[parts[-1]] = value.strip()
    return _build(TrainConfig, values, "")


def config_from_dict(values: dict[str, Any]) -> TrainConfig:
    """Rebuild a config saved with :meth:`TrainConfig.to_dict` (checkpoints, ``config.json``)."""
    return _build(TrainConfig, values, "")
