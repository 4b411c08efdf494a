"""WAV files read with numpy alone: PCM (8, 16, 24, 32 bit) and IEEE float (32, 64 bit), plain or extensible.

The fallback reader of the numpy engine where neither Blender's ``aud`` nor soundfile is at hand. Integer PCM is
scaled by its full scale (``int16 / 32768``), as libsndfile does, so a WAV reads the same through either.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import AudioError

_PCM, _FLOAT, _EXTENSIBLE = 1, 3, 0xFFFE


@dataclass(frozen=True)
class WavLayout:
    """Where a WAV file's samples are and how they are stored."""

    sample_rate: int
    channels: int
    bits: int
    is_float: bool
    data_offset: int
    frames: int


def _chunks(f, size: int):
    """(id, offset of the chunk's data, declared size) of each RIFF chunk after the 12-byte header."""
    offset = 12
    while offset + 8 <= size:
        f.seek(offset)
        chunk_id, chunk_size = struct.unpack("<4sI", f.read(8))
        yield chunk_id, offset + 8, chunk_size
        offset += 8 + chunk_size + (chunk_size & 1)


def _format(raw: bytes, path: Path) -> tuple[int, int, int, bool]:
    if len(raw) < 16:
        raise AudioError(f"{path}: its WAV format chunk is {len(raw)} bytes; at least 16 are needed")
    tag, channels, rate, _, _, bits = struct.unpack("<HHIIHH", raw[:16])
    if tag == _EXTENSIBLE and len(raw) >= 26:
        tag = struct.unpack("<H", raw[24:26])[0]  # the first two bytes of the sub-format GUID
    if (tag, bits) not in {(_PCM, 8), (_PCM, 16), (_PCM, 24), (_PCM, 32), (_FLOAT, 32), (_FLOAT, 64)}:
        raise AudioError(f"{path}: WAV encoding {tag} with {bits} bits is not supported (PCM 8/16/24/32 bit or "
                         "float 32/64 bit)")
    return channels, rate, bits, tag == _FLOAT


def read_layout(path: str | Path) -> WavLayout:
    """Parse the RIFF header of ``path``; a data chunk that claims more than the file holds is cut to the file."""
    path = Path(path)
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(12)
        if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
            raise AudioError(f"{path}: not a RIFF/WAVE file")
        fmt, data = None, None
        for chunk_id, offset, chunk_size in _chunks(f, size):
            if chunk_id == b"fmt ":
                f.seek(offset)
                fmt = _format(f.read(min(chunk_size, 64)), path)
            elif chunk_id == b"data":
                data = (offset, min(chunk_size, size - offset))
                break
    if fmt is None or data is None:
        raise AudioError(f"{path}: the WAV file has no {'format' if fmt is None else 'data'} chunk")
    channels, rate, bits, is_float = fmt
    if channels <= 0 or rate <= 0:
        raise AudioError(f"{path}: the WAV header says {channels} channels at {rate} Hz")
    frames = data[1] // (channels * bits // 8)
    return WavLayout(rate, channels, bits, is_float, data[0], frames)


def read_samples(path: str | Path, layout: WavLayout) -> np.ndarray:
    """All samples ``(frames, channels)`` as float32 in [-1, 1]."""
    width = layout.bits // 8
    count = layout.frames * layout.channels
    with Path(path).open("rb") as f:
        f.seek(layout.data_offset)
        raw = np.frombuffer(f.read(count * width), np.uint8)
    if layout.is_float:
        samples = raw.view("<f4" if width == 4 else "<f8").astype(np.float32)
    elif width == 1:
        samples = (raw.astype(np.float32) - 128.0) / 128.0
    elif width == 3:
        b = raw.reshape(-1, 3).astype(np.int32)
        value = (b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)) << 8 >> 8  # sign-extend 24 bits
        samples = value.astype(np.float32) / float(1 << 23)
    else:
        samples = raw.view("<i2" if width == 2 else "<i4").astype(np.float32) / float(1 << (layout.bits - 1))
    return samples.reshape(layout.frames, layout.channels)
