import json
import struct

import numpy as np
import pytest
import torch

from sdt_core.errors import CheckpointError, ConfigError
from sdt_core.formats.checkpoint import FORMAT_VERSION, load_any, load_model, model_id, read_header, save_model
from sdt_core.models.config import ModelConfig
from tests.conftest import REFERENCE


def test_round_trip_keeps_weights_config_and_outputs(tmp_path, reference_model):
    """Saving and loading our format gives the same config, tensors and generator output."""
    path = save_model(reference_model, tmp_path / "m.safetensors")
    loaded = load_model(path)
    assert loaded.config == reference_model.config
    for key, value in reference_model.state_dict().items():
        assert torch.equal(loaded.state_dict()[key], value), key
    mel = torch.from_numpy(np.load(REFERENCE / "mel_clip0.npy"))
    with torch.no_grad():
        a = reference_model.generator(mel, reference_model.template_table()[:1])
        b = loaded.generator(mel, loaded.template_table()[:1])
    assert torch.equal(a, b)


def test_header_describes_the_model_without_loading_weights(tmp_path, reference_model):
    """The header gives the format version, config and tensor table; the model id is name plus hash."""
    path = save_model(reference_model, tmp_path / "m.safetensors")
    header = read_header(path)
    assert header.format_version == FORMAT_VERSION
    assert header.config.num_templates == 8
    assert header.tensors["templates.table"] == ("F32", (8, 32))
    mid = model_id(path)
    assert mid.startswith("sdt_bp_random-") and len(mid.split("-")[-1]) == 12
    assert model_id(path) == mid


def test_half_precision_file_is_smaller_and_close(tmp_path, reference_model):
    """A float16 file is about half the size and its generator output stays close to float32."""
    full = save_model(reference_model, tmp_path / "f32.safetensors")
    half = save_model(reference_model, tmp_path / "f16.safetensors", half=True)
    assert half.stat().st_size < 0.55 * full.stat().st_size
    model = load_model(half)
    assert next(model.parameters()).dtype == torch.float32
    mel = torch.from_numpy(np.load(REFERENCE / "mel_clip0.npy"))
    with torch.no_grad():
        out = model.generator(mel, model.template_table()[:1]).numpy()
    expected = np.load(REFERENCE / "expected_gen_clip0_row0.npy")
    assert np.abs(out - expected).max() / np.abs(expected).max() < 1e-2


def test_saving_is_atomic_and_leaves_no_temp_files(tmp_path, reference_model):
    """An existing file is replaced whole and no temporary file stays behind."""
    path = tmp_path / "m.safetensors"
    path.write_bytes(b"old")
    save_model(reference_model, path)
    assert read_header(path).config.name == "sdt_bp_random"
    assert [p.name for p in tmp_path.iterdir()] == ["m.safetensors"]


def _write_safetensors(path, metadata: dict[str, str]) -> None:
    header = json.dumps({"__metadata__": metadata, "x": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]}})
    raw = header.encode()
    path.write_bytes(struct.pack("<Q", len(raw)) + raw + b"\0\0\0\0")


def test_foreign_and_broken_files_are_refused(tmp_path):
    """Missing, non-safetensors, foreign, future-version and bad-config files raise CheckpointError."""
    with pytest.raises(CheckpointError, match="not found"):
        load_model(tmp_path / "none.safetensors")
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x00" * 3)
    with pytest.raises(CheckpointError, match="not an sdt-gestures model"):
        load_model(junk)
    foreign = tmp_path / "foreign.safetensors"
    _write_safetensors(foreign, {"format": "pt"})
    with pytest.raises(CheckpointError, match="not an sdt-gestures model"):
        load_model(foreign)
    future = tmp_path / "future.safetensors"
    _write_safetensors(future, {"format": "sdt-gestures-model", "format_version": "99", "config": "{}"})
    with pytest.raises(CheckpointError, match="version 99"):
        load_model(future)
    typo = tmp_path / "typo.safetensors"
    _write_safetensors(typo, {"format": "sdt-gestures-model", "format_version": "1",
                              "config": json.dumps({"nmae": "x"})})
    with pytest.raises(CheckpointError, match="unknown config key"):
        load_model(typo)
    wrong = tmp_path / "wrong.safetensors"
    _write_safetensors(wrong, {"format": "sdt-gestures-model", "format_version": "1",
                               "config": json.dumps(ModelConfig().to_dict())})
    with pytest.raises(CheckpointError, match="do not fit"):
        load_model(wrong)
    with pytest.raises(CheckpointError, match="import-reference"):
        load_model(REFERENCE / "sdt_bp_random.pth")


def test_load_any_reads_both_formats(tmp_path, reference_model):
    """load_any takes our files and reference .pth files alike."""
    ours = save_model(reference_model, tmp_path / "m.safetensors")
    assert load_any(ours).num_templates == load_any(REFERENCE / "sdt_bp_random.pth").num_templates == 8


def test_config_rejects_unknown_nested_keys():
    """A typo inside a nested config section names the section and the known keys."""
    d = ModelConfig().to_dict()
    d["generator"]["chanels"] = 3
    with pytest.raises(ConfigError, match=r"'generator'.*chanels"):
        ModelConfig.from_dict(d)
