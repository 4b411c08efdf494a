"""Speech audio for the model: any file soundfile reads (WAV, FLAC, OGG, MP3, ...) -> 16 kHz mono float32.

``probe_audio`` checks a file before any decoding; ``stream_audio`` decodes it block by block (downmix by averaging
the channels, streaming soxr resampling to :data:`SAMPLE_RATE`), so memory does not grow with the file's length;
``stream_probed`` does the same for a file already probed (so that it is probed once); ``load_audio`` joins the
blocks. ``decode_array`` applies the same steps to samples already in memory. Every problem
with the input raises :class:`~sdt_core.errors.AudioError` naming the file (or "audio array") and what is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf
import soxr

from ..errors import AudioError
from ..file_hash import file_sha256
from .rate import SAMPLE_RATE

__all__ = ["SAMPLE_RATE", "AudioInfo", "audio_sha256", "decode_array", "load_audio", "probe_audio", "stream_audio",
           "stream_probed"]

_FORMATS = "wav, flac, ogg, mp3"


@dataclass(frozen=True)
class AudioInfo:
    """What ``soundfile.info`` says about a file that passed :func:`probe_audio`."""

    path: Path
    sample_rate: int
    channels: int
    frames: int
    duration: float  # seconds
    format: str  # soundfile's format string: 'WAV', 'FLAC', 'OGG', 'MP3', ...


def _reason(exc: Exception) -> str:
    """libsndfile's own words for a failure, without the path it repeats."""
    return str(getattr(exc, "error_string", None) or exc)


def _span(seconds: float, limit: float) -> str:
    """``seconds`` in the unit that suits ``limit``: seconds under two minutes, minutes under two hours, else hours."""
    if limit < 120:
        return f"{seconds:.2f} s"
    if limit < 7200:
        return f"{seconds / 60:.2f} minutes"
    return f"{seconds / 3600:.2f} hours"


def probe_audio(path: str | Path, *, min_seconds: float = 0.5, max_seconds: float = 4 * 3600) -> AudioInfo:
    """Check that ``path`` is a readable, non-empty audio file of ``min_seconds`` to ``max_seconds``; describe it."""
    path = Path(path)
    if not path.exists():
        raise AudioError(f"{path}: file not found")
    if not path.is_file():
        raise AudioError(f"{path}: not a regular file (a directory or device cannot be read as audio)")
    try:
        info = sf.info(str(path))
    except (RuntimeError, OSError) as exc:
        raise AudioError(f"{path}: not a readable audio file ({_FORMATS}): {_reason(exc)}") from exc
    if info.frames <= 0:
        raise AudioError(f"{path}: contains no audio samples")
    if info.channels <= 0:
        raise AudioError(f"{path}: has {info.channels} audio channels; at least 1 is needed")
    if info.samplerate <= 0:
        raise AudioError(f"{path}: has a sample rate of {info.samplerate} Hz; a positive rate is needed")
    duration = info.frames / info.samplerate
    if duration < min_seconds:
        raise AudioError(f"{path}: audio is {duration:.2f} s long; at least {min_seconds:.2f} s is needed")
    if duration > max_seconds:
        raise AudioError(f"{path}: audio is {_span(duration, max_seconds)} long; "
                         f"at most {_span(max_seconds, max_seconds)} is accepted")
    return AudioInfo(path=path, sample_rate=info.samplerate, channels=info.channels, frames=info.frames,
                     duration=duration, format=info.format)


class _Decoder:
    """Turns consecutive ``(n, channels)`` float32 blocks at ``sample_rate`` into mono float32 pieces at ``target``
    (the model's rate, 16 kHz)."""

    def __init__(self, name: str, sample_rate: int, target: int = SAMPLE_RATE) -> None:
        self.name = name
        self.sample_rate = sample_rate
        self.frames_in = 0  # input frames seen so far, for the time of a bad sample
        self._resampler = (None if sample_rate == target else
                           soxr.ResampleStream(sample_rate, target, 1, dtype="float32", quality="HQ"))

    def push(self, block: np.ndarray, *, last: bool) -> np.ndarray:
        """Check, downmix and resample one block; ``last=True`` flushes the resampler's tail."""
        finite = np.isfinite(block).all(axis=1)
        if not finite.all():
            seconds = (self.frames_in + int(np.argmin(finite))) / self.sample_rate
            raise AudioError(f"{self.name}: non-finite sample (NaN or infinity) at {seconds:.3f} s")
        self.frames_in += len(block)
        mono = block[:, 0] if block.shape[1] == 1 else block.mean(axis=1, dtype=np.float32)
        mono = np.ascontiguousarray(mono, dtype=np.float32)
        if self._resampler is None:
            return mono
        return self._resampler.resample_chunk(mono, last=last)


def stream_audio(path: str | Path, *, block_seconds: float = 30.0, min_seconds: float = 0.5,
                 max_seconds: float = 4 * 3600) -> Iterator[np.ndarray]:
    """Probe ``path`` now, then yield it as 1-D 16 kHz mono float32 pieces, decoding one block at a time."""
    if not block_seconds > 0:
        raise ValueError(f"block_seconds must be positive, got {block_seconds}")
    return stream_probed(probe_audio(path, min_seconds=min_seconds, max_seconds=max_seconds),
                         block_seconds=block_seconds)


def stream_probed(info: AudioInfo, *, block_seconds: float = 30.0,
                  sample_rate: int = SAMPLE_RATE) -> Iterator[np.ndarray]:
    """The file ``info`` describes (what :func:`probe_audio` returned) as 1-D mono float32 pieces at
    ``sample_rate`` (a model's ``config.audio.sample_rate``; 16 kHz by default), decoded one block at a time."""
    if not block_seconds > 0:
        raise ValueError(f"block_seconds must be positive, got {block_seconds}")
    return _stream(info, max(1, math.ceil(block_seconds * info.sample_rate)), sample_rate)


def _stream(info: AudioInfo, block_frames: int, target: int) -> Iterator[np.ndarray]:
    """The generator behind :func:`stream_probed`; the file stays open only while it runs."""
    decoder = _Decoder(str(info.path), info.sample_rate, target)
    try:
        f = sf.SoundFile(str(info.path))
    except (RuntimeError, OSError) as exc:  # soundfile.info had succeeded: the file changed in between
        raise AudioError(f"{info.path}: not a readable audio file ({_FORMATS}): {_reason(exc)}") from exc
    with f:
        while True:
            try:
                block = f.read(block_frames, dtype="float32", always_2d=True)
            except (RuntimeError, OSError) as exc:
                start = decoder.frames_in / info.sample_rate
                end = min(decoder.frames_in + block_frames, info.frames) / info.sample_rate
                raise AudioError(f"{info.path}: audio data is corrupt somewhere between {start:.2f} s and {end:.2f} s"
                                 f": {_reason(exc)}") from exc
            last = len(block) < block_frames  # soundfile returns a short block only at the end of the file
            out = decoder.push(block, last=last)
            if len(out):
                yield out
            if last:
                return


def load_audio(path: str | Path, *, block_seconds: float = 30.0, min_seconds: float = 0.5,
               max_seconds: float = 4 * 3600) -> np.ndarray:
    """The whole of ``path`` as one 1-D 16 kHz mono float32 array (see :func:`stream_audio`)."""
    pieces = list(stream_audio(path, block_seconds=block_seconds, min_seconds=min_seconds, max_seconds=max_seconds))
    return np.concatenate(pieces) if pieces else np.zeros(0, dtype=np.float32)


audio_sha256 = file_sha256  # a take's record of its speech file: the hex SHA-256 of the file's bytes


def decode_array(samples: np.ndarray, sample_rate: int) -> np.ndarray:
    """Samples already in memory, ``(n,)`` or ``(n, channels)`` floats at ``sample_rate`` -> 16 kHz mono float32."""
    samples = np.asarray(samples)
    if samples.ndim not in (1, 2):
        raise AudioError(f"audio array: expected shape (n,) or (n, channels), got {samples.shape}")
    if not np.issubdtype(samples.dtype, np.floating):
        raise AudioError(f"audio array: expected floating-point samples in [-1, 1], got dtype {samples.dtype} "
                         "(divide integer PCM by its full scale first)")
    block = samples[:, None] if samples.ndim == 1 else samples
    if block.shape[0] == 0 or block.shape[1] == 0:
        raise AudioError(f"audio array: contains no audio samples (shape {samples.shape})")
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, int | np.integer) or sample_rate <= 0:
        raise AudioError(f"audio array: sample rate must be a positive integer in Hz, got {sample_rate!r}")
    return _Decoder("audio array", int(sample_rate)).push(block.astype(np.float32, copy=False), last=True)
