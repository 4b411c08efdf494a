"""Speech2Gesture: shapes, its one-backward GAN step, the file round trip, and its config errors."""

import json

import pytest
import torch
from safetensors.torch import load_file, save_file

from sdt_core.errors import CheckpointError, ConfigError
from sdt_core.formats.checkpoint import load_model, read_header, save_model
from sdt_core.models.config import GeneratorConfig, ModelConfig
from sdt_core.models.speech2gesture import Speech2Gesture
from sdt_core.training.baseline_modules import Speech2GestureTraining
from sdt_core.training.config import load_config
from tests.core.models.baseline_helpers import FRAMES, speech_batch, tiny_config, tiny_model


def test_shapes_at_a_tiny_config():
    """Mel in, (B, T, 2, 121) global poses out; the discriminator scores 15 patches of a clip's motion."""
    model = tiny_model("s2g").eval()
    audio, _ = speech_batch(2)
    pred = model.generator(model.mel(audio), None, num_frames=FRAMES)
    assert isinstance(model, Speech2Gesture) and pred.shape == (2, FRAMES, 2, 121)
    assert model.discriminator(pred).shape == (2, 15)
    assert model.templates is None and model.template_dim == 0
    assert not model.speaker.hierarchical  # trained on global poses, as the reference's s2g


def test_one_backward_moves_each_network_only_by_its_own_loss():
    """The adversarial term reaches the generator only, the discriminator's term the discriminator only."""
    model = tiny_model("s2g")
    audio, poses = speech_batch(2)
    losses = Speech2GestureTraining(model, load_config(None, ["variant=s2g"]))(audio, poses, torch.arange(2))
    gen = list(model.generator.parameters())
    disc = list(model.discriminator.parameters())
    adv_g = torch.autograd.grad(losses.extra["adv"], gen + disc, allow_unused=True, retain_graph=True)
    d_g = torch.autograd.grad(losses.extra["disc"], gen + disc, allow_unused=True, retain_graph=True)
    assert all(g is not None and g.abs().sum() > 0 for g in adv_g[: len(gen)][-2:])  # reaches the head
    assert all(g is None for g in adv_g[len(gen):])
    assert all(g is None for g in d_g[: len(gen)])
    assert all(g is not None for g in d_g[len(gen):])


def test_training_steps_lower_the_loss():
    """A few Adam steps on one tiny batch lower the L1 and the discriminator's loss."""
    model = tiny_model("s2g")
    module = Speech2GestureTraining(model, load_config(None, ["variant=s2g"]))
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    audio, poses = speech_batch(2)
    first = last = None
    for _ in range(5):
        losses = module(audio, poses, torch.arange(2))
        opt.zero_grad()
        losses.total.backward()
        opt.step()
        first = first or losses.items()
        last = losses.items()
    assert last["l1"] < 0.95 * first["l1"] and last["disc"] < first["disc"]


def test_save_load_gives_identical_output(tmp_path):
    """The file keeps the family, the discriminator and the BN statistics: the loaded model predicts the same."""
    model = tiny_model("s2g")
    audio, _ = speech_batch(2)
    model.train()
    model.generator(model.mel(audio), None, num_frames=FRAMES)  # move the BN running statistics
    model.eval()
    path = save_model(model, tmp_path / "s2g.safetensors")
    loaded = load_model(path)
    assert read_header(path).config.family == "s2g" and isinstance(loaded, Speech2Gesture)
    with torch.no_grad():
        a = model.generator(model.mel(audio), None, num_frames=FRAMES)
        b = loaded.generator(loaded.mel(audio), None, num_frames=FRAMES)
    assert torch.equal(a, b)
    assert any(k.startswith("discriminator.") for k in loaded.state_dict())


def test_bad_configs_are_refused(tmp_path):
    """A template input, an unknown family key and a mis-sized tensor each give a clear error."""
    cfg = tiny_config("s2g")
    with pytest.raises(ConfigError, match="without template input"):
        Speech2Gesture(ModelConfig(**{**cfg.__dict__, "generator": GeneratorConfig(template_dim=32, channels=16)}))
    bad = cfg.to_dict()
    bad["family_config"]["discriminator"]["width"] = 3
    with pytest.raises(ConfigError, match="width"):
        ModelConfig.from_dict(bad)
    bad = cfg.to_dict()
    bad["family"] = "gesturegan"
    with pytest.raises(ConfigError, match="unknown model family 'gesturegan'"):
        ModelConfig.from_dict(bad)
    with pytest.raises(ConfigError, match="three positive widths"):
        load_config(None, ["variant=s2g", "discriminator.channels=8,8"])
    small = save_model(tiny_model("s2g"), tmp_path / "a.safetensors")
    wide = ModelConfig(**{**cfg.__dict__, "generator": GeneratorConfig(template_dim=0, channels=24, norm="bn")})
    save_file(load_file(small), tmp_path / "b.safetensors",
              metadata={"format": "sdt-gestures-model", "format_version": "1", "config": json.dumps(wide.to_dict())})
    expected = r"b\.safetensors: generator\..* is \(4, 1, 3, 3\), config expects \(6, 1, 3, 3\)"
    with pytest.raises(CheckpointError, match=expected):
        load_model(tmp_path / "b.safetensors")
