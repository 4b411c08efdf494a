"""Our checkpoint format: one ``.safetensors`` file holding the weights, the model config as JSON and a version.

Loading never executes code from the file: safetensors stores raw tensors, and the header's metadata is plain
strings (``format``, ``format_version``, ``config``). The model is rebuilt from the stored config.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from safetensors import SafetensorError
from safetensors.torch import load_file, save

from ..errors import CheckpointError, ConfigError
from ..file_hash import file_sha256
from ..models.config import ModelConfig
from ..models.registry import model_from_config
from ..models.sdt import SDTModel
from .atomic import atomic_write

FORMAT_NAME = "sdt-gestures-model"
FORMAT_VERSION = 1
SUFFIX = ".safetensors"


def save_model(model: SDTModel, path: str | Path, *, half: bool = False) -> Path:
    """Write ``model`` atomically (temp file + rename): weights, config JSON and format version.

    ``half`` stores float tensors as float16 (they are cast back to float32 on load).
    """
    path = Path(path)
    state = {}
    for key, value in model.state_dict().items():
        value = value.detach().cpu().contiguous()
        if half and value.is_floating_point():
            value = value.half()
        state[key] = value
    metadata = {"format": FORMAT_NAME, "format_version": str(FORMAT_VERSION),
                "config": json.dumps(model.config.to_dict())}
    return atomic_write(path, lambda f: f.write(save(state, metadata=metadata)))


@dataclass(frozen=True)
class CheckpointHeader:
    """What a checkpoint says about itself, read without loading the weights."""

    path: Path
    format_version: int
    config: ModelConfig
    tensors: dict[str, tuple[str, tuple[int, ...]]]  # name -> (dtype, shape)
    size_bytes: int


def read_header(path: str | Path) -> CheckpointHeader:
    """Parse the safetensors header of ``path`` and check the format name and version."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"model file not found: {path}")
    hint = " (a reference .pth? convert it with `sdt import-reference`)"
    try:
        with path.open("rb") as f:
            head = f.read(8)
            if head[:4] == b"PK\x03\x04":  # a zip: torch.save's format
                raise CheckpointError(f"{path} is a torch checkpoint, not an sdt-gestures model file{hint}")
            n = int.from_bytes(head, "little")
            if not 0 < n < 100_000_000:
                raise ValueError(f"header length {n} is implausible")
            header = json.loads(f.read(n))
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{path} is not an sdt-gestures model file (safetensors): {exc}") from exc
    meta = header.pop("__metadata__", None) or {}
    if meta.get("format") != FORMAT_NAME:
        raise CheckpointError(f"{path} is not an sdt-gestures model file{hint if path.suffix == '.pth' else ''}")
    version = int(meta.get("format_version", "0"))
    if version != FORMAT_VERSION:
        raise CheckpointError(f"{path} has format version {version}; this build reads version {FORMAT_VERSION}")
    try:
        config = ModelConfig.from_dict(json.loads(meta["config"]))
    except (KeyError, json.JSONDecodeError, ConfigError) as exc:
        raise CheckpointError(f"{path}: its stored config is unusable: {exc}") from exc
    tensors = {k: (v["dtype"], tuple(v["shape"])) for k, v in header.items()}
    return CheckpointHeader(path, version, config, tensors, path.stat().st_size)


def load_model(path: str | Path) -> SDTModel:
    """Rebuild the model from its stored config and load the weights strictly; returns it in eval mode."""
    header = read_header(path)
    try:
        state = load_file(str(header.path))
    except (SafetensorError, OSError) as exc:
        raise CheckpointError(f"{header.path}: cannot read the weights: {exc}") from exc
    model = model_from_config(header.config)  # SDTModel, or a baseline family's model
    own = model.state_dict()
    missing, extra = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    if missing or extra:
        raise CheckpointError(f"{header.path}: weights do not fit its config; missing {missing[:6]}, "
                              f"unexpected {extra[:6]}")
    for key, value in state.items():
        if value.shape != own[key].shape:
            raise CheckpointError(f"{header.path}: {key} is {tuple(value.shape)}, config expects "
                                  f"{tuple(own[key].shape)}")
    model.load_state_dict({k: v.to(own[k].dtype) for k, v in state.items()}, strict=True)
    return model.eval()


def model_id(path: str | Path) -> str:
    """A stable identifier of a model file: ``<name>-<first 12 hex of the file's sha256>``."""
    header = read_header(path)
    return f"{header.config.name}-{file_sha256(header.path)[:12]}"


def load_any(path: str | Path, *, vae: str | Path | None = None) -> SDTModel:
    """Load our format, or a reference ``.pth`` (plus an optional Pose2Pose ``vae``) through the compat layer."""
    path = Path(path)
    if path.suffix == ".pth":
        from .reference_import import load_reference

        return load_reference(path, vae)
    if vae is not None:
        raise CheckpointError("a separate VAE checkpoint only applies to reference .pth files")
    return load_model(path)


__all__ = ["FORMAT_VERSION", "CheckpointHeader", "load_any", "load_model", "model_id", "read_header",
           "save_model"]

