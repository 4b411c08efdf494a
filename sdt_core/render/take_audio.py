"""The speech of a take, for its preview: found by the name and SHA-256 the take records, read at its own rate.

A take stores only the audio file's name and the hash of its bytes (``sdt generate`` writes the take beside the
audio by default). :func:`find_take_audio` looks for that name beside the take and in the current folder and
accepts only the file whose bytes still hash to the recorded value. The preview keeps the file's own sample rate
(resampled only when AAC cannot carry it) and mixes the channels down to mono.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import soundfile as sf
import soxr

from ..audio.decode import audio_sha256, probe_audio
from ..errors import AudioError, SdtError
from ..formats.take_file import Take
from .video_writer import Soundtrack

log = logging.getLogger(__name__)

AAC_RATES = (8000, 11025, 12000, 16000, 22050, 24000, 32000, 44100, 48000, 64000, 88200, 96000)
FALLBACK_RATE = 48000


class TakeAudioMissing(SdtError):
    """The take's own speech file cannot be found (or has changed) and none was given."""


def find_take_audio(take: Take, take_path: str | Path) -> Path:
    """The file the take was made from: ``take.audio_name`` beside the take or in the current folder, same hash."""
    take_path = Path(take_path)
    if not take.audio_name:
        raise TakeAudioMissing(f"{take_path}: the take records no audio file; pass --audio FILE "
                               "(or --no-audio for a silent video)")
    changed = []
    for folder in dict.fromkeys((take_path.resolve().parent, Path.cwd().resolve())):
        candidate = folder / take.audio_name
        if candidate.is_file():
            if not take.audio_sha256 or audio_sha256(candidate) == take.audio_sha256:
                return candidate
            changed.append(str(candidate))
    if changed:
        raise TakeAudioMissing(f"{take_path}: {', '.join(changed)} is not the audio this take was made from "
                               "(its SHA-256 differs); pass --audio FILE to use it anyway, or --no-audio")
    raise TakeAudioMissing(f"{take_path}: the take's audio {take.audio_name!r} is neither beside the take nor in the "
                           "current folder; pass --audio FILE (or --no-audio for a silent video)")


def read_soundtrack(path: str | Path) -> Soundtrack:
    """Any file ``sdt generate`` reads -> mono float32 at its own rate (or 48 kHz where AAC has no such rate)."""
    info = probe_audio(path)
    try:
        data, rate = sf.read(str(info.path), dtype="float32", always_2d=True)
    except (RuntimeError, OSError) as exc:
        raise AudioError(f"{info.path}: cannot be decoded: {exc}") from exc
    mono = data.mean(axis=1, dtype=np.float32) if data.shape[1] > 1 else data[:, 0]
    if not np.isfinite(mono).all():
        raise AudioError(f"{info.path}: contains non-finite samples (NaN or infinity)")
    if rate not in AAC_RATES:
        mono = soxr.resample(mono, rate, FALLBACK_RATE).astype(np.float32)
        rate = FALLBACK_RATE
    return Soundtrack(np.ascontiguousarray(mono), int(rate))


def take_soundtrack(take: Take, take_path: str | Path, audio: str | Path | None = None) -> tuple[Soundtrack, Path]:
    """The soundtrack of a take's preview: ``audio`` when given, else the take's own file; and where it came from.

    A given file whose hash is not the take's is used with a warning (the user chose it); a length that differs
    from the take's by more than a frame is logged too (the video keeps the take's length).
    """
    path = Path(audio) if audio is not None else find_take_audio(take, take_path)
    track = read_soundtrack(path)
    if audio is not None and take.audio_sha256 and audio_sha256(path) != take.audio_sha256:
        log.warning("%s is not the audio %s was made from (%s, another SHA-256); using it as asked", path, take_path,
                    take.audio_name or "unnamed")
    take_seconds = take.num_frames / take.fps
    if abs(track.seconds - take_seconds) > 1.0 / take.fps:
        log.warning("%s lasts %.2f s, the take %.2f s: the video keeps the take's length", path, track.seconds,
                    take_seconds)
    return track, path
