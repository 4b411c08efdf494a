"""The model families a file can hold, and how each is built: SDT and the paper's three baselines.

Every family's model has SDT's interface (``config``, ``mel``, ``generator``, ``speaker``, the template
properties), so training, ``sdt evaluate``, ``sdt generate``, the add-on and the batch treat them alike;
``generator_kwargs`` adds the noise of a stochastic family (MoGlow) to a generator call.
"""

from __future__ import annotations

from typing import Any

import torch

from ..errors import ConfigError
from .audio_body_dynamics import AudioToBodyDynamics
from .config import ModelConfig
from .moglow import MoGlow, Sampling
from .sdt import SDTModel
from .speech2gesture import Speech2Gesture

# family -> (its model class, a one-line description); the typed configs: baseline_configs.FAMILY_CONFIGS
FAMILIES: dict[str, tuple[type[SDTModel], str]] = {
    "sdt": (SDTModel, "Speech Drives Templates (Qian et al. 2021): 1-D UNet on mel + a 32-d template"),
    "s2g": (Speech2Gesture, "Speech2Gesture (Ginosar et al. 2019): conv mel regressor + LSGAN motion discriminator"),
    "abd": (AudioToBodyDynamics,
            "Audio to Body Dynamics (Shlizerman et al. 2018): body, hands and face LSTMs on MFCCs"),
    "moglow": (MoGlow, "MoGlow (Alexanderson et al. 2020): autoregressive Glow flow with LSTM couplings on mel"),
}
STOCHASTIC = frozenset({"moglow"})  # families whose takes are drawn from noise


def _entry(family: str) -> tuple[type[SDTModel], str]:
    if family not in FAMILIES:
        raise ConfigError(f"unknown model family {family!r}; known: {', '.join(FAMILIES)}")
    return FAMILIES[family]


def describe(family: str) -> str:
    return _entry(family)[1]


def model_from_config(config: ModelConfig) -> SDTModel:
    """A freshly initialised model of ``config.family``."""
    return _entry(config.family)[0](config)


def is_stochastic(model: SDTModel) -> bool:
    """Whether the model's takes are drawn from noise (then a seed and a temperature choose them)."""
    return model.config.family in STOCHASTIC


def generator_kwargs(model: SDTModel, *, generator: torch.Generator | None = None,
                     temperature: float | None = None) -> dict[str, Any]:
    """Keyword arguments of ``model.generator`` calls: the sampling noise for a stochastic family, else none."""
    if not is_stochastic(model):
        return {}
    return {"sampling": Sampling(generator=generator, temperature=temperature)}
