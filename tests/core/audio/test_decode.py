"""Tests of sdt_core.audio.decode: real speech fixtures in every supported format, synthetic tones, every failure."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sdt_core.audio.decode import (
    SAMPLE_RATE,
    AudioInfo,
    audio_sha256,
    decode_array,
    load_audio,
    probe_audio,
    stream_audio,
    stream_probed,
)
from sdt_core.errors import AudioError
from tests.conftest import SPEECH

DEMO_WAV = SPEECH / "sdt_demo_audio.wav"
ARCTIC_WAV = SPEECH / "arctic" / "arctic_a0007.wav"
LIBRI_FLAC = SPEECH / "librispeech" / "librispeech_test-other" / "1688" / "1688-142285-0000.flac"
OGG_44K = SPEECH / "rhubarb" / "en_male_electricity.ogg"
OGG_48K = SPEECH / "rhubarb" / "cs_female_o_a.ogg"
DEMO_SHA256 = "8887f749dd6706cad6409f3e1f62656de824bb2b13649c57c9a9e3b085f50724"


def _tone(seconds: float, rate: int, freq: float = 440.0, amplitude: float = 0.5) -> np.ndarray:
    t = np.arange(round(seconds * rate)) / rate
    return (amplitude * np.sin(2 * np.pi * freq * t)).astype(np.float32)


def _peak_hz(x: np.ndarray, rate: int = SAMPLE_RATE) -> float:
    spectrum = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    return float(np.fft.rfftfreq(len(x), 1 / rate)[np.argmax(spectrum)])


def _named(path: Path, problem: str) -> str:
    """A ``match`` pattern: the file's name, then (further on) the problem."""
    return re.escape(path.name) + ".*" + problem


@pytest.mark.parametrize(("path", "rate", "fmt"), [
    (DEMO_WAV, 16000, "WAV"),
    (ARCTIC_WAV, 16000, "WAV"),
    (LIBRI_FLAC, 16000, "FLAC"),
    (OGG_44K, 44100, "OGG"),
    (OGG_48K, 48000, "OGG"),
], ids=["float-wav", "pcm16-wav", "flac", "ogg-44k", "ogg-48k"])
def test_fixture_loads_to_16k_mono_float32(path: Path, rate: int, fmt: str) -> None:
    """Each real speech file comes back as 1-D float32 at 16 kHz with duration × 16000 samples."""
    info = probe_audio(path)
    assert (info.sample_rate, info.channels, info.format) == (rate, 1, fmt)
    assert info.duration == pytest.approx(info.frames / rate)
    x = load_audio(path)
    assert x.dtype == np.float32
    assert x.ndim == 1
    assert abs(len(x) - info.duration * SAMPLE_RATE) <= 2
    assert np.isfinite(x).all()
    assert 0.001 < float(np.abs(x).max()) < 1.1  # resampling may overshoot full scale a little; no clipping


def test_demo_wav_probe_reports_its_header() -> None:
    """The demo WAV is probed as 12 s of 16 kHz mono float WAV, 192000 frames."""
    assert probe_audio(DEMO_WAV) == AudioInfo(path=DEMO_WAV, sample_rate=16000, channels=1, frames=192000,
                                              duration=12.0, format="WAV")
    assert len(load_audio(DEMO_WAV)) == 192000


@pytest.mark.parametrize("path", [DEMO_WAV, ARCTIC_WAV, LIBRI_FLAC], ids=["float-wav", "pcm16-wav", "flac"])
def test_16k_file_is_bit_identical_to_soundfile(path: Path) -> None:
    """A 16 kHz mono file is returned without resampling, bit for bit as soundfile's own float32 read."""
    expected, rate = sf.read(path, dtype="float32")
    assert rate == SAMPLE_RATE
    np.testing.assert_array_equal(load_audio(path), expected)


def test_stereo_44k_tone_keeps_its_frequency(tmp_path: Path) -> None:
    """A stereo 44.1 kHz 440 Hz tone comes back mono at 16 kHz with its FFT peak still at 440 Hz and its level kept."""
    tone = _tone(2.0, 44100)
    path = tmp_path / "tone.wav"
    sf.write(path, np.stack([tone, tone], axis=1), 44100, subtype="FLOAT")
    x = load_audio(path)
    assert x.dtype == np.float32
    assert x.ndim == 1
    assert abs(len(x) - 2 * SAMPLE_RATE) <= 2
    assert _peak_hz(x) == pytest.approx(440.0, abs=2.0)
    assert float(np.sqrt(np.mean(x[1000:-1000] ** 2))) == pytest.approx(0.5 / np.sqrt(2), rel=0.01)


def test_channels_are_averaged(tmp_path: Path) -> None:
    """Two 16 kHz channels are downmixed to their exact sample-wise mean."""
    rng = np.random.default_rng(0)
    stereo = rng.uniform(-0.5, 0.5, size=(16000, 2)).astype(np.float32)
    path = tmp_path / "stereo.wav"
    sf.write(path, stereo, 16000, subtype="FLOAT")
    np.testing.assert_array_equal(load_audio(path), stereo.mean(axis=1, dtype=np.float32))


@pytest.mark.skipif("MP3" not in sf.available_formats(), reason="this libsndfile build cannot write MP3")
def test_mp3_round_trip(tmp_path: Path) -> None:
    """A stereo 44.1 kHz MP3 written by soundfile loads as 16 kHz mono with its 440 Hz tone intact."""
    tone = _tone(2.0, 44100)
    path = tmp_path / "tone.mp3"
    sf.write(path, np.stack([tone, tone], axis=1), 44100, format="MP3")
    info = probe_audio(path)
    assert (info.format, info.sample_rate, info.channels) == ("MP3", 44100, 2)
    x = load_audio(path)
    assert x.dtype == np.float32
    assert x.ndim == 1
    assert abs(len(x) - info.duration * SAMPLE_RATE) <= 2
    assert abs(len(x) - 2 * SAMPLE_RATE) <= 0.05 * SAMPLE_RATE
    assert _peak_hz(x) == pytest.approx(440.0, abs=2.0)


def test_streaming_resampled_equals_whole_load() -> None:
    """Streaming the 44.1 kHz ogg in 0.37 s blocks gives the same 16 kHz signal as one big block."""
    pieces = list(stream_audio(OGG_44K, block_seconds=0.37))
    assert len(pieces) > 1
    assert all(p.dtype == np.float32 and p.ndim == 1 for p in pieces)
    streamed = np.concatenate(pieces)
    whole = load_audio(OGG_44K, block_seconds=60.0)
    assert len(streamed) == len(whole)
    np.testing.assert_allclose(streamed, whole, rtol=0, atol=1e-5)


def test_streaming_16k_is_exact_and_bounded() -> None:
    """Streaming a 16 kHz file in 0.37 s blocks yields pieces of at most one block that join to the exact signal."""
    pieces = list(stream_audio(DEMO_WAV, block_seconds=0.37))
    assert max(len(p) for p in pieces) == 5920  # 0.37 s × 16000: one block at a time, never the whole file
    np.testing.assert_array_equal(np.concatenate(pieces), load_audio(DEMO_WAV))


def test_a_probed_file_streams_at_the_rate_asked_for() -> None:
    """stream_probed decodes what probe_audio described (no second probe): 16 kHz as stream_audio gives it, or
    another model's rate (8 kHz: half the samples, the tone of the speech kept)."""
    info = probe_audio(ARCTIC_WAV)
    at_16k = np.concatenate(list(stream_probed(info)))
    np.testing.assert_array_equal(at_16k, load_audio(ARCTIC_WAV))
    at_8k = np.concatenate(list(stream_probed(info, sample_rate=8000, block_seconds=0.37)))
    assert len(at_8k) == round(info.frames * 8000 / info.sample_rate)
    assert _peak_hz(at_8k, 8000) == pytest.approx(_peak_hz(at_16k), abs=4.0)


def test_block_multiple_length_flushes_the_tail(tmp_path: Path) -> None:
    """A 44.1 kHz stereo file exactly two blocks long still yields its full resampled length."""
    tone = _tone(2.0, 44100)
    path = tmp_path / "two_blocks.wav"
    sf.write(path, np.stack([tone, -tone], axis=1), 44100, subtype="FLOAT")
    x = load_audio(path, block_seconds=1.0)
    assert len(x) == 2 * SAMPLE_RATE
    assert float(np.abs(x).max()) < 1e-6  # opposite channels cancel


def test_silence_is_accepted(tmp_path: Path) -> None:
    """A file of pure digital silence loads as zeros rather than failing."""
    path = tmp_path / "silence.wav"
    sf.write(path, np.zeros(44100, dtype=np.int16), 44100, subtype="PCM_16")
    x = load_audio(path)
    assert abs(len(x) - SAMPLE_RATE) <= 2
    assert float(np.abs(x).max()) == 0.0


def test_stream_probes_before_iteration(tmp_path: Path) -> None:
    """stream_audio raises for a missing file when called, before any block is requested."""
    with pytest.raises(AudioError, match="file not found"):
        stream_audio(tmp_path / "missing.wav")


def test_missing_file(tmp_path: Path) -> None:
    """A path that does not exist is reported as not found."""
    path = tmp_path / "nowhere.wav"
    with pytest.raises(AudioError, match=_named(path, "file not found")):
        load_audio(path)


def test_directory_is_not_a_file(tmp_path: Path) -> None:
    """A directory given as the audio path is reported as not a regular file."""
    path = tmp_path / "folder.wav"
    path.mkdir()
    with pytest.raises(AudioError, match=_named(path, "not a regular file")):
        probe_audio(path)


def test_text_renamed_wav(tmp_path: Path) -> None:
    """A text file named .wav is reported as not a readable audio file, with soundfile's reason."""
    path = tmp_path / "notes.wav"
    path.write_text("these are meeting notes, not audio\n" * 20)
    with pytest.raises(AudioError, match=_named(path, r"not a readable audio file \(wav, flac, ogg, mp3\): \w+")):
        load_audio(path)


def test_empty_file(tmp_path: Path) -> None:
    """A 0-byte file is reported as not a readable audio file."""
    path = tmp_path / "empty.wav"
    path.write_bytes(b"")
    with pytest.raises(AudioError, match=_named(path, "not a readable audio file")):
        probe_audio(path)


def test_wav_with_zero_frames(tmp_path: Path) -> None:
    """A valid WAV header with no samples is reported as containing no audio."""
    path = tmp_path / "hollow.wav"
    sf.write(path, np.zeros(0, dtype=np.float32), 16000)
    with pytest.raises(AudioError, match=_named(path, "contains no audio samples")):
        load_audio(path)


def test_too_short(tmp_path: Path) -> None:
    """A 0.2 s file is rejected with its length and the 0.5 s minimum."""
    path = tmp_path / "speech.wav"
    sf.write(path, _tone(0.2, 16000), 16000)
    with pytest.raises(AudioError, match=_named(path, r"audio is 0\.20 s long; at least 0\.50 s is needed")):
        load_audio(path)


def test_too_long() -> None:
    """The 4 s arctic file is rejected when at most 1 s is allowed, with both lengths in the message."""
    with pytest.raises(AudioError, match=_named(ARCTIC_WAV, r"audio is 4\.00 s long; at most 1\.00 s is accepted")):
        load_audio(ARCTIC_WAV, max_seconds=1.0)


@pytest.mark.parametrize("rate", [16000, 44100])
@pytest.mark.parametrize("block_seconds", [30.0, 0.37])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf], ids=["nan", "inf", "-inf"])
def test_non_finite_sample_reports_its_time(tmp_path: Path, rate: int, block_seconds: float, bad: float) -> None:
    """A float WAV with a NaN or infinite sample at 1.5 s is rejected, naming the file and 1.500 s."""
    x = _tone(3.0, rate)
    x[int(1.5 * rate)] = bad
    path = tmp_path / "broken.wav"
    sf.write(path, x, rate, subtype="FLOAT")
    with pytest.raises(AudioError, match=_named(path, r"non-finite sample \(NaN or infinity\) at 1\.500 s")):
        load_audio(path, block_seconds=block_seconds)


def test_non_finite_in_second_channel(tmp_path: Path) -> None:
    """A NaN in only the right channel of a stereo file is still caught, at its time."""
    stereo = np.zeros((32000, 2), dtype=np.float32)
    stereo[8000, 1] = np.nan
    path = tmp_path / "right.wav"
    sf.write(path, stereo, 16000, subtype="FLOAT")
    with pytest.raises(AudioError, match=_named(path, r"at 0\.500 s")):
        load_audio(path)


def test_truncated_flac_is_corrupt(tmp_path: Path) -> None:
    """A FLAC cut in half opens but fails mid-way, reported as corrupt audio data in that file."""
    path = tmp_path / "cut.flac"
    data = LIBRI_FLAC.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    probe_audio(path)  # the header is intact
    with pytest.raises(AudioError, match=_named(path, r"corrupt somewhere between 0\.00 s and 15\.00 s: \w+")):
        load_audio(path)
    with pytest.raises(AudioError, match=_named(path, r"corrupt somewhere between \d+\.\d\d s and \d+\.\d\d s")):
        load_audio(path, block_seconds=1.0)


def test_bad_block_seconds() -> None:
    """A non-positive block length is a programming error, raised as ValueError."""
    with pytest.raises(ValueError, match="block_seconds must be positive"):
        stream_audio(DEMO_WAV, block_seconds=0.0)


def test_sha256_of_demo_wav() -> None:
    """The demo WAV hashes to its published SHA-256."""
    assert audio_sha256(DEMO_WAV) == DEMO_SHA256


def test_sha256_reads_in_chunks(tmp_path: Path) -> None:
    """A file larger than the 1 MiB read size hashes to the SHA-256 of all its bytes."""
    data = np.random.default_rng(1).bytes(3 * (1 << 20) + 123)
    path = tmp_path / "blob.bin"
    path.write_bytes(data)
    assert audio_sha256(path) == hashlib.sha256(data).hexdigest()


def test_decode_array_16k_passes_through() -> None:
    """A 1-D 16 kHz float64 array comes back as the same values in float32."""
    x = np.linspace(-0.5, 0.5, 16000)
    out = decode_array(x, 16000)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out, x.astype(np.float32))


def test_decode_array_matches_load_audio() -> None:
    """Decoding the 44.1 kHz ogg's own samples gives what load_audio gives for the file."""
    samples, rate = sf.read(OGG_44K, dtype="float32", always_2d=True)
    np.testing.assert_allclose(decode_array(samples, rate), load_audio(OGG_44K), rtol=0, atol=1e-5)


def test_decode_array_stereo_48k() -> None:
    """An (n, 2) 48 kHz tone becomes 16 kHz mono of a third the length with its 440 Hz peak."""
    tone = _tone(1.5, 48000)
    out = decode_array(np.stack([tone, tone], axis=1), 48000)
    assert out.dtype == np.float32
    assert out.ndim == 1
    assert abs(len(out) - 24000) <= 2
    assert _peak_hz(out) == pytest.approx(440.0, abs=2.0)


@pytest.mark.parametrize(("samples", "rate", "problem"), [
    (np.array([0.0, np.nan, 0.0]), 2, r"non-finite sample \(NaN or infinity\) at 0\.500 s"),
    (np.arange(10, dtype=np.int16), 16000, "floating-point samples.*int16"),
    (np.zeros((4, 2, 2)), 16000, r"shape \(n,\) or \(n, channels\)"),
    (np.zeros(0), 16000, "contains no audio samples"),
    (np.zeros((10, 0)), 16000, "contains no audio samples"),
    (np.zeros(10), 0, "sample rate must be a positive integer"),
    (np.zeros(10), 16000.0, "sample rate must be a positive integer"),
], ids=["nan", "int16", "3d", "empty", "no-channels", "zero-rate", "float-rate"])
def test_decode_array_errors(samples: np.ndarray, rate: int, problem: str) -> None:
    """Bad arrays are rejected with an AudioError that names the audio array and the problem."""
    with pytest.raises(AudioError, match="audio array: .*" + problem):
        decode_array(samples, rate)
