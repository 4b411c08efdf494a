"""Checks that a file's weights fit the model its config describes, made before the model is built.

A config is only text: ``channels: 60000`` in a 2 MB file would make the model (SDT's or a baseline's) allocate
gigabytes. So every loader first builds the model on PyTorch's ``meta`` device (shapes only, no memory), compares
each tensor's name, shape and kind with what the file holds, and only then reads the weights and builds the real
model. The weights must also be finite: a NaN anywhere makes every output NaN.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import torch

from ..errors import CheckpointError, SdtError
from ..models.config import ModelConfig
from ..models.registry import model_from_config

TensorShapes = Mapping[str, tuple[tuple[int, ...], bool]]  # name -> (shape, is a floating-point tensor)


def expected_tensors(config: ModelConfig) -> dict[str, tuple[tuple[int, ...], bool]]:
    """Every tensor of the model ``config`` describes, as (shape, is float), without allocating it."""
    try:
        with torch.device("meta"):
            model = model_from_config(config)  # SDT or a baseline family
    except (SdtError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"the config describes no buildable model: {exc}") from exc
    return {k: (tuple(v.shape), v.is_floating_point()) for k, v in model.state_dict().items()}


def check_fit(config: ModelConfig, found: TensorShapes, source: str | Path) -> None:
    """Raise :class:`CheckpointError` unless ``found`` holds exactly the model's tensors, shapes and kinds."""
    own = expected_tensors(config)
    missing, extra = sorted(set(own) - set(found)), sorted(set(found) - set(own))
    if missing or extra:
        raise CheckpointError(f"{source}: weights do not fit its config; missing {_names(missing)}, "
                              f"unexpected {_names(extra)}")
    for key, (shape, is_float) in found.items():
        want, want_float = own[key]
        if tuple(shape) != want:
            raise CheckpointError(f"{source}: {key} is {tuple(shape)}, config expects {want}")
        if is_float != want_float:
            kind = "floating-point" if want_float else "integer"
            raise CheckpointError(f"{source}: {key} is stored with the wrong kind of number; it must be {kind}")


def check_finite(state: Mapping[str, torch.Tensor], source: str | Path) -> None:
    """Raise :class:`CheckpointError` naming the first tensor that holds NaN or infinity."""
    for key, value in state.items():
        if value.is_floating_point():
            bad = int((~torch.isfinite(value)).sum())
            if bad:
                raise CheckpointError(f"{source}: {key} holds {bad} non-finite values (NaN or infinity) of "
                                      f"{value.numel()}: the weights are damaged")


def _names(keys: list[str]) -> str:
    shown = [k if len(k) <= 80 else k[:77] + "..." for k in keys[:6]]
    return f"{shown}{' and more' if len(keys) > 6 else ''}"
