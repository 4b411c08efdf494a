"""The numpy engine reproduces the reference implementation's vectors (random weights) to 1e-4, as the torch
model does (tests/core/formats/test_reference_import.py): mel, generator outputs for rows, the zero and a VAE-mu
template, the full 12 s demo, and the final pixel coordinates."""

import numpy as np
import pytest
import torch

from sdt_core.numpy_engine import generate_normalised, load_model, read_speech
from sdt_core.numpy_engine.mel import MelSpectrogram, mel_filterbank
from tests.conftest import REFERENCE

CASES = [(0, "row0"), (0, "row3"), (0, "zero"), (0, "vaemu2"), (1, "row0"), (1, "row3"), (1, "zero")]


def _rel(out, expected) -> float:
    return float(np.abs(np.asarray(out) - expected).max() / np.abs(expected).max())


@pytest.fixture(scope="module")
def engine(reference_model_file):
    """The reference SDT-BP checkpoint, converted to our format by the torch side, loaded by the numpy engine."""
    return load_model(reference_model_file)


def _template(engine, case: str) -> np.ndarray:
    if case == "zero":
        return np.zeros(32, np.float32)
    if case == "vaemu2":
        vae = torch.load(REFERENCE / "pose2pose_random.pth", weights_only=True)["model_state_dict"]
        return vae["module.clip_code_mu"][2].numpy()
    return engine.template_table()[int(case[-1])]


def test_mel_matches_the_reference_mels_and_filterbank():
    """Our numpy mel of the reference windows equals the torchaudio mel; the filterbank equals its buffer."""
    state = torch.load(REFERENCE / "sdt_bp_random.pth", weights_only=True)["model_state_dict"]
    mel = MelSpectrogram()
    assert np.abs(mel_filterbank(mel.cfg) - state["module.mel_transfm.mel_scale.fb"].numpy()).max() < 1e-5
    for clip in (0, 1):
        out = mel(np.load(REFERENCE / f"audio_clip{clip}.npy"))
        expected = np.load(REFERENCE / f"mel_clip{clip}.npy")[0]
        assert out.shape == expected.shape == (80, 427) and out.dtype == np.float32
        assert _rel(out, expected) < 1e-5


def test_template_table_is_the_checkpoint_table(engine):
    np.testing.assert_array_equal(engine.template_table(), np.load(REFERENCE / "template_table.npy"))


@pytest.mark.parametrize(("clip", "case"), CASES)
def test_generator_reproduces_reference(engine, clip, case):
    """The head's raw (242, 64) output and the (64, 2, 121) keypoints within 1e-4 of the reference's."""
    mel = np.load(REFERENCE / f"mel_clip{clip}.npy")[0]
    raw = engine.generator.forward_raw(mel, 64, _template(engine, case))  # (T, 242)
    assert raw.shape == (64, 242) and raw.dtype == np.float32
    assert _rel(raw.T, np.load(REFERENCE / f"expected_gen_raw_clip{clip}_{case}.npy")[0]) < 1e-4
    out = raw.reshape(64, 2, 121)
    assert _rel(out, np.load(REFERENCE / f"expected_gen_clip{clip}_{case}.npy")[0]) < 1e-4


def test_full_demo_from_the_reference_audio(engine):
    """The 12 s demo WAV read by the numpy WAV reader, through the window path: the reference's 180 frames."""
    speech = read_speech(REFERENCE / "demo_audio.wav", backend="wav")
    out = generate_normalised(engine, speech.samples, engine.template_table()[0])
    expected = np.load(REFERENCE / "expected_gen_demo_full_row0.npy")[0]
    assert out.shape == expected.shape == (180, 2, 121)
    assert _rel(out, expected) < 1e-4
    np.testing.assert_allclose(engine.mel(speech.samples)[None], np.load(REFERENCE / "mel_demo_full.npy"),
                               rtol=0, atol=1e-5 * np.load(REFERENCE / "mel_demo_full.npy").max())


def test_final_pixels_match_the_reference(engine):
    """to_pixels (Oliver's parted statistics, hierarchy, scale factor) gives the reference's final coordinates."""
    raw = engine.generator.forward_raw(np.load(REFERENCE / "mel_clip0.npy")[0], 64, engine.template_table()[0])
    pixels = engine.to_pixels(raw.reshape(64, 2, 121))  # (64, 121, 2)
    expected = np.load(REFERENCE / "expected_final_clip0_row0_oliver.npy")[0]  # (64, 2, 121)
    assert pixels.dtype == np.float64
    assert _rel(np.swapaxes(pixels, -1, -2), expected) < 1e-4
