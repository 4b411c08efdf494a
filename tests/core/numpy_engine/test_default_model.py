"""The shipped default model gives the same takes through the numpy engine as through torch, on real speech.

Both paths read the audio with the same decoder here (backend ``soundfile``), so any difference is the model's:
it stays within 1e-4 of the largest keypoint coordinate on whole takes, and within 2e-4 on 50 s of speech through
a window plan (float32 sums in another order: 1.03e-4 with torch on one thread, under 1e-4 on two).
"""

import numpy as np
import pytest

from sdt_core import numpy_engine
from sdt_core.audio.decode import load_audio
from sdt_core.data import DEFAULT_MODEL
from sdt_core.formats.checkpoint import load_model, model_id
from sdt_core.inference.generate_file import generate_take
from sdt_core.inference.template_choice import TemplateChoice
from sdt_core.inference.window_plan import WindowConfig, window_length
from sdt_core.inference.windows import generate_normalised
from sdt_core.numpy_engine.products import Products
from tests.conftest import SPEECH

pytestmark = pytest.mark.skipif(not DEFAULT_MODEL.is_file(), reason="no default model is shipped yet")


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - b).max() / np.abs(b).max())


@pytest.fixture(scope="module")
def models():
    return load_model(DEFAULT_MODEL), numpy_engine.load_model(DEFAULT_MODEL)


@pytest.mark.parametrize("name", ["arctic/arctic_a0007.wav",
                                  "librispeech/librispeech_test-other/1688/1688-142285-0000.flac",
                                  "rhubarb/shorted-threelittlekittens_01_rountreesmith.ogg"])
def test_same_take_as_torch(models, name):
    """generate_take: the same template, seed, frames, metadata, and keypoints within 1e-4 (22 kHz OGG: 2 windows)."""
    torch_model, engine = models
    choice = TemplateChoice("random")
    ours = numpy_engine.generate_take(engine, SPEECH / name, template=choice, seed=11,
                                      model_id=numpy_engine.model_id(DEFAULT_MODEL), audio_backend="soundfile")
    theirs = generate_take(torch_model, SPEECH / name, template=choice, seed=11, model_id=model_id(DEFAULT_MODEL))
    assert ours.keypoints.shape == theirs.keypoints.shape
    assert _rel(ours.keypoints, theirs.keypoints) < 1e-4
    np.testing.assert_array_equal(ours.template, theirs.template)
    assert ours.template_info == theirs.template_info
    for field in ("fps", "model_id", "audio_sha256", "audio_name", "duration", "layout", "units"):
        assert getattr(ours, field) == getattr(theirs, field), field


def test_same_drifting_take_as_torch(models):
    """A drifting take (each row's stretch generated on its own and faded into the next): the same rows, change
    times and keypoints within 1e-4 through both engines, on 50 s of speech."""
    torch_model, engine = models
    name = "librispeech/librispeech_test-other/1688/1688-142285-0000.flac"
    choice = TemplateChoice.parse("drift:2.5")
    ours = numpy_engine.generate_take(engine, SPEECH / name, template=choice, seed=4, audio_backend="soundfile")
    theirs = generate_take(torch_model, SPEECH / name, template=choice, seed=4)
    assert ours.template_info == theirs.template_info and len(theirs.template_info["rows"]) >= 3
    assert _rel(ours.keypoints, theirs.keypoints) < 1e-4


def test_long_speech_blends_the_same_windows(models):
    """50 s of LibriSpeech (3 windows of the default plan) and a tight plan of 6 windows: the same blend."""
    torch_model, engine = models
    files = sorted((SPEECH / "librispeech" / "librispeech_test-other").rglob("*.flac"))
    wave = np.concatenate([load_audio(f) for f in files[:8]])[: 50 * 16000]
    template = engine.template_table()[5]
    for windows, count in ((WindowConfig(), 3), (WindowConfig(window=150, overlap=20), 6)):
        frames = wave.size * 15 // 16000
        assert -(-(frames - windows.overlap) // (window_length(frames, windows) - windows.overlap)) == count
        ours = numpy_engine.generate_normalised(engine, wave, template, windows=windows)
        theirs = generate_normalised(torch_model, [wave], template, expected_samples=wave.size, windows=windows)
        assert ours.shape == theirs.shape == (750, 2, 121)
        assert _rel(ours, theirs) < 2e-4  # a blend error would be of the keypoints' own size


def test_both_ways_of_multiplying_agree(models):
    """matmul (optimised BLAS) and threaded einsum (reference BLAS) give the same output within 1e-5."""
    _, engine = models
    wave = load_audio(SPEECH / "arctic" / "arctic_a0007.wav")
    mel, template = engine.mel(wave), engine.template_table()[0]
    saved = engine.generator.products
    try:
        results = []
        for products in (Products("matmul", 1), Products("einsum", 1), Products("einsum", 3)):
            engine.generator.products = products
            results.append(engine.generator.forward_raw(mel, 60, template))
    finally:
        engine.generator.products = saved
    for other in results[1:]:
        assert _rel(other, results[0]) < 1e-5
