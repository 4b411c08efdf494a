"""A trained per-person renderer as one ``.safetensors`` file: the generator's weights, its widths, its canvas.

As the model files (``formats/checkpoint.py``): raw tensors plus plain-string metadata (``format``,
``format_version``, ``config`` JSON), so loading never runs code from the file. Only the generator is kept (the
discriminator is needed for training only); ``half`` stores float16 (cast back to float32 on load).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from safetensors import SafetensorError, safe_open
from safetensors.torch import load_file, save

from ..errors import CheckpointError
from ..formats.atomic import atomic_write
from .limb_masks import limb_spreads
from .networks import NetworkConfig, WarpGenerator

FORMAT_NAME = "sdt-warp-renderer"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class RendererInfo:
    """What a renderer file says about itself."""

    network: NetworkConfig
    size: tuple[int, int]  # the canvas (H, W) it was trained at
    coarse_spread: tuple[float, ...]  # the coarse warp's mask widths per limb (pose_inputs.COARSE_SPREAD)
    training: dict[str, Any] = field(default_factory=dict)  # steps, seconds, source video, figures

    def to_dict(self) -> dict[str, Any]:
        return {"network": self.network.to_dict(), "size": list(self.size), "coarse_spread": list(self.coarse_spread),
                "training": self.training}


def save_renderer(generator: WarpGenerator, info: RendererInfo, path: str | Path, *, half: bool = True) -> Path:
    """Write the generator atomically (float16 by default: the file is half the size, the images the same)."""
    state = {}
    for key, value in generator.state_dict().items():
        value = value.detach().cpu().contiguous()
        state[key] = value.half() if half and value.is_floating_point() else value
    metadata = {"format": FORMAT_NAME, "format_version": str(FORMAT_VERSION), "config": json.dumps(info.to_dict())}
    return atomic_write(Path(path), lambda f: f.write(save(state, metadata=metadata)))


def _read_info(path: Path) -> RendererInfo:
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
    except (SafetensorError, OSError) as exc:
        raise CheckpointError(f"{path}: not a safetensors file ({exc})") from exc
    if meta.get("format") != FORMAT_NAME:
        raise CheckpointError(f"{path}: not a warp renderer (format {meta.get('format')!r}; sdt train-renderer "
                              "writes these)")
    if meta.get("format_version") != str(FORMAT_VERSION):
        raise CheckpointError(f"{path}: renderer format version {meta.get('format_version')} is not {FORMAT_VERSION}")
    try:
        doc = json.loads(meta["config"])
        return RendererInfo(network=NetworkConfig(**doc["network"]), size=(int(doc["size"][0]), int(doc["size"][1])),
                            coarse_spread=limb_spreads(doc["coarse_spread"]), training=dict(doc.get("training", {})))
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{path}: malformed renderer config ({exc})") from exc


def load_renderer(path: str | Path) -> tuple[WarpGenerator, RendererInfo]:
    """The generator (float32, eval mode) and its info."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"renderer file not found: {path}")
    info = _read_info(path)
    generator = WarpGenerator(info.network)
    state = {k: v.float() if v.is_floating_point() else v for k, v in load_file(str(path)).items()}
    try:
        generator.load_state_dict(state)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: the weights do not fit the stored network config ({exc})") from exc
    return generator.eval(), info
