"""Our model file (``docs/model_format.md``) read without the safetensors or torch packages.

The safetensors layout: an 8-byte little-endian header length N, N bytes of JSON (tensor name -> dtype, shape,
``data_offsets`` into the data that follows; ``__metadata__`` holds our ``format``, ``format_version`` and
``config``), then the raw little-endian tensors. Every size in the header is checked against the file before
anything is allocated, so a truncated or hostile file is an error that names it, never a huge allocation.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CheckpointError, ConfigError
from ..file_hash import file_sha256
from ..models.config import ModelConfig

FORMAT_NAME = "sdt-gestures-model"  # as sdt_core.formats.checkpoint writes it (checked by the tests)
FORMAT_VERSION = 1
MAX_HEADER_BYTES = 100_000_000

# safetensors dtype -> (bytes per element, numpy dtype or None when this reader cannot convert it to float32)
_DTYPES: dict[str, tuple[int, str | None]] = {
    "F64": (8, "<f8"), "F32": (4, "<f4"), "F16": (2, "<f2"), "BF16": (2, None),
    "I64": (8, None), "I32": (4, None), "I16": (2, None), "I8": (1, None),
    "U64": (8, None), "U32": (4, None), "U16": (2, None), "U8": (1, None), "BOOL": (1, None),
}


@dataclass(frozen=True)
class TensorEntry:
    """Where one tensor lies in the file: absolute byte range, dtype name and shape."""

    dtype: str
    shape: tuple[int, ...]
    start: int  # absolute file offset of the first byte
    end: int


@dataclass(frozen=True)
class ModelFile:
    """A checked model file: its config and the location of every tensor (the weights are read on demand)."""

    path: Path
    config: ModelConfig
    tensors: dict[str, TensorEntry]
    size_bytes: int

    def read(self, name: str) -> np.ndarray:
        """Tensor ``name`` as a float32 array (float16 and bfloat16 are widened, as the torch loader does)."""
        entry = self.tensors.get(name)
        if entry is None:
            raise CheckpointError(f"{self.path}: the weights lack {name}")
        with self.path.open("rb") as f:
            f.seek(entry.start)
            data = f.read(entry.end - entry.start)
        if len(data) != entry.end - entry.start:
            raise CheckpointError(f"{self.path}: the file ended inside tensor {name}")
        if entry.dtype == "BF16":  # the upper half of a float32
            values = (np.frombuffer(data, "<u2").astype(np.uint32) << 16).view(np.float32)
        else:
            numpy_dtype = _DTYPES[entry.dtype][1]
            if numpy_dtype is None:
                raise CheckpointError(f"{self.path}: tensor {name} is {entry.dtype}; a float tensor is needed")
            values = np.frombuffer(data, numpy_dtype).astype(np.float32)
        bad = int((~np.isfinite(values)).sum())
        if bad:  # as the torch loader: a NaN anywhere makes every output NaN
            raise CheckpointError(f"{self.path}: {name} holds {bad} non-finite values (NaN or infinity) of "
                                  f"{values.size}: the weights are damaged")
        return values.reshape(entry.shape)


def _header(path: Path, size: int) -> tuple[dict, int]:
    """The JSON header and the absolute offset where the tensor data begins."""
    hint = " (a reference .pth? convert it with `sdt import-reference`)"
    with path.open("rb") as f:
        head = f.read(8)
        if head[:4] == b"PK\x03\x04":
            raise CheckpointError(f"{path} is a torch checkpoint, not an sdt-gestures model file{hint}")
        if len(head) < 8:
            raise CheckpointError(f"{path} is not an sdt-gestures model file: {size} bytes is too short")
        n = int.from_bytes(head, "little")
        if not 0 < n <= min(MAX_HEADER_BYTES, size - 8):
            raise CheckpointError(f"{path} is not an sdt-gestures model file (safetensors): its header length {n} "
                                  f"does not fit the file's {size} bytes")
        raw = f.read(n)
    try:
        header = json.loads(raw.decode("utf-8"))
    except RecursionError:
        raise CheckpointError(f"{path} is not an sdt-gestures model file: its header is nested too deeply") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise CheckpointError(f"{path} is not an sdt-gestures model file (safetensors): bad header: {exc}") from exc
    if not isinstance(header, dict):
        raise CheckpointError(f"{path}: the safetensors header is not a JSON object")
    return header, 8 + n


def _entry(path: Path, name: str, spec: object, data_start: int, data_len: int) -> TensorEntry:
    """One header entry, checked: a known dtype, a non-negative shape, offsets that fit its size and the file."""
    if not isinstance(spec, dict) or not {"dtype", "shape", "data_offsets"} <= set(spec):
        raise CheckpointError(f"{path}: header entry {name!r} lacks dtype, shape or data_offsets")
    dtype, shape, offsets = spec["dtype"], spec["shape"], spec["data_offsets"]
    if dtype not in _DTYPES:
        raise CheckpointError(f"{path}: tensor {name} has unknown dtype {dtype!r}")
    if not (isinstance(shape, list) and all(isinstance(d, int) and d >= 0 for d in shape)):
        raise CheckpointError(f"{path}: tensor {name} has a bad shape {shape!r}")
    if not (isinstance(offsets, list) and len(offsets) == 2 and all(isinstance(o, int) for o in offsets)):
        raise CheckpointError(f"{path}: tensor {name} has bad data_offsets {offsets!r}")
    begin, end = offsets
    expected = math.prod(shape) * _DTYPES[dtype][0]
    if not 0 <= begin <= end <= data_len or end - begin != expected:
        raise CheckpointError(f"{path}: tensor {name} ({dtype} {shape}, {expected} bytes) has data_offsets "
                              f"{offsets}, which do not fit the {data_len} bytes of tensor data")
    return TensorEntry(dtype, tuple(shape), data_start + begin, data_start + end)


def _check_layout(path: Path, tensors: dict[str, TensorEntry], data_start: int, size: int) -> None:
    """The tensors tile the data section exactly: no overlap, no gap, nothing after the last one."""
    position = data_start
    for name, entry in sorted(tensors.items(), key=lambda item: (item[1].start, item[1].end)):
        if entry.start != position:
            raise CheckpointError(f"{path}: tensor {name} starts at byte {entry.start - data_start} of the data, "
                                  f"expected {position - data_start} (overlapping or missing bytes)")
        position = entry.end
    if position != size:
        raise CheckpointError(f"{path}: the tensors end at byte {position}, but the file has {size} bytes "
                              "(truncated or padded)")


def _config(path: Path, meta: object) -> ModelConfig:
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        hint = " (a reference .pth? convert it with `sdt import-reference`)" if path.suffix == ".pth" else ""
        raise CheckpointError(f"{path} is not an sdt-gestures model file{hint}")
    try:
        version = int(meta.get("format_version", "0"))
    except ValueError as exc:
        raise CheckpointError(f"{path}: bad format_version {meta.get('format_version')!r}") from exc
    if version != FORMAT_VERSION:
        raise CheckpointError(f"{path} has format version {version}; this build reads version {FORMAT_VERSION}")
    try:
        return ModelConfig.from_dict(json.loads(meta["config"]))
    except RecursionError:
        raise CheckpointError(f"{path}: its stored config is nested too deeply") from None
    except (KeyError, TypeError, ValueError, ConfigError) as exc:
        raise CheckpointError(f"{path}: its stored config is unusable: {exc}") from exc


def open_model_file(path: str | Path) -> ModelFile:
    """Parse and check the header of ``path``: format name and version, config, and every tensor's bytes."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"model file not found: {path}")
    try:
        size = path.stat().st_size
        header, data_start = _header(path, size)
    except OSError as exc:
        raise CheckpointError(f"cannot read model file {path}: {exc}") from exc
    config = _config(path, header.pop("__metadata__", None))
    data_len = size - data_start
    tensors = {name: _entry(path, name, spec, data_start, data_len) for name, spec in header.items()}
    _check_layout(path, tensors, data_start, size)
    return ModelFile(path, config, tensors, size)


def model_id(path: str | Path) -> str:
    """``<name>-<first 12 hex of the file's sha256>``, as ``sdt_core.formats.checkpoint.model_id`` gives."""
    model = open_model_file(path)
    return f"{model.config.name}-{file_sha256(model.path)[:12]}"
