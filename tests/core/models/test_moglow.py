"""MoGlow: shapes, exact inverse and log-determinant, seeded and tempered sampling, training, the file, configs."""

import pytest
import torch

from sdt_core.errors import ConfigError
from sdt_core.formats.checkpoint import load_model, save_model
from sdt_core.models.config import ModelConfig
from sdt_core.models.moglow import InvertibleLinear, MoGlow, MoGlowConfig, Sampling
from sdt_core.training.baseline_modules import MoGlowTraining
from sdt_core.training.config import load_config
from tests.core.models.baseline_helpers import FRAMES, speech_batch, tiny_config, tiny_model


def _flow_with_random_couplings(seed: int = 0):
    """A tiny flow whose couplings are not the identity they start as (their read-outs are zero at first)."""
    model = tiny_model("moglow", seed)
    with torch.no_grad():
        for step in model.generator.steps:
            step.coupling.out.weight.normal_(0, 0.3)
            step.coupling.out.bias.normal_(0, 0.3)
            step.actnorm.bias.normal_(0, 0.3)
            step.actnorm.logscale.normal_(0, 0.3)
    return model


def test_shapes_at_a_tiny_config():
    model = tiny_model("moglow")
    audio, poses = speech_batch(2)
    mel = model.mel(audio)
    sample = model.generator(mel, None, num_frames=FRAMES, sampling=Sampling(torch.Generator().manual_seed(0)))
    assert isinstance(model, MoGlow) and sample.shape == (2, FRAMES, 2, 121)
    out = model.generator.log_prob(poses, mel)
    assert out.z.shape == (2, FRAMES, 242) and out.log_likelihood.shape == (2,) and out.logdet.shape == (2,)
    assert model.generator.audio_context(mel, FRAMES).shape == (2, FRAMES, 7 * 80)
    assert model.generator.pose_context(poses.reshape(2, FRAMES, -1)).shape == (2, FRAMES, 2 * 242)


def test_decoding_the_latents_gives_the_poses_back():
    """Frame-by-frame inversion, each frame conditioned on the poses decoded before it, recovers them: to 1e-5
    in float64, and to 1e-4 in float32 over 64 autoregressive frames (rounding carried from frame to frame)."""
    for dtype, tolerance in ((torch.float64, 1e-5), (torch.float32, 1e-4)):
        model = _flow_with_random_couplings().to(dtype)
        audio, poses = speech_batch(2)
        poses = poses.to(dtype)
        mel = model.mel(audio.to(dtype))
        with torch.no_grad():
            z = model.generator.log_prob(poses, mel).z
        back = model.generator.decode(mel, z)
        assert (back - poses.reshape(2, FRAMES, -1)).abs().max() < tolerance
        assert (z - poses.reshape(2, FRAMES, -1)).abs().max() > 0.1  # the map is not the identity


def test_log_determinant_matches_autograd():
    """The summed log-determinants equal log|det| of the whole sequence map's Jacobian (3 frames, float64)."""
    model = _flow_with_random_couplings().double()
    audio, poses = speech_batch(1)
    mel = model.mel(audio.double())[:, :, :21]  # 21 mel frames for 3 keypoint frames
    x = poses[:, :3].double()

    def latents(flat: torch.Tensor) -> torch.Tensor:
        return model.generator.log_prob(flat.reshape(1, 3, 2, 121), mel).z.reshape(-1)

    jac = torch.autograd.functional.jacobian(latents, x.reshape(-1))  # (726, 726)
    sign, logabsdet = torch.linalg.slogdet(jac)
    logdet = model.generator.log_prob(x, mel).logdet[0]
    assert sign != 0
    torch.testing.assert_close(logdet, logabsdet, rtol=1e-9, atol=1e-8)


def test_invertible_linear_is_exactly_inverted():
    torch.manual_seed(0)
    mix = InvertibleLinear(6)
    x = torch.randn(2, 4, 6)
    y, logdet = mix(x)
    torch.testing.assert_close(mix.reverse_frame(y, torch.linalg.inv(mix.weight())), x, atol=1e-5, rtol=0)
    torch.testing.assert_close(logdet[0], 4 * torch.linalg.slogdet(mix.weight())[1], atol=1e-5, rtol=0)


def test_sampling_is_seeded_and_tempered():
    """The same seed gives the same take, another seed another; a lower temperature gives a calmer one."""
    model = _flow_with_random_couplings()
    audio, _ = speech_batch(1)
    mel = model.mel(audio)

    def take(seed: int, temperature: float | None = None) -> torch.Tensor:
        sampling = Sampling(torch.Generator().manual_seed(seed), temperature)
        return model.generator(mel, None, num_frames=FRAMES, sampling=sampling)

    a = take(3)
    assert torch.equal(a, take(3)) and not torch.allclose(a, take(4))
    cold = take(3, 0.1)
    assert cold.diff(dim=1).abs().mean() < 0.5 * a.diff(dim=1).abs().mean()  # less frame-to-frame motion
    with pytest.raises(ValueError, match="temperature must be positive"):
        take(3, 0.0)


def test_training_steps_lower_the_nll():
    model = tiny_model("moglow")
    module = MoGlowTraining(model, load_config(None, ["variant=moglow"]))
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    audio, poses = speech_batch(2)
    keep = torch.rand(2, FRAMES, generator=torch.Generator().manual_seed(0)) > 0.1
    values = []
    for _ in range(6):
        losses = module(audio, poses, torch.arange(2), keep=keep)
        opt.zero_grad()
        losses.total.backward()
        opt.step()
        values.append(losses.extra["nll"].item())
    assert values[-1] < values[0] - 0.05  # nats per coordinate


def test_save_load_gives_identical_samples(tmp_path):
    model = _flow_with_random_couplings()
    loaded = load_model(save_model(model, tmp_path / "moglow.safetensors"))
    audio, _ = speech_batch(1)
    a = model.generator(model.mel(audio), None, num_frames=FRAMES, sampling=Sampling(torch.Generator().manual_seed(1)))
    b = loaded.generator(loaded.mel(audio), None, num_frames=FRAMES,
                         sampling=Sampling(torch.Generator().manual_seed(1)))
    assert isinstance(loaded, MoGlow) and torch.equal(a, b)


@pytest.mark.parametrize(("values", "message"), [({"steps": 0}, "steps must be at least 1"),
                                                 ({"temperature": -1.0}, "temperature must be positive"),
                                                 ({"pose_dropout": 1.0}, r"pose_dropout must be within \[0, 1\)"),
                                                 ({"num_points": 25}, "121-point layout")])
def test_bad_config_is_refused(values, message):
    with pytest.raises(ConfigError, match=message):
        MoGlowConfig(**values)


def test_bad_config_in_a_file_or_on_the_command_line_is_refused():
    bad = tiny_config("moglow").to_dict()
    bad["family_config"]["flow_steps"] = 3
    with pytest.raises(ConfigError, match="flow_steps"):
        ModelConfig.from_dict(bad)
    with pytest.raises(ConfigError, match=r"'moglow\.hidden'.*'big'"):
        load_config(None, ["variant=moglow", "moglow.hidden=big"])
    cfg = tiny_config("moglow")
    with pytest.raises(ConfigError, match="n_mels 40 differs"):
        MoGlow(ModelConfig(**{**cfg.__dict__, "family_config": MoGlowConfig(hidden=4, steps=1, n_mels=40)}))
