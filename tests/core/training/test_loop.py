"""Training every variant on real keypoints and speech: losses, checkpoints, exact resume, 2-process DDP."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from sdt_core.dataset.prepare import prepare_speaker
from sdt_core.errors import ConfigError, DataError
from sdt_core.formats.checkpoint import load_model
from sdt_core.training.config import load_config
from sdt_core.training.loop import train
from sdt_core.training.sampler import GlobalBatchSampler
from tests.core.dataset.test_prepare import _write_raw

SMALL = ["channels=16", "batch_size=8", "log_every=1", "data.speaker=spk"]


@pytest.fixture(scope="module")
def data_root(tmp_path_factory) -> Path:
    """Real OpenPose frames and LibriSpeech audio prepared into 151 train and 13 dev clips."""
    base = tmp_path_factory.mktemp("train_data")
    _write_raw(base / "raw")
    prepare_speaker(base / "raw", base / "data", "spk")
    return base / "data"


def _cfg(data_root: Path, out: Path, *extra: str):
    return load_config(None, [*SMALL, f"data.root={data_root}", f"out_dir={out}", *extra])


def _metrics(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return load_model(path).state_dict()


def test_config_file_overrides_and_errors(tmp_path):
    """TOML configs take dotted overrides; unknown keys, bad values and a missing VAE are refused by name."""
    path = tmp_path / "run.toml"
    path.write_text('variant = "vae"\nepochs = 3\n[optim]\nlr = 3e-4\n')
    cfg = load_config(path, ["optim.milestones=2,3", "batch_size=16"])
    assert (cfg.variant, cfg.epochs, cfg.optim.lr, cfg.optim.milestones, cfg.batch_size) == \
        ("vae", 3, 3e-4, (2, 3), 16)
    with pytest.raises(ConfigError, match=r"unknown config key.*optim\.lrr"):
        load_config(path, ["optim.lrr=1"])
    with pytest.raises(ConfigError, match=r"'epochs'.*'many'"):
        load_config(None, ["epochs=many"])
    with pytest.raises(ConfigError, match="unknown variant"):
        load_config(None, ["variant=gan"])
    with pytest.raises(ConfigError, match="vae_checkpoint"):
        load_config(None, ["variant=sdt-vae"])


def test_sampler_global_batches_do_not_depend_on_process_count():
    """Two processes' shares of each batch add up to exactly the one-process batch, and resuming skips batches."""
    one = list(GlobalBatchSampler(50, 8, seed=3))
    r0 = list(GlobalBatchSampler(50, 8, seed=3, rank=0, world_size=2))
    r1 = list(GlobalBatchSampler(50, 8, seed=3, rank=1, world_size=2))
    assert [a + b for a, b in zip(r0, r1, strict=True)] == one and len(one) == 6
    later = GlobalBatchSampler(50, 8, seed=3)
    later.set_epoch(0, skip_batches=4)
    assert list(later) == one[4:]
    later.set_epoch(1)
    assert list(later) != one


@pytest.mark.parametrize("variant", ["none", "bp", "bp-frame"])
def test_generator_variants_train_and_reduce_the_loss(tmp_path, data_root, variant):
    """Each generator variant trains, lowers its L1 loss, validates and writes a usable model."""
    cfg = _cfg(data_root, tmp_path / variant, f"variant={variant}", "epochs=3", "optim.lr=2e-3",
               "template_frames=16")
    final = train(cfg, progress=False)
    records = _metrics(tmp_path / variant)
    l1 = [r["l1"] for r in records if "l1" in r]
    assert len(l1) == 3 * (151 // 8)
    assert np.mean(l1[-5:]) < np.mean(l1[:5])
    assert sum("val_E_lip" in r for r in records) == 3
    model = load_model(final)
    assert model.config.template_kind == ("none" if variant == "none" else "bp")
    if variant != "none":
        table = model.template_table()
        assert table.shape == ((151, 32) if variant == "bp" else (151, 32, 16))
        assert table.abs().sum() > 0  # templates moved away from their zero start
    if variant == "bp":
        assert any(r["kl"] > 0 for r in records if "kl" in r)


def test_vae_then_template_vae(tmp_path, data_root):
    """The pose VAE fills its code table from training, and template-VAE trains with that table fixed."""
    vae_path = train(_cfg(data_root, tmp_path / "vae", "variant=vae", "epochs=1"), progress=False)
    vae = load_model(vae_path)
    assert vae.generator is None and vae.pose_encoder is not None and vae.pose_decoder is not None
    table = vae.template_table()
    assert table.shape == (151, 32) and bool((table.abs().sum(dim=1) > 0).all())  # every clip was encoded
    from sdt_core.dataset.torch_data import ClipDataset

    clip = ClipDataset(data_root, "spk", "train")[150]
    mu, _ = vae.vae_encode(clip["poses"][None])
    torch.testing.assert_close(table[150], mu[0])  # the final encoder's mean of that clip
    final = train(_cfg(data_root, tmp_path / "sdtvae", "variant=sdt-vae", "epochs=1",
                       f"vae_checkpoint={vae_path}"), progress=False)
    model = load_model(final)
    assert model.config.template_kind == "vae"
    assert torch.equal(model.template_table(), table)  # fixed, not trained


def test_resume_is_exact(tmp_path, data_root):
    """Stopping mid-epoch and at an epoch end, then resuming, ends with bit-identical weights."""
    straight = train(_cfg(data_root, tmp_path / "a", "variant=bp", "epochs=2"), progress=False)
    train(_cfg(data_root, tmp_path / "b", "variant=bp", "epochs=2", "max_steps=7"), progress=False)
    assert json.loads((tmp_path / "b" / "checkpoints" / "last.json").read_text())["batch"] == 7
    train(None, resume=tmp_path / "b", overrides={"max_steps": "24"}, progress=False)  # to the epoch end, then on
    resumed = train(None, resume=tmp_path / "b", overrides={"max_steps": "0"}, progress=False)
    a, b = _weights(straight), _weights(resumed)
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ConfigError, match="can only change"):
        train(None, resume=tmp_path / "b", overrides={"optim.lr": "1"}, progress=False)


@pytest.mark.slow
def test_two_process_ddp_matches_one_process(tmp_path, data_root):
    """torchrun with 2 CPU processes (gloo) gives the weights of a 1-process run (template KL over both shares).

    Bit-equality is not on offer: a different thread count alone moves the weights by float rounding, which Adam
    and the template KL amplify step by step (measured: ~2e-5 after 3 steps, ~3e-3 after 6). Three steps keep that
    noise far below the change training makes, so a wrong batch split or a per-process KL would show.
    """
    args = [*SMALL, f"data.root={data_root}", "variant=bp", "epochs=1", "max_steps=3", "optim.lr=1e-3"]
    one = train(load_config(None, [*args, f"out_dir={tmp_path / 'one'}"]), progress=False)
    torchrun = shutil.which("torchrun", path=str(Path(sys.executable).parent)) or "torchrun"
    cmd = [torchrun, "--standalone", "--nproc_per_node", "2", "-m", "sdt_core", "train", "-q"]
    cmd += [f"--set={a}" for a in [*args, f"out_dir={tmp_path / 'two'}"]]
    # TMPDIR: torchrun's own torchelastic_* folder goes under tmp_path, removed with it
    env = {**os.environ, "OMP_NUM_THREADS": "1", "TMPDIR": str(tmp_path)}
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    a, b = _weights(one), _weights(tmp_path / "two" / "bp.safetensors")
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=1e-4, msg=key)
    assert a["templates.table"].abs().max() > 1e-3  # training moved the templates 10x beyond the tolerance
    assert (tmp_path / "two" / "metrics.jsonl").is_file() and not (tmp_path / "two" / "rank1").exists()


def test_bad_clips_are_skipped_and_reported_never_trained_on(tmp_path, data_root, caplog):
    """Broken clips are left out of training with a warning naming them; a dataset with too few clips is refused."""
    root = tmp_path / "data"
    shutil.copytree(data_root, root)
    clips = sorted((root / "spk" / "clips" / "npz").glob("*.npz"))
    bad = clips[0]
    with np.load(bad) as z:
        arrays = dict(z)
    arrays["pose"][5, 0, 3] = np.nan
    np.savez(bad, **arrays)
    clips[1].unlink()
    final = train(_cfg(root, tmp_path / "run", "variant=none", "epochs=1", "max_steps=2"), progress=False)
    assert final.is_file()
    assert bad.name in caplog.text and clips[1].name in caplog.text
    with pytest.raises(DataError, match="fewer than one batch"):
        train(_cfg(root, tmp_path / "run2", "variant=none", "batch_size=512"), progress=False)


def test_motion_losses_on_known_sequences():
    """The velocity and acceleration terms are the L1 of first and second frame differences; the motion-std term
    compares how much each coordinate moves, whatever its phase."""
    from sdt_core.training.modules import motion_l1, motion_std_l1

    t = torch.arange(6, dtype=torch.float64)
    pred = (t**2)[None, :, None]  # velocity 1, 3, 5, 7, 9; acceleration 2
    target = (2 * t)[None, :, None]  # velocity 2; acceleration 0
    assert motion_l1(pred, target, 1).item() == pytest.approx(np.mean(np.abs([1 - 2, 3 - 2, 5 - 2, 7 - 2, 9 - 2])))
    assert motion_l1(pred, target, 2).item() == pytest.approx(2.0)
    wave = torch.sin(torch.linspace(0, 6.28, 64, dtype=torch.float64))[None, :, None]
    assert motion_std_l1(wave.roll(16, dims=1), wave).item() == pytest.approx(0.0, abs=1e-3)  # phase does not count
    assert motion_std_l1(0.5 * wave, wave).item() == pytest.approx(0.5 * wave.std().item())
    with pytest.raises(ConfigError, match="template variants"):
        load_config(None, ["variant=vae", "loss.motion_gan=0.1"])
    with pytest.raises(ConfigError, match="must be >= 0"):
        load_config(None, ["variant=bp", "loss.motion_speed=-1"])
    for option in ("loss.motion_margin=8", "loss.motion_by_part=true"):  # nothing for them to shape
        with pytest.raises(ConfigError, match="all three are 0"):
            load_config(None, ["variant=bp", option, "loss.velocity=1"])
    assert load_config(None, ["variant=bp", "loss.motion_margin=8", "loss.motion_accel=1"]).loss.motion_margin == 8


def test_motion_speed_and_acceleration_match_magnitudes_whatever_the_phase():
    """The speed term compares each coordinate's mean |velocity| and the acceleration term its mean |second
    difference|: a shifted copy costs nothing, a take moving at half the speed costs half the real speed, and
    jitter of the right speed still pays in acceleration."""
    from sdt_core.training.modules import motion_magnitude_l1

    wave = torch.sin(torch.linspace(0, 4 * 6.2832, 65, dtype=torch.float64))[None, :-1, None]  # two whole periods
    speed = wave.diff(dim=1).abs().mean().item()
    assert motion_magnitude_l1(wave.roll(16, dims=1), wave, 1).item() == pytest.approx(0.0, abs=1e-3)
    assert motion_magnitude_l1(0.5 * wave, wave, 1).item() == pytest.approx(0.5 * speed, rel=1e-6)
    jitter = torch.tensor([(-1.0) ** i for i in range(64)], dtype=torch.float64)[None, :, None] * speed / 2
    assert motion_magnitude_l1(jitter, wave, 1).item() == pytest.approx(0.0, abs=1e-9)  # the same mean speed
    assert motion_magnitude_l1(jitter, wave, 2).item() > 10 * motion_magnitude_l1(wave.roll(16, dims=1), wave, 2)


def test_motion_terms_by_part_count_each_part_equally():
    """Damping only the body's 9 points by half: per coordinate the std term is 9/121 of their std loss, by part
    (body, face, each hand counting equally) a quarter of it; a layout that is not the 121 points is refused."""
    from sdt_core.keypoints import FACE_OFFSET
    from sdt_core.training.modules import motion_magnitude_l1, motion_std_l1

    t = torch.linspace(0, 6.28, 64, dtype=torch.float64)
    target = torch.sin(t)[None, :, None, None].expand(1, 64, 2, 121).clone()
    pred = target.clone()
    pred[..., :FACE_OFFSET] *= 0.5
    body = (0.5 * target[..., 0].std(dim=1)).mean().item()  # the loss of one damped coordinate
    assert motion_std_l1(pred, target).item() == pytest.approx(body * FACE_OFFSET / 121)
    assert motion_std_l1(pred, target, by_part=True).item() == pytest.approx(body / 4)
    speed = (0.5 * target[..., 0].diff(dim=1).abs().mean(dim=1)).mean().item()
    assert motion_magnitude_l1(pred, target, 1, by_part=True).item() == pytest.approx(speed / 4)
    with pytest.raises(ConfigError, match="121-point layout"):
        motion_std_l1(pred[..., :60], target[..., :60], by_part=True)


def test_velocity_acceleration_and_discriminator_train_and_resume_exactly(tmp_path, data_root):
    """A run with the velocity, acceleration, motion-std, speed and adversarial terms logs them and the discriminator's
    loss, and a run stopped mid-epoch and resumed (discriminator and its optimiser restored) ends bit-identical."""
    extra = ("variant=bp", "epochs=1", "loss.velocity=0.5", "loss.acceleration=0.25", "loss.motion_std=0.5",
             "loss.motion_speed=0.5", "loss.motion_accel=0.25", "loss.motion_gan=0.1", "loss.motion_margin=4",
             "loss.motion_by_part=true",
             "loss.limb_length=0.5", "discriminator.channels=16,32,64", "max_steps=10")
    straight = train(_cfg(data_root, tmp_path / "a", *extra), progress=False)
    records = [r for r in _metrics(tmp_path / "a") if "l1" in r]
    terms = {"velocity", "acceleration", "motion_std", "motion_speed", "motion_accel", "limb_length", "adv", "disc"}
    assert len(records) == 10 and all(terms <= set(r) for r in records)
    assert all(np.isfinite([r["disc"], r["adv"]]).all() for r in records)
    train(_cfg(data_root, tmp_path / "b", *extra[:-1], "max_steps=4"), progress=False)
    resumed = train(None, resume=tmp_path / "b", overrides={"max_steps": "10"}, progress=False)
    a, b = _weights(straight), _weights(resumed)
    assert all(torch.equal(a[k], b[k]) for k in a)
    state = torch.load(next((tmp_path / "b" / "checkpoints").glob("*.state.pt")), weights_only=True)
    assert "discriminator" in state and "disc_optimizer" in state


def test_gradient_clipping_bounds_the_step_logs_the_norm_and_resumes_exactly(tmp_path, data_root):
    """``optim.grad_clip`` clips the gradient's global norm before each step: the run logs each step's norm before
    clipping, its weights differ from an unclipped run's once the norm exceeds the bound, a run stopped and resumed
    with it ends bit-identical, and a negative bound is refused."""
    extra = ("variant=bp", "epochs=1", "optim.grad_clip=0.05", "max_steps=6")
    clipped = train(_cfg(data_root, tmp_path / "a", *extra), progress=False)
    norms = [r["grad_norm"] for r in _metrics(tmp_path / "a") if "l1" in r]
    assert len(norms) == 6 and all(np.isfinite(norms)) and max(norms) > 0.05  # the bound was reached
    free = train(_cfg(data_root, tmp_path / "free", *extra[:2], "max_steps=6"), progress=False)
    assert not all("grad_norm" in r for r in _metrics(tmp_path / "free") if "l1" in r)
    a, f = _weights(clipped), _weights(free)
    assert any(not torch.equal(a[k], f[k]) for k in a)
    train(_cfg(data_root, tmp_path / "b", *extra[:-1], "max_steps=3"), progress=False)
    resumed = _weights(train(None, resume=tmp_path / "b", overrides={"max_steps": "6"}, progress=False))
    assert all(torch.equal(a[k], resumed[k]) for k in a)
    for bad in ("-1", "nan"):
        with pytest.raises(ConfigError, match="grad_clip"):
            load_config(None, ["variant=bp", f"optim.grad_clip={bad}"])


def test_init_from_starts_a_run_from_another_models_weights(tmp_path, data_root):
    """``init_from`` copies every weight of the same name (fine-tuning) except those it is told to keep; a model of
    another width is refused."""
    from sdt_core.dataset.torch_data import ClipDataset
    from sdt_core.errors import CheckpointError
    from sdt_core.training.loop import init_weights
    from sdt_core.training.modules import build_model

    source = train(_cfg(data_root, tmp_path / "src", "variant=bp", "epochs=1", "max_steps=2"), progress=False)
    train_set = ClipDataset(data_root, "spk", "train")
    fresh = build_model(_cfg(data_root, tmp_path / "x", "variant=bp"), len(train_set), train_set.stats)
    copied = init_weights(fresh, source)
    weights = _weights(source)
    assert "templates.table" in copied and all(torch.equal(fresh.state_dict()[k], weights[k]) for k in copied)
    vae_like = build_model(_cfg(data_root, tmp_path / "z", "variant=bp"), len(train_set), train_set.stats)
    own = vae_like.state_dict()["templates.table"].clone()  # an sdt-vae run keeps its VAE codes this way
    kept = init_weights(vae_like, source, keep=("templates.table",))
    assert "templates.table" not in kept and torch.equal(vae_like.state_dict()["templates.table"], own)
    wide = build_model(_cfg(data_root, tmp_path / "y", "variant=none", "channels=32"), len(train_set),
                       train_set.stats)
    with pytest.raises(CheckpointError, match="do not fit"):
        init_weights(wide, source)


def test_frozen_audio_encoder_trains_on_cached_features_exactly(tmp_path, data_root):
    """With ``freeze_audio`` the audio encoder keeps its start weights, the cached features equal the encoder's
    output, a second run reuses the cache file, and the decoder trained on them gives the same loss as the full
    generator would on the same weights."""
    from sdt_core.dataset.torch_data import ClipDataset
    from sdt_core.training.loop import audio_features

    source = train(_cfg(data_root, tmp_path / "src", "variant=bp", "epochs=1", "max_steps=2"), progress=False)
    cache = tmp_path / "features.pt"
    args = ("variant=bp", "epochs=1", "max_steps=4", f"init_from={source}", "freeze_audio=true",
            f"feature_cache={cache}")
    frozen = train(_cfg(data_root, tmp_path / "a", *args), progress=False)
    before, after = _weights(source), _weights(frozen)
    encoder = [k for k in before if k.startswith("generator.audio_encoder.")]
    assert encoder and all(torch.equal(before[k], after[k]) for k in encoder)
    assert any(not torch.equal(before[k], after[k]) for k in before if k.startswith("generator.unet."))
    stored = torch.load(cache, weights_only=True)
    model = load_model(frozen)
    train_set = ClipDataset(data_root, "spk", "train")
    item = train_set[3]
    with torch.no_grad():
        direct = model.generator.audio_encoder(model.mel(item["audio"][None]), 64)[0]
        torch.testing.assert_close(stored["features"][3], direct, rtol=1e-4, atol=5e-4)  # batch of 32 vs 1
        template = model.template_table()[[3]]
        full = model.generator(model.mel(item["audio"][None]), template, num_frames=64)
        raw = model.generator.decode_raw(stored["features"][[3]], template)
        torch.testing.assert_close(raw.permute(0, 2, 1).reshape(full.shape), full, rtol=1e-4, atol=1e-4)
    mtime = cache.stat().st_mtime_ns
    again = audio_features(model, train_set, _cfg(data_root, tmp_path / "b", *args), torch.device("cpu"))
    assert cache.stat().st_mtime_ns == mtime and torch.equal(again, stored["features"])  # reused, not rewritten


def test_motion_margin_leaves_the_clip_ends_out_of_the_matching_terms():
    """With ``loss.motion_margin`` M the std, speed and acceleration terms see frames M..T-M only: a clip that
    matches the real one inside but swings at its start (as a 64-frame clip generated alone does) costs nothing
    there, while the velocity L1 still sees the whole clip; a margin beyond 24 frames is refused."""
    from sdt_core.training.config import LossConfig
    from sdt_core.training.modules import motion_terms

    t = torch.linspace(0, 4 * 6.2832, 64, dtype=torch.float64)
    real = torch.sin(t)[None, :, None]
    swing = real.clone()
    swing[:, :3] += torch.tensor([3.0, 2.0, 1.0], dtype=torch.float64)[None, :, None]
    on = {"velocity": 1.0, "motion_std": 1.0, "motion_speed": 1.0, "motion_accel": 1.0}
    whole = motion_terms(swing, real, LossConfig(**on))
    inner = motion_terms(swing, real, LossConfig(**on, motion_margin=8))
    assert min(whole[k].item() for k in ("motion_std", "motion_speed", "motion_accel")) > 1e-3
    matching = ("motion_std", "motion_speed", "motion_accel")
    assert max(inner[k].item() for k in matching) == pytest.approx(0.0, abs=1e-12)
    assert inner["velocity"].item() == pytest.approx(whole["velocity"].item())
    assert inner["velocity"].item() == pytest.approx(3 / 63)  # the swing: three steps of 1 in 63 differences
    assert motion_terms(0.5 * real, real, LossConfig(motion_std=1.0, motion_margin=8))["motion_std"].item() == (
        pytest.approx(0.5 * real[:, 8:56].std().item()))
    with pytest.raises(ConfigError, match="motion_margin"):
        load_config(None, ["variant=bp", "loss.motion_margin=30"])


def test_limb_length_term_measures_a_stretched_forearm_in_shoulder_spans():
    """``loss.limb_length``: a take whose right wrist slides 0.1 shoulder spans along the forearm (its hand with
    it) costs exactly that over the number of limbs; a take moved as a whole costs nothing; without the speaker's
    stats the term is refused."""
    from sdt_core.data import resolve_model_path
    from sdt_core.keypoints import L_SHOULDER, R_ELBOW, R_SHOULDER, R_WRIST
    from sdt_core.training.config import LossConfig
    from sdt_core.training.modules import LENGTH_LIMBS, LimbLengths, motion_terms

    stats = load_model(resolve_model_path()).speaker
    mean, std = (torch.as_tensor(a, dtype=torch.float64).T for a in (stats.mean, stats.std))  # (2, 121)
    span = torch.linalg.vector_norm(mean[:, R_SHOULDER] - mean[:, L_SHOULDER])
    pixels = mean[None, None].repeat(2, 8, 1, 1)  # (B, T, 2, 121): the mean body in every frame
    stretched = pixels.clone()
    forearm = mean[:, R_WRIST] - mean[:, R_ELBOW]
    stretched[..., R_WRIST] += 0.1 * span * forearm / torch.linalg.vector_norm(forearm)  # hand points follow
    lengths = LimbLengths(stats).double()
    real, pred = (pixels - mean) / std, (stretched - mean) / std
    weights = LossConfig(limb_length=1.0)
    assert motion_terms(pred, real, weights, lengths)["limb_length"].item() == pytest.approx(
        0.1 / len(LENGTH_LIMBS), rel=1e-6)  # the stats are float32
    # every coordinate shifted alike: both ends of each limb lie in one frame, so no length changes
    shifted = (pixels + torch.tensor([5.0, -3.0], dtype=torch.float64)[None, None, :, None] - mean) / std
    assert motion_terms(shifted, real, weights, lengths)["limb_length"].item() == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ConfigError, match="limb_length"):
        motion_terms(pred, real, weights)
