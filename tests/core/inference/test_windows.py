"""Inference for audio of any length: exact on one window, seamless across windows, bounded memory."""

import tracemalloc

import numpy as np
import pytest
import soundfile as sf

from sdt_core.audio.decode import load_audio
from sdt_core.inference.windows import (
    MIN_WINDOW_FRAMES,
    WindowConfig,
    _window_infer,
    frame_to_sample,
    frames_in,
    generate_normalised,
    window_length,
)
from tests.conftest import REFERENCE, SPEECH


def _speech(seconds: float) -> np.ndarray:
    """Real LibriSpeech speech, utterances concatenated to ``seconds``."""
    files = sorted((SPEECH / "librispeech" / "librispeech_test-other").rglob("*.flac"))
    parts, total = [], 0
    for f in files:
        parts.append(load_audio(f))
        total += parts[-1].size
        if total >= seconds * 16000:
            break
    return np.concatenate(parts)[: int(seconds * 16000)]


def _blocks(wave: np.ndarray, size: int = 40000):
    for i in range(0, wave.size, size):
        yield wave[i : i + size]


def _run(model, wave, windows=None, table_row=0):
    template = model.template_table().numpy()[table_row]
    return generate_normalised(model, _blocks(wave), template, expected_samples=wave.size, windows=windows)


def test_frame_counting_matches_the_reference():
    """Frames are floor(samples·15/16000): 12 s is 180 frames, the odd 68267-sample clip is 64."""
    assert frames_in(192000) == 180
    assert frames_in(68267) == 64 and frames_in(68266) == 63
    assert frame_to_sample(64) == 68266


def test_window_plan_uses_few_short_windows():
    """Long audio gets the fewest windows that fit, shortened to waste little; short audio gets one."""
    cfg = WindowConfig()
    assert window_length(300, cfg) == 300
    assert window_length(900, cfg) == 320  # 3 windows, 960 frames processed for 900
    for total in (361, 500, 900, 5000, 27000):
        length = window_length(total, cfg)
        assert MIN_WINDOW_FRAMES <= length <= cfg.window
    with pytest.raises(ValueError, match="overlap"):
        WindowConfig(window=100, overlap=60)


def test_one_window_reproduces_the_reference_demo(reference_model):
    """The 12 s demo audio, streamed in blocks, gives the reference's 180 frames of output."""
    wave, _ = sf.read(REFERENCE / "demo_audio.wav", dtype="float32")
    out = _run(reference_model, wave)
    expected = np.load(REFERENCE / "expected_gen_demo_full_row0.npy")[0]
    assert out.shape == (180, 2, 121)
    assert np.abs(out - expected).max() / np.abs(expected).max() < 1e-4


def test_block_size_does_not_change_the_result(reference_model):
    """Any block size of the audio stream gives the identical take."""
    wave = _speech(40)
    windows = WindowConfig(window=240, overlap=30)
    template = reference_model.template_table().numpy()[0]
    a = generate_normalised(reference_model, _blocks(wave, 7919), template, expected_samples=wave.size,
                            windows=windows)
    b = generate_normalised(reference_model, [wave], template, expected_samples=wave.size, windows=windows)
    np.testing.assert_array_equal(a, b)


def test_window_seams_are_invisible(reference_model):
    """At every window boundary the frame-to-frame change stays within ordinary motion; a hard cut would not."""
    wave = _speech(45)
    windows = WindowConfig(window=128, overlap=24)
    out = _run(reference_model, wave, windows)  # (F, 2, K)
    total = out.shape[0]
    length = window_length(frames_in(wave.size), windows)
    starts = list(range(0, total - length, length - windows.overlap))
    starts.append(total - length)
    motion = np.abs(np.diff(out, axis=0)).mean(axis=(1, 2))  # motion[t]: change from frame t to t + 1
    edges = set()
    for s in starts[1:]:  # a crossfade runs from the new window's start to the end of the previous window
        prev_end = max(p for p in starts if p < s) + length
        edges.update({s - 1, s, prev_end - 1, prev_end})
    edges = sorted(e for e in edges if 0 <= e < motion.size)
    ordinary = np.delete(motion, edges)
    assert motion[edges].max() <= ordinary.max()
    assert motion[edges].mean() <= 1.5 * ordinary.mean()

    # The same windows butted together without blending show a jump: the test can see seams.
    row = reference_model.template_table()[0].numpy()
    infer = _window_infer(reference_model, None)
    s0, s1 = starts[0], starts[1]
    first = infer(wave[frame_to_sample(s0) : frame_to_sample(s0 + length)], length, row)
    second = infer(wave[frame_to_sample(s1) : frame_to_sample(s1 + length)], length, row)
    cut = s1 + windows.overlap // 2
    hard = np.concatenate([first[: cut - s0], second[cut - s1 :]])
    jump = np.abs(hard[cut - s0] - hard[cut - s0 - 1]).mean()
    assert jump > motion[edges].max()


@pytest.mark.parametrize("seconds", [0.5, 1.0, 3.0])
def test_short_audio(reference_model, seconds):
    """Audio from half a second up gives floor(seconds·15) frames of finite output."""
    wave = _speech(seconds)
    out = _run(reference_model, wave)
    assert out.shape == (int(seconds * 15), 2, 121)
    assert np.isfinite(out).all()


@pytest.mark.slow
def test_memory_does_not_grow_with_audio_length(reference_model):
    """Four times more audio raises peak traced memory by little more than the bigger output itself."""
    wave = _speech(100)
    long_wave = np.tile(wave, 5)[: 400 * 16000]

    def peak(w: np.ndarray) -> int:
        tracemalloc.start()
        out = _run(reference_model, w, WindowConfig())
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert out.shape[0] == frames_in(w.size)
        return top

    short_peak, long_peak = peak(wave[: 100 * 16000]), peak(long_wave)
    output_growth = (frames_in(long_wave.size) - frames_in(100 * 16000)) * 242 * 4  # 4.4 MB
    audio_growth = (long_wave.size - 100 * 16000) * 4  # 19.2 MB: holding the audio whole would exceed the bound
    bound = 2.2 * output_growth + 2_000_000  # the output, and its copy while the pieces are joined
    assert long_peak - short_peak < bound < audio_growth
