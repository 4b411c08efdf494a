"""A model file loaded for the numpy engine: the generator, its template table, the speaker statistics."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CheckpointError, TemplateError
from ..keypoints import SpeakerStats, coords_to_points
from ..models.config import ModelConfig
from .generator import NumpyGenerator
from .mel import MelSpectrogram
from .model_file import ModelFile, open_model_file


@dataclass
class NumpyModel:
    """What generation needs from a model file, as numpy arrays (no torch anywhere)."""

    path: Path
    config: ModelConfig
    mel: MelSpectrogram
    generator: NumpyGenerator
    table: np.ndarray | None  # (N, C) or frame-wise (N, C, F) template table; None without one
    speaker: SpeakerStats | None

    @property
    def template_dim(self) -> int:
        return self.config.generator.template_dim if self.config.generator else 0

    def template_table(self) -> np.ndarray:
        if self.table is None:
            raise TemplateError("this model has no template table")
        return self.table

    def to_pixels(self, normalised: np.ndarray) -> np.ndarray:
        """Model output ``(..., 2, 121)`` -> neck-relative pixels ``(..., 121, 2)`` (float64), y down.

        Uses the speaker statistics saved with the model; without them the normalised values are returned as is.
        """
        points = coords_to_points(np.asarray(normalised)).astype(np.float64)
        return self.speaker.denormalise(points) if self.speaker is not None else points


def _table(model: ModelFile, config: ModelConfig) -> np.ndarray | None:
    dim = config.generator.template_dim if config.generator else 0
    if not dim or not config.num_templates:
        return None
    shape = (config.num_templates, dim, config.template_frames) if config.template_frames else \
        (config.num_templates, dim)
    entry = model.tensors.get("templates.table")
    if entry is None or entry.shape != shape:
        found = "missing" if entry is None else f"{entry.shape}"
        raise CheckpointError(f"{model.path}: templates.table is {found}, config expects {shape}")
    return model.read("templates.table")


def load_model(path: str | Path) -> NumpyModel:
    """Read a model file for generation; a pose VAE without a generator is refused (it cannot make keypoints)."""
    model = open_model_file(path)
    config = model.config
    if config.family != "sdt":  # a baseline of the paper's Table 2 (Speech2Gesture, ABD, MoGlow): torch only
        raise CheckpointError(f"model {config.name!r} ({model.path}) is a {config.family!r} model; the numpy engine "
                              "runs SDT models only: generate with the core's torch (sdt generate, the worker)")
    if config.generator is None:
        raise CheckpointError(f"model {config.name!r} ({model.path}) is a pose VAE without a generator: it cannot "
                              "make keypoints from audio")
    try:
        speaker = SpeakerStats.from_dict(config.speaker) if config.speaker else None
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{model.path}: its speaker statistics are unusable: {exc}") from exc
    return NumpyModel(model.path, config, MelSpectrogram(config.audio), NumpyGenerator(model, config.generator),
                      _table(model, config), speaker)
