"""Audio for the numpy engine without soundfile: the WAV reader, the resampler against soxr, and clear errors."""

import numpy as np
import pytest
import soundfile as sf
import soxr

from sdt_core.audio.decode import load_audio
from sdt_core.data import DEFAULT_MODEL
from sdt_core.errors import AudioError
from sdt_core.numpy_engine import generate_normalised, load_model, read_speech
from sdt_core.numpy_engine.resample import output_length, resample
from sdt_core.numpy_engine.wav import read_layout, read_samples
from tests.conftest import SPEECH

ARCTIC = SPEECH / "arctic" / "arctic_a0007.wav"  # 16-bit PCM, 16 kHz
OGG_44K = SPEECH / "rhubarb" / "en_male_watchingtv.ogg"
OGG_22K = SPEECH / "rhubarb" / "shorted-threelittlekittens_01_rountreesmith.ogg"


@pytest.mark.parametrize(("fmt", "subtype", "channels"), [
    ("WAV", "PCM_U8", 1), ("WAV", "PCM_16", 2), ("WAV", "PCM_24", 1), ("WAV", "PCM_32", 1),
    ("WAV", "FLOAT", 1), ("WAV", "DOUBLE", 2), ("WAVEX", "PCM_16", 1), ("WAVEX", "FLOAT", 3),
])
def test_wav_reader_reads_what_soundfile_reads(tmp_path, fmt, subtype, channels):
    """Real speech written in each WAV encoding reads back as soundfile reads it."""
    speech, rate = sf.read(ARCTIC, dtype="float32")
    data = np.stack([speech * (0.9 - 0.2 * c) for c in range(channels)], axis=1)
    path = tmp_path / "speech.wav"
    sf.write(path, data, rate, subtype=subtype, format=fmt)
    layout = read_layout(path)
    assert (layout.sample_rate, layout.channels, layout.frames) == (rate, channels, len(speech))
    np.testing.assert_array_equal(read_samples(path, layout), sf.read(path, dtype="float32", always_2d=True)[0])


def test_wav_speech_is_the_core_decoders_speech():
    """A 16 kHz WAV: the engine's samples are the core decoder's, bit for bit (no resampling)."""
    np.testing.assert_array_equal(read_speech(ARCTIC, backend="wav").samples, load_audio(ARCTIC))


def test_resampler_counts_samples_as_soxr():
    for rate in (8000, 11025, 22050, 24000, 32000, 44100, 48000, 96000):
        for n in (12345, 99999, 100001, 166117):
            stream = soxr.ResampleStream(rate, 16000, 1, dtype="float32", quality="HQ")
            expected = len(stream.resample_chunk(np.zeros(n, np.float32), last=True))
            assert output_length(n, rate, 16000) == expected, (rate, n)


@pytest.mark.parametrize("path", [OGG_44K, OGG_22K])
def test_resampler_agrees_with_soxr_where_the_mel_looks(path):
    """Real 44.1 and 22.05 kHz speech: below 7 kHz the two resamplers agree to 80 dB, up to 7.5 kHz to 65 dB."""
    raw, rate = sf.read(path, dtype="float32")
    ours = resample(raw, rate, 16000)
    theirs = soxr.ResampleStream(rate, 16000, 1, dtype="float32", quality="HQ").resample_chunk(raw, last=True)
    assert ours.shape == theirs.shape
    a, b = np.fft.rfft(ours), np.fft.rfft(theirs)
    freqs = np.fft.rfftfreq(ours.size, 1 / 16000)
    for limit, db in ((7000, 80), (7500, 65)):
        band = freqs < limit
        agreement = 10 * np.log10(np.sum(np.abs(b[band]) ** 2) / np.sum(np.abs(a[band] - b[band]) ** 2))
        assert agreement > db, (limit, agreement)


@pytest.mark.skipif(not DEFAULT_MODEL.is_file(), reason="no default model is shipped yet")
def test_resampling_moves_the_keypoints_by_hundredths_of_a_pixel(tmp_path):
    """44.1 kHz speech as a WAV: numpy WAV reader + resampler against soundfile + soxr, on the default model."""
    raw, rate = sf.read(OGG_44K, dtype="float32")
    path = tmp_path / "speech44k.wav"
    sf.write(path, raw, rate, subtype="FLOAT")
    model = load_model(DEFAULT_MODEL)
    template = model.template_table()[0]
    ours = read_speech(path, backend="wav")
    theirs = read_speech(path, backend="soundfile")
    assert (ours.sample_rate, ours.frames, ours.samples.size) == (theirs.sample_rate, theirs.frames,
                                                                 theirs.samples.size)
    a = model.to_pixels(generate_normalised(model, ours.samples, template))
    b = model.to_pixels(generate_normalised(model, theirs.samples, template))
    assert np.abs(a - b).max() < 0.05  # pixels, at a shoulder width of 316 px


def test_unreadable_input_is_a_clear_error(tmp_path):
    (tmp_path / "notes.wav").write_text("not audio at all")
    (tmp_path / "short.wav").write_bytes(b"RIFF")
    sf.write(tmp_path / "tiny.wav", np.zeros(800, np.float32), 16000)
    sf.write(tmp_path / "nan.wav", np.r_[np.zeros(16000), np.nan, np.zeros(16000)].astype(np.float32), 16000,
             subtype="FLOAT")
    cases = [("missing.wav", "file not found"), ("notes.wav", "not a RIFF/WAVE file"),
             ("short.wav", "not a RIFF/WAVE file"), ("tiny.wav", "0.05 s long; at least 0.50 s"),
             ("nan.wav", "non-finite sample .* at 1.000 s"), ("", "not a regular file")]
    for name, message in cases:
        with pytest.raises(AudioError, match=message) as err:
            read_speech(tmp_path / name, backend="wav")
        assert str(err.value).startswith(str(tmp_path / name))
    with pytest.raises(AudioError, match="only WAV files"):
        read_speech(OGG_44K, backend="wav")
    with pytest.raises(AudioError, match="unknown audio backend 'ffmpeg'"):
        read_speech(ARCTIC, backend="ffmpeg")
