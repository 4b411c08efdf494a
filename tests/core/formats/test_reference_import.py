"""Our model reproduces the reference implementation's outputs from its own checkpoints (random weights)."""

import json
import shutil
import zipfile

import numpy as np
import pytest
import torch

from sdt_core.audio.mel import MelSpectrogram, mel_filterbank
from sdt_core.errors import CheckpointError
from sdt_core.formats import reference_import
from tests.conftest import REFERENCE

CASES = [(0, "row0"), (0, "row3"), (0, "zero"), (0, "vaemu2"), (1, "row0"), (1, "row3"), (1, "zero")]


def _rel(out, expected) -> float:
    return float(np.abs(np.asarray(out) - expected).max() / np.abs(expected).max())


def _template(model, case: str) -> torch.Tensor:
    if case == "zero":
        return torch.zeros(1, 32)
    if case == "vaemu2":
        vae = torch.load(REFERENCE / "pose2pose_random.pth", weights_only=True)["model_state_dict"]
        return vae["module.clip_code_mu"][2:3]
    return model.template_table()[int(case[-1])][None]


@pytest.fixture(scope="module")
def bp_model():
    """The SDT-BP checkpoint alone: its embedded pose encoder has the drifted BN statistics."""
    return reference_import.load_reference(REFERENCE / "sdt_bp_random.pth")


def test_mel_front_end_matches_reference_mels():
    """Our mel of the reference audio windows equals the torchaudio mel, and the filterbank equals its buffer."""
    state = torch.load(REFERENCE / "sdt_bp_random.pth", weights_only=True)["model_state_dict"]
    assert torch.equal(mel_filterbank(MelSpectrogram().cfg), state["module.mel_transfm.mel_scale.fb"])
    mel = MelSpectrogram()
    for clip in (0, 1):
        out = mel(torch.from_numpy(np.load(REFERENCE / f"audio_clip{clip}.npy"))).numpy()
        expected = np.load(REFERENCE / f"mel_clip{clip}.npy")
        assert out.shape == expected.shape == (1, 80, 427)
        assert _rel(out, expected) < 1e-5


def test_template_table_is_the_checkpoint_table(bp_model):
    """The SDT-BP template bank is the checkpoint's clips_code table."""
    np.testing.assert_array_equal(bp_model.template_table().numpy(), np.load(REFERENCE / "template_table.npy"))
    assert bp_model.config.template_kind == "bp" and bp_model.num_templates == 8


@pytest.mark.parametrize(("clip", "case"), CASES)
def test_generator_reproduces_reference(bp_model, clip, case):
    """m.generator(mel, template) gives the reference's (1, 64, 2, 121) output and raw head output within 1e-4."""
    mel = torch.from_numpy(np.load(REFERENCE / f"mel_clip{clip}.npy"))
    template = _template(bp_model, case)
    with torch.no_grad():
        out = bp_model.generator(mel, template)
        raw = bp_model.generator.forward_raw(mel, 64, template)
    assert out.shape == (1, 64, 2, 121)
    assert _rel(out, np.load(REFERENCE / f"expected_gen_clip{clip}_{case}.npy")) < 1e-4
    assert _rel(raw, np.load(REFERENCE / f"expected_gen_raw_clip{clip}_{case}.npy")) < 1e-4


def test_generator_reproduces_full_demo_from_reference_audio(bp_model):
    """The whole 12 s demo audio through our own mel and generator gives the reference's 180 frames."""
    import soundfile as sf

    wave, _ = sf.read(REFERENCE / "demo_audio.wav", dtype="float32")
    with torch.no_grad():
        mel = bp_model.mel(torch.from_numpy(wave))
        out = bp_model.generator(mel, bp_model.template_table()[:1])
    expected = np.load(REFERENCE / "expected_gen_demo_full_row0.npy")
    assert out.shape == expected.shape == (1, 180, 2, 121)
    assert _rel(out, expected) < 1e-4


@pytest.mark.parametrize(("clip", "case"), CASES)
def test_vae_encoders_reproduce_reference(reference_model, bp_model, clip, case):
    """vae_encode gives the reference (mu, logvar): the Pose2Pose encoder, and the one embedded in SDT-BP."""
    poses = torch.from_numpy(np.load(REFERENCE / f"expected_gen_clip{clip}_{case}.npy"))
    for model, tag in ((reference_model, "vae"), (bp_model, "vae_embedded")):
        mu, logvar = model.vae_encode(poses)
        assert mu.shape == logvar.shape == (1, 32)
        assert _rel(mu, np.load(REFERENCE / f"expected_{tag}_mu_clip{clip}_{case}.npy")) < 1e-4
        assert _rel(logvar, np.load(REFERENCE / f"expected_{tag}_logvar_clip{clip}_{case}.npy")) < 1e-4


def test_vae_decoder_reproduces_reference(reference_model):
    """The Pose2Pose decoder maps the reference codes to its (2, 64, 2, 121) poses."""
    code = torch.from_numpy(np.load(REFERENCE / "vae_dec_code.npy"))
    assert _rel(reference_model.vae_decode(code), np.load(REFERENCE / "expected_vae_dec.npy")) < 1e-4


def test_sdt_vae_generator_takes_the_vae_table(tmp_path):
    """An SDT-VAE generator checkpoint (no clips_code) takes its templates from the VAE's clip_code_mu."""
    ckpt = torch.load(REFERENCE / "sdt_bp_random.pth", weights_only=True)
    del ckpt["model_state_dict"]["module.clips_code"]
    vae_gen = tmp_path / "voice2pose_sdt_vae.pth"
    torch.save(ckpt, vae_gen)
    with pytest.raises(CheckpointError, match="Pose2Pose checkpoint"):
        reference_import.load_reference(vae_gen)
    model = reference_import.load_reference(vae_gen, REFERENCE / "pose2pose_random.pth")
    vae = torch.load(REFERENCE / "pose2pose_random.pth", weights_only=True)["model_state_dict"]
    assert model.config.template_kind == "vae"
    assert torch.equal(model.template_table(), vae["module.clip_code_mu"])
    mel = torch.from_numpy(np.load(REFERENCE / "mel_clip0.npy"))
    with torch.no_grad():
        out = model.generator(mel, model.template_table()[2:3])
    assert _rel(out, np.load(REFERENCE / "expected_gen_clip0_vaemu2.npy")) < 1e-4


def _retag_storages(src, dst, device: bytes) -> None:
    """Copy a torch zip checkpoint, rewriting its storages' location from 'cpu' to ``device`` (as saved on a GPU)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_STORED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename.endswith("/data.pkl"):
                old = b"X\x03\x00\x00\x00cpu"  # BINUNICODE 'cpu', memoised once and referenced after
                assert data.count(old) == 1
                data = data.replace(old, b"X" + len(device).to_bytes(4, "little") + device)
            zout.writestr(item, data)


def test_gpu_saved_checkpoint_loads_on_cpu(tmp_path):
    """A checkpoint whose tensors are tagged cuda:0 (saved on a GPU) loads on this CPU-only machine."""
    path = tmp_path / "saved_on_gpu.pth"
    _retag_storages(REFERENCE / "sdt_bp_random.pth", path, b"cuda:0")
    with pytest.raises(RuntimeError, match="CUDA"):
        torch.load(path, weights_only=True)  # what a loader without map_location runs into
    model = reference_import.load_reference(path)
    assert next(model.parameters()).device.type == "cpu"
    np.testing.assert_array_equal(model.template_table().numpy(), np.load(REFERENCE / "template_table.npy"))


def test_reference_files_are_never_unpickled_unsafely(tmp_path):
    """A .pth that needs arbitrary code to unpickle is refused by the weights-only loader."""
    evil = tmp_path / "evil.pth"
    torch.save({"model_state_dict": {"x": torch.zeros(1)}, "payload": shutil.which}, evil)
    with pytest.raises(CheckpointError, match="weights_only"):
        reference_import.load_reference(evil)


def test_bad_reference_files_are_reported(tmp_path):
    """Missing files, foreign files and swapped checkpoint roles give clear errors."""
    with pytest.raises(CheckpointError, match="not found"):
        reference_import.load_reference(tmp_path / "missing.pth")
    junk = tmp_path / "junk.pth"
    junk.write_text(json.dumps({"not": "torch"}))
    with pytest.raises(CheckpointError, match="cannot read"):
        reference_import.load_reference(junk)
    with pytest.raises(CheckpointError, match="no generator weights"):
        reference_import.load_reference(REFERENCE / "pose2pose_random.pth")
    with pytest.raises(CheckpointError, match="no pose VAE weights"):
        reference_import.load_reference(REFERENCE / "sdt_bp_random.pth", REFERENCE / "sdt_bp_random.pth")


E0 = "module.netG.unet.e0.conv.weight"
E3 = "module.netG.unet.e3.conv.weight"

HOSTILE_STATES = {
    "a value that is not a tensor": (lambda s: s.update({E0: 3}), "e0.conv.weight' in its model_state_dict is "
                                     "of type int, not a tensor"),
    "an integer key": (lambda s: s.update({5: torch.zeros(1)}), "has a key 5 of type int; tensor names are strings"),
    "a 1-D weight": (lambda s: s.update({E0: s[E0].reshape(-1)}),
                     r"e0.conv.weight is \(\d+,\); a convolution weight has 3 dimensions"),
    "a 1-D template table": (lambda s: s.update({"module.clips_code": s["module.clips_code"].reshape(-1)}),
                             "template table is"),
    "weights that do not fit each other": (lambda s: s.update({E3: s[E3][:8]}),
                                           r"down.3.conv.weight is \(8, 256, 4\), config expects \(256, 256, 4\)"),
    "a NaN weight": (lambda s: s[E0].view(-1).__setitem__(0, float("nan")), "holds 1 non-finite values"),
}


@pytest.mark.parametrize("case", list(HOSTILE_STATES))
def test_hostile_reference_checkpoints_give_one_clear_line(tmp_path, case):
    """A reference .pth with odd values, keys or shapes is refused with a CheckpointError naming the file."""
    change, message = HOSTILE_STATES[case]
    ckpt = torch.load(REFERENCE / "sdt_bp_random.pth", weights_only=True)
    change(ckpt["model_state_dict"])
    path = tmp_path / "hostile.pth"
    torch.save(ckpt, path)
    with pytest.raises(CheckpointError, match=message) as caught:
        reference_import.load_reference(path)
    assert str(path) in str(caught.value)
