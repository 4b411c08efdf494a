"""Speech files for the numpy engine -> 16 kHz mono float32, without soundfile or soxr where they are missing.

Three readers, tried in this order by ``backend="auto"``:

* ``aud``: Blender's own audaspace module (inside Blender: WAV, FLAC, OGG, MP3 and whatever its ffmpeg reads);
* ``soundfile``: the torch path's own decoder (``sdt_core.audio.decode``, soundfile + soxr), where installed;
* ``wav``: a numpy reader of WAV files (``wav.py``), which works anywhere.

``aud`` and ``wav`` downmix by averaging the channels, as the core does, and resample with ``resample.py``;
audaspace's resamplers are not used (docs/addon.md: its high-quality one is slow in Blender 3.4, its fast ones
alias). Every problem raises :class:`~sdt_core.errors.AudioError` naming the file. A file audaspace cannot open is
refused from its header (``Sound.specs``) before any sample is decoded: audaspace's ``data()`` on such a file ends
the whole process instead of raising.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from ..audio.rate import SAMPLE_RATE as MODEL_SAMPLE_RATE
from ..errors import AudioError
from ..file_hash import file_sha256
from .resample import resample
from .wav import read_layout, read_samples

SAMPLE_RATE = MODEL_SAMPLE_RATE  # the model input rate, defined once in sdt_core.audio.rate
Backend = Literal["auto", "aud", "soundfile", "wav"]
BACKENDS: tuple[str, ...] = ("auto", "aud", "soundfile", "wav")


@dataclass(frozen=True)
class Speech:
    """A decoded speech file: 16 kHz mono samples and what the file said about itself."""

    samples: np.ndarray  # (N,) float32 at 16 kHz
    sample_rate: int  # the file's own rate
    frames: int  # the file's own sample count per channel
    backend: str

    @property
    def duration(self) -> float:
        return self.frames / self.sample_rate


def _importable(*names: str) -> bool:
    try:
        for name in names:
            importlib.import_module(name)
    except (ImportError, OSError):  # OSError: soundfile installed without its libsndfile
        return False
    return True


def available_backends() -> list[str]:
    """The readers this Python can use, in the order ``auto`` tries them."""
    found = [name for name, modules in (("aud", ("aud",)), ("soundfile", ("soundfile", "soxr")))
             if _importable(*modules)]
    return [*found, "wav"]


def _check_file(path: Path) -> None:
    if not path.exists():
        raise AudioError(f"{path}: file not found")
    if not path.is_file():
        raise AudioError(f"{path}: not a regular file (a directory or device cannot be read as audio)")


def _check_length(path: Path, frames: int, rate: float, min_seconds: float, max_seconds: float) -> None:
    if frames <= 0:
        raise AudioError(f"{path}: contains no audio samples")
    duration = frames / rate
    if duration < min_seconds:
        raise AudioError(f"{path}: audio is {duration:.2f} s long; at least {min_seconds:.2f} s is needed")
    if duration > max_seconds:
        raise AudioError(f"{path}: audio is {duration / 60:.2f} minutes long; at most {max_seconds / 60:.2f} "
                         "minutes are accepted")


def _to_model_rate(path: Path, samples: np.ndarray, rate: int) -> np.ndarray:
    """``(n, channels)`` float32 at ``rate`` -> finite 16 kHz mono float32."""
    finite = np.isfinite(samples).all(axis=1)
    if not finite.all():
        raise AudioError(f"{path}: non-finite sample (NaN or infinity) at {int(np.argmin(finite)) / rate:.3f} s")
    mono = samples[:, 0] if samples.shape[1] == 1 else samples.mean(axis=1, dtype=np.float32)
    mono = np.ascontiguousarray(mono, np.float32)
    return mono if rate == SAMPLE_RATE else resample(mono, rate, SAMPLE_RATE)


def _read_aud(path: Path, min_seconds: float, max_seconds: float) -> Speech:
    import aud

    sound = aud.Sound(str(path))
    try:
        rate, channels = sound.specs  # reads the header: an unreadable file raises here, safely
        length = sound.length
    except aud.error as exc:
        raise AudioError(f"{path}: not an audio file Blender can read: {exc}") from exc
    if rate <= 0 or channels <= 0:
        raise AudioError(f"{path}: the file says {channels} channels at {rate} Hz")
    if int(rate) != rate:
        raise AudioError(f"{path}: a sample rate of {rate} Hz is not a whole number")
    _check_length(path, length, rate, min_seconds, max_seconds)
    samples = np.asarray(sound.data(), np.float32)  # (n, channels)
    _check_length(path, samples.shape[0], rate, min_seconds, max_seconds)
    return Speech(_to_model_rate(path, samples, int(rate)), int(rate), samples.shape[0], "aud")


def _read_soundfile(path: Path, min_seconds: float, max_seconds: float) -> Speech:
    from ..audio.decode import load_audio, probe_audio

    info = probe_audio(path, min_seconds=min_seconds, max_seconds=max_seconds)
    samples = load_audio(path, min_seconds=min_seconds, max_seconds=max_seconds)
    return Speech(samples, info.sample_rate, info.frames, "soundfile")


def _read_wav(path: Path, min_seconds: float, max_seconds: float) -> Speech:
    try:
        layout = read_layout(path)
        _check_length(path, layout.frames, layout.sample_rate, min_seconds, max_seconds)
        samples = read_samples(path, layout)
    except OSError as exc:
        raise AudioError(f"{path}: cannot read the file: {exc}") from exc
    return Speech(_to_model_rate(path, samples, layout.sample_rate), layout.sample_rate, layout.frames, "wav")


_READERS = {"aud": _read_aud, "soundfile": _read_soundfile, "wav": _read_wav}


def read_speech(path: str | Path, *, backend: Backend = "auto", min_seconds: float = 0.5,
                max_seconds: float = 4 * 3600) -> Speech:
    """Decode ``path`` to 16 kHz mono float32 with ``backend`` (``auto``: the first of :func:`available_backends`).

    The numpy engine holds the whole decoded file in memory (at 44.1 kHz mono float32, 635 MB per hour, then its
    16 kHz samples), where the torch path streams it.
    """
    path = Path(path)
    _check_file(path)
    if backend == "auto":
        backend = available_backends()[0]  # type: ignore[assignment]
    if backend not in _READERS:
        raise AudioError(f"unknown audio backend {backend!r}; expected one of {', '.join(BACKENDS)}")
    if backend == "wav" and path.suffix.lower() not in (".wav", ".wave"):
        raise AudioError(f"{path}: without Blender's audio module or soundfile only WAV files can be read")
    return _READERS[backend](path, min_seconds, max_seconds)


audio_sha256 = file_sha256  # the same record as the torch path's (``sdt_core.audio.decode.audio_sha256``)
