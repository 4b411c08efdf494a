"""Typed configuration of the model: one frozen dataclass per component, composed into :class:`ModelConfig`.

A checkpoint stores ``ModelConfig.to_dict()``; :meth:`ModelConfig.from_dict` rebuilds it and rejects unknown keys,
so that a typo or a file from another tool fails loudly instead of being ignored. Every section checks its own
fields when it is built (``__post_init__``): the type of each field, its allowed values, and a range for each size.
The ranges only keep a config sane; the sizes a model file may ask for are bounded by its tensors
(``formats.checkpoint``), which are checked before any model is built.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Literal

from ..audio.rate import SAMPLE_RATE
from ..errors import ConfigError, SdtError
from ..keypoints import NUM_POINTS
from .baseline_configs import FAMILY_CONFIGS

MIN_SAMPLE_RATE, MAX_SAMPLE_RATE = 4000, 96000  # Hz: a model's input rate (the decoder resamples speech to it)
MAX_WIDTH = 4096  # channels of a generator or VAE (the paper's 256)
MAX_TEMPLATE_DIM = 1024  # template / code size (the paper's 32)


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

    def __post_init__(self) -> None:
        _check_types(self, "audio")
        _check_range("audio.sample_rate", self.sample_rate, MIN_SAMPLE_RATE, MAX_SAMPLE_RATE)  # speech is resampled
        _check_range("audio.fps", self.fps, 1, 120)
        _check_range("audio.n_fft", self.n_fft, 16, 8192)
        _check_range("audio.win_length", self.win_length, 1, self.n_fft)
        _check_range("audio.hop_length", self.hop_length, 1, self.n_fft)
        _check_range("audio.n_mels", self.n_mels, 1, 512)
        _check_range("audio.f_min", self.f_min, 0.0, self.sample_rate / 2)
        _check_range("audio.f_max", self.f_max, self.f_min, self.sample_rate / 2)
        if self.f_max == self.f_min:
            raise ConfigError(f"config field 'audio.f_max' must be above f_min ({self.f_min}), got {self.f_max}")


@dataclass(frozen=True)
class GeneratorConfig:
    """Audio encoder + 1-D UNet + head (the reference's ``SequenceGeneratorCNN``)."""

    template_dim: int = 32  # C; 0 means no template input (plain regression)
    channels: int = 256
    num_points: int = NUM_POINTS  # the 121-point layout of keypoints.py
    norm: Literal["in", "bn"] = "in"
    leaky_slope: float = 0.2

    def __post_init__(self) -> None:
        _check_types(self, "generator")
        _check_range("generator.template_dim", self.template_dim, 0, MAX_TEMPLATE_DIM)
        _check_range("generator.channels", self.channels, 4, MAX_WIDTH)
        _check_points("generator.num_points", self.num_points)
        _check_range("generator.leaky_slope", self.leaky_slope, 0.0, 1.0)


@dataclass(frozen=True)
class VAEConfig:
    """Pose-sequence VAE ("Pose2Pose"): encoder for FTD and template-VAE, decoder for reconstruction."""

    code_dim: int = 32
    channels: int = 256
    num_points: int = NUM_POINTS  # the 121-point layout of keypoints.py
    clip_frames: int = 64  # the decoder always produces this many frames
    norm: Literal["bn", "in"] = "bn"
    leaky_slope: float = 0.2

    def __post_init__(self) -> None:
        _check_types(self, "vae")
        _check_range("vae.code_dim", self.code_dim, 1, MAX_TEMPLATE_DIM)
        _check_range("vae.channels", self.channels, 4, MAX_WIDTH)
        _check_points("vae.num_points", self.num_points)
        _check_range("vae.clip_frames", self.clip_frames, 1, 100_000)
        _check_range("vae.leaky_slope", self.leaky_slope, 0.0, 1.0)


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
    draw_rows: list[int] | None = None  # the rows a seeded template draw picks from (`sdt draw-rows`); None: all

    def __post_init__(self) -> None:
        _check_types(self, "model")
        if self.family == "sdt" and self.generator is None and self.vae is None:  # a baseline has its own network
            raise ConfigError("a model config needs a generator, a pose VAE or both; it has neither")
        _check_range("num_templates", self.num_templates, 0, 100_000_000)
        _check_range("template_frames", self.template_frames, 0, 100_000)
        if self.vae_decoder and self.vae is None:
            raise ConfigError("vae_decoder is true but the config has no vae section")
        if self.speaker is not None:
            _check_speaker(self.speaker)
        if self.draw_rows is not None:
            _check_draw_rows(self.draw_rows, self.num_templates)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModelConfig:
        if not isinstance(d, dict):
            raise ConfigError(f"a model config must be a mapping, got {type(d).__name__}")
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
        raise ConfigError(f"unknown config key(s) in {where!r}: {_short(unknown)}; known keys: {sorted(known)}")
    try:
        return cls(**values)
    except TypeError as exc:
        raise ConfigError(f"bad config section {where!r}: {exc}") from exc


def _short(value: Any) -> str:
    """``repr(value)`` cut to 60 characters, so a hostile 50 MB string is never echoed back."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


_HINTS: dict[type, dict[str, Any]] = {}  # class -> its resolved annotations, looked up once


def _hints(cls: type) -> dict[str, Any]:
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def _fits(value: Any, hint: Any) -> bool:
    """Whether ``value`` is of the annotated type ``hint`` (bool is not an int; an int is a float)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:  # checked by its own type (family_config: baseline_configs)
        return True
    if origin is Literal:
        return any(value == a and type(value) is type(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return any(_fits(value, a) for a in args)
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if origin is dict:
        return isinstance(value, dict)
    return isinstance(value, origin or hint)


def _expected(hint: Any) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_expected(a) for a in args)
    names = {bool: "true or false", int: "an integer", float: "a number", str: "a string", type(None): "null"}
    if hint in names:
        return names[hint]
    return "a mapping" if origin is dict or dataclasses.is_dataclass(hint) else getattr(hint, "__name__", str(hint))


def _check_types(obj: Any, where: str) -> None:
    """Raise :class:`ConfigError` for the first field of ``obj`` whose value is not of its annotated type.

    Numbers given as integers for float fields are stored as floats; non-finite floats are refused.
    """
    for name, hint in _hints(type(obj)).items():
        value = getattr(obj, name)
        label = name if where == "model" else f"{where}.{name}"
        if not _fits(value, hint):
            raise ConfigError(f"config field {label!r} must be {_expected(hint)}, got {_short(value)} "
                              f"({type(value).__name__})")
        if hint is float:
            if not math.isfinite(value):
                raise ConfigError(f"config field {label!r} must be finite, got {value}")
            object.__setattr__(obj, name, float(value))


def _check_range(label: str, value: float, lo: float, hi: float) -> None:
    if not lo <= value <= hi:
        raise ConfigError(f"config field {label!r} must be between {lo} and {hi}, got {value}")


def _check_points(label: str, value: int) -> None:
    """A point count between 1 and the layout's 121 (small models in tests use fewer; a take needs all 121)."""
    _check_range(label, value, 1, NUM_POINTS)


def _check_draw_rows(rows: list[int], num_templates: int) -> None:
    """The draw rows must be at least two distinct row numbers of the template table."""
    if not all(isinstance(r, int) and not isinstance(r, bool) for r in rows):
        raise ConfigError("config field 'draw_rows' must be a list of row numbers (integers)")
    if len(rows) < 2 or len(set(rows)) != len(rows):
        raise ConfigError(f"config field 'draw_rows' must name at least 2 distinct rows, got {len(rows)} "
                          f"({len(set(rows))} distinct)")
    if min(rows) < 0 or max(rows) >= num_templates:
        raise ConfigError(f"config field 'draw_rows' names rows {min(rows)}..{max(rows)}; the template table has "
                          f"{num_templates} rows (0..{num_templates - 1})")


def _check_speaker(speaker: dict[str, Any]) -> None:
    """The speaker statistics must rebuild (242 finite means, positive spreads, a positive scale)."""
    from ..keypoints import SpeakerStats

    try:
        SpeakerStats.from_dict(speaker)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"config field 'speaker' is not usable speaker statistics: {_short(exc)}") from exc
    except SdtError as exc:
        raise ConfigError(f"config field 'speaker' is not usable speaker statistics: {exc}") from exc
