"""Our checkpoint format: one ``.safetensors`` file holding the weights, the model config as JSON and a version.

Loading never executes code from the file: safetensors stores raw tensors, and the header's metadata is plain
strings (``format``, ``format_version``, ``config``). The model is rebuilt from the stored config, after the whole
header has been checked against the file (``read_header``), so that a file that lies never allocates more than
its own tensors.
"""

from __future__ import annotations

import json
import math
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
from .weights_fit import check_finite, check_fit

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


def save_with_config(source: str | Path, config: ModelConfig, path: str | Path) -> Path:
    """Write ``source``'s weights unchanged (same tensors, same dtypes) with ``config`` as a new model file at
    ``path``, atomically. ``config`` must describe the same tensors (it is checked as any stored config is)."""
    header = read_header(source)
    try:
        state = load_file(str(header.path))
    except (SafetensorError, OSError) as exc:
        raise CheckpointError(f"{header.path}: cannot read the weights: {exc}") from exc
    check_fit(config, {k: (tuple(v.shape), v.is_floating_point()) for k, v in state.items()}, Path(path))
    metadata = {"format": FORMAT_NAME, "format_version": str(FORMAT_VERSION),
                "config": json.dumps(config.to_dict())}
    return atomic_write(Path(path), lambda f: f.write(save(state, metadata=metadata)))


@dataclass(frozen=True)
class CheckpointHeader:
    """What a checkpoint says about itself, read without loading the weights."""

    path: Path
    format_version: int
    config: ModelConfig
    tensors: dict[str, tuple[str, tuple[int, ...]]]  # name -> (dtype, shape)
    size_bytes: int


MAX_HEADER_BYTES = 100_000_000  # a model's header is a few kB; its speaker statistics make the largest part
_DTYPE_BYTES = {"BOOL": 1, "U8": 1, "I8": 1, "F8_E5M2": 1, "F8_E4M3": 1, "I16": 2, "U16": 2, "F16": 2, "BF16": 2,
                "I32": 4, "U32": 4, "F32": 4, "I64": 8, "U64": 8, "F64": 8}
FLOAT_DTYPES = frozenset({"F8_E5M2", "F8_E4M3", "F16", "BF16", "F32", "F64"})
_HINT = " (a reference .pth? convert it with `sdt import-reference`)"


def read_header(path: str | Path) -> CheckpointHeader:
    """Parse and check the safetensors header of ``path`` without reading the weights.

    Checks the format name and version, the stored config (types, values, ranges), every tensor entry (a
    known dtype, a shape, byte offsets that match it and lie inside the file) and that the tensors are exactly
    those of the model the config describes. Any problem is one :class:`CheckpointError` naming the file.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"model file not found: {path}")
    size = path.stat().st_size
    header, data_bytes = _read_json_header(path, size)
    meta = header.pop("__metadata__", None)
    if meta is None:
        meta = {}
    if not isinstance(meta, dict) or not all(isinstance(v, str) for v in meta.values()):
        raise CheckpointError(f"{path} is not an sdt-gestures model file: its __metadata__ must map names to "
                              "strings")
    if meta.get("format") != FORMAT_NAME:
        raise CheckpointError(f"{path} is not an sdt-gestures model file{_HINT if path.suffix == '.pth' else ''}")
    version = _format_version(meta, path)
    config = _stored_config(meta, path)
    tensors = _tensor_table(header, data_bytes, path)
    check_fit(config, {k: (shape, dtype in FLOAT_DTYPES) for k, (dtype, shape) in tensors.items()}, path)
    return CheckpointHeader(path, version, config, tensors, size)


def _read_json_header(path: Path, size: int) -> tuple[dict, int]:
    """The header's JSON object and the number of bytes of tensor data after it."""
    try:
        with path.open("rb") as f:
            head = f.read(8)
            if head[:4] == b"PK\x03\x04":  # a zip: torch.save's format
                raise CheckpointError(f"{path} is a torch checkpoint, not an sdt-gestures model file{_HINT}")
            if len(head) < 8:
                raise ValueError(f"the file is {size} bytes long, shorter than a safetensors header")
            n = int.from_bytes(head, "little")
            if not 0 < n <= min(MAX_HEADER_BYTES, size - 8):
                raise ValueError(f"header length {n} is implausible for a file of {size} bytes")
            header = json.loads(f.read(n))
    except RecursionError as exc:
        raise CheckpointError(f"{path} is not an sdt-gestures model file: its header is nested too deeply") from exc
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{path} is not an sdt-gestures model file (safetensors): {exc}") from exc
    if not isinstance(header, dict):
        raise CheckpointError(f"{path} is not an sdt-gestures model file: its header is a JSON "
                              f"{type(header).__name__}, not an object")
    return header, size - 8 - n


def _format_version(meta: dict[str, str], path: Path) -> int:
    text = meta.get("format_version", "0")
    try:
        version = int(text)
    except ValueError:
        raise CheckpointError(f"{path}: its format_version {text[:40]!r} is not a number") from None
    if version != FORMAT_VERSION:
        raise CheckpointError(f"{path} has format version {version}; this build reads version {FORMAT_VERSION}")
    return version


def _stored_config(meta: dict[str, str], path: Path) -> ModelConfig:
    try:
        return ModelConfig.from_dict(json.loads(meta["config"]))
    except KeyError:
        raise CheckpointError(f"{path}: its header holds no model config") from None
    except RecursionError:
        raise CheckpointError(f"{path}: its stored config is nested too deeply") from None
    except (json.JSONDecodeError, ConfigError) as exc:
        raise CheckpointError(f"{path}: its stored config is unusable: {exc}") from exc


def _tensor_table(header: dict, data_bytes: int, path: Path) -> dict[str, tuple[str, tuple[int, ...]]]:
    """name -> (dtype, shape) of every tensor entry, each checked against the data that follows the header."""
    tensors = {}
    for name, entry in header.items():
        label = name if len(name) <= 80 else name[:77] + "..."
        dtype = entry.get("dtype") if isinstance(entry, dict) else None
        shape = entry.get("shape") if isinstance(entry, dict) else None
        offsets = entry.get("data_offsets") if isinstance(entry, dict) else None
        if dtype not in _DTYPE_BYTES:
            raise CheckpointError(f"{path}: tensor {label!r} has no known dtype (got {str(dtype)[:20]!r})")
        if not (isinstance(shape, list) and len(shape) <= 8 and all(_is_count(d) for d in shape)):
            raise CheckpointError(f"{path}: tensor {label!r} has no valid shape (a list of sizes >= 0)")
        if not (isinstance(offsets, list) and len(offsets) == 2 and all(_is_count(o) for o in offsets)):
            raise CheckpointError(f"{path}: tensor {label!r} has no valid data_offsets [begin, end]")
        begin, end = offsets
        nbytes = _DTYPE_BYTES[dtype] * math.prod(shape)
        if end - begin != nbytes:
            raise CheckpointError(f"{path}: tensor {label!r} of shape {tuple(shape)} needs {nbytes} bytes, its "
                                  f"offsets give {end - begin}")
        if end > data_bytes:
            raise CheckpointError(f"{path} is truncated: tensor {label!r} ends at byte {end} of the data, which "
                                  f"holds {data_bytes} bytes")
        tensors[name] = (dtype, tuple(shape))
    return tensors


def _is_count(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def load_model(path: str | Path) -> SDTModel:
    """Rebuild the model from its stored config and load the weights strictly; returns it in eval mode.

    The header is checked first (:func:`read_header`: sizes against the tensors in the file), so a lying config
    never allocates; the weights must be finite.
    """
    header = read_header(path)
    try:
        state = load_file(str(header.path))
    except (SafetensorError, OSError) as exc:
        raise CheckpointError(f"{header.path}: cannot read the weights: {exc}") from exc
    check_finite(state, header.path)
    model = model_from_config(header.config)  # SDTModel, or a baseline family's model
    own = model.state_dict()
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

