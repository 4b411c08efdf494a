"""Audio to Body Dynamics: librosa's MFCCs, one LSTM per part, a training step, the file round trip, bad configs."""

import librosa
import numpy as np
import pytest
import torch

from sdt_core.errors import ConfigError
from sdt_core.formats.checkpoint import load_model, save_model
from sdt_core.keypoints import BODY, FACE, LEFT_HAND, RIGHT_HAND
from sdt_core.models.audio_body_dynamics import AudioBodyDynamicsConfig, AudioToBodyDynamics, mfcc_from_mel
from sdt_core.models.config import ModelConfig
from sdt_core.training.config import load_config
from sdt_core.training.modules import GeneratorTraining
from tests.core.models.baseline_helpers import FRAMES, speech_batch, tiny_config, tiny_model


def test_mfcc_is_librosas_dct_of_the_log_mel():
    """28 MFCCs per mel frame, equal to librosa's own MFCC of the same mel energies."""
    model = tiny_model("abd")
    audio, _ = speech_batch(1)
    mel = model.mel(audio)  # (1, 80, 427)
    mfcc = mfcc_from_mel(mel, 28)
    assert mfcc.shape == (1, 28, 427)
    expected = librosa.feature.mfcc(S=librosa.power_to_db(mel[0].double().numpy(), top_db=None), n_mfcc=28)
    np.testing.assert_allclose(mfcc[0].numpy(), expected, rtol=1e-4, atol=1e-3)


def test_shapes_and_one_lstm_per_part():
    """(B, T, 2, 121) out; changing the hands LSTM moves the hand points only, the face LSTM the face only."""
    model = tiny_model("abd").eval()
    audio, _ = speech_batch(2)
    mel = model.mel(audio)
    with torch.no_grad():
        before = model.generator(mel, None, num_frames=FRAMES)
        assert before.shape == (2, FRAMES, 2, 121) and isinstance(model, AudioToBodyDynamics)
        model.generator.heads["hands"].bias.add_(1.0)
        after = model.generator(mel, None, num_frames=FRAMES)
    moved = (after - before).abs().amax(dim=(0, 1, 2)) > 0  # (121,) per point
    assert moved[list(LEFT_HAND + RIGHT_HAND)].all() and not moved[list(BODY + FACE)].any()
    assert set(model.generator.lstms) == {"body", "hands", "face"}
    assert model.generator.lstms["face"].hidden_size == 8


def test_output_lags_the_audio_by_the_delay():
    """The LSTM reads ``delay`` frames ahead: the last output frames come from the padded (repeated) audio."""
    model = tiny_model("abd")
    audio, _ = speech_batch(1)
    x = model.generator.features(model.mel(audio), FRAMES)
    assert x.shape == (1, FRAMES + 2, 28)
    torch.testing.assert_close(x[:, -1], x[:, FRAMES - 1])  # replicate padding of the look-ahead


def test_training_steps_lower_the_loss():
    """A few Adam steps on one tiny batch lower the L1 (the plain generator objective)."""
    model = tiny_model("abd")
    module = GeneratorTraining(model, load_config(None, ["variant=abd"]))
    opt = torch.optim.Adam(model.parameters(), lr=5e-2)
    audio, poses = speech_batch(2)
    poses = poses + 1.0  # an offset the read-outs must learn
    values = []
    for _ in range(6):
        losses = module(audio, poses, torch.arange(2))
        opt.zero_grad()
        losses.total.backward()
        opt.step()
        values.append(losses.l1.item())
    assert values[-1] < 0.9 * values[0]


def test_save_load_gives_identical_output(tmp_path):
    model = tiny_model("abd")
    path = save_model(model, tmp_path / "abd.safetensors")
    loaded = load_model(path)
    audio, _ = speech_batch(2)
    with torch.no_grad():
        a = model.eval().generator(model.mel(audio), None, num_frames=FRAMES)
        b = loaded.generator(loaded.mel(audio), None, num_frames=FRAMES)
    assert isinstance(loaded, AudioToBodyDynamics) and torch.equal(a, b)


@pytest.mark.parametrize(("values", "message"), [({"hidden": 0}, "hidden must be at least 1"),
                                                 ({"delay": -1}, "delay must be 0 or more"),
                                                 ({"num_points": 137}, "121-point layout")])
def test_bad_config_is_refused(values, message):
    with pytest.raises(ConfigError, match=message):
        AudioBodyDynamicsConfig(**values)


def test_bad_config_in_a_file_or_on_the_command_line_is_refused():
    bad = tiny_config("abd").to_dict()
    bad["family_config"]["hiden"] = 8
    with pytest.raises(ConfigError, match="hiden"):
        ModelConfig.from_dict(bad)
    with pytest.raises(ConfigError, match=r"unknown config key.*abd\.mfccs"):
        load_config(None, ["variant=abd", "abd.mfccs=13"])
    model = AudioToBodyDynamics(ModelConfig(**{**tiny_config("abd").__dict__,
                                               "family_config": AudioBodyDynamicsConfig(mfcc=90, hidden=4)}))
    audio, _ = speech_batch(1)
    with pytest.raises(ConfigError, match="90 MFCCs need at least as many mel bands"):
        model.generator(model.mel(audio), None, num_frames=FRAMES)
