"""sdt_core/inference/generate_file.py: the one pipeline (model -> template -> generate -> model id -> take file),
the model cache of the warm worker, and frame and sample rates taken from the model's config."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH
from sdt_core.formats.checkpoint import load_model, model_id, save_model
from sdt_core.formats.take_file import load_take
from sdt_core.inference.generate_file import ModelCache, generate_file, generate_take
from sdt_core.inference.template_choice import TemplateChoice
from sdt_core.inference.template_drift import DEFAULT_EASE_S, DEFAULT_HOLD_S
from sdt_core.models.config import AudioConfig, GeneratorConfig, ModelConfig
from sdt_core.models.sdt import SDTModel
from tests.conftest import SPEECH

ARCTIC = SPEECH / "arctic" / "arctic_a0007.wav"  # 4.0 s at 16 kHz


def test_generate_file_is_load_generate_and_save(tmp_path):
    """The file holds what generate_take makes from the same model, with the model file's id; stages reported."""
    stages = []
    made = generate_file(ARCTIC, tmp_path / "take.npz", template=TemplateChoice("row", row=2), seed=4,
                         progress=lambda stage, done, total: stages.append((stage, done, total)))
    assert made.path == tmp_path / "take.npz" and made.model.path == DEFAULT_MODEL
    assert made.model.model_id == model_id(DEFAULT_MODEL) == made.take.model_id == load_take(made.path).model_id
    direct = generate_take(load_model(DEFAULT_MODEL), ARCTIC, template=TemplateChoice("row", row=2), seed=4)
    np.testing.assert_array_equal(load_take(made.path).keypoints, direct.keypoints)
    assert stages[0] == ("loading model", 0, 1)
    assert stages[-1] == ("generating", 60, 60) and {s for s, _, _ in stages} == {"loading model", "generating"}


def test_json_by_format_or_suffix(tmp_path):
    made = generate_file(ARCTIC, tmp_path / "take.json", seed=1)
    assert made.path.read_text().startswith("{")
    info = made.take.template_info  # the default take drifts: its rows and changes are kept
    assert load_take(made.path).template_info == {"spec": "drift", "seed": 1, "rows": info["rows"],
                                                  "changes_s": info["changes_s"], "hold_s": DEFAULT_HOLD_S,
                                                  "ease_s": DEFAULT_EASE_S,
                                                  "drawn_from": "1195 of 3585 rows"}  # the livelier third


def test_the_cache_loads_and_hashes_a_model_file_once_while_it_is_unchanged(tmp_path):
    """The warm worker's cache: the same loaded model (and id) for the same file; a changed file is loaded again."""
    model = tmp_path / "model.safetensors"
    model.write_bytes(DEFAULT_MODEL.read_bytes())
    cache = ModelCache()
    first = cache.get(model)
    assert cache.get(model) is first
    assert first.model_id == model_id(model)
    stat = model.stat()
    os.utime(model, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))  # the file changed
    second = cache.get(model)
    assert second is not first and cache.get(model) is second
    assert cache.get(None).path == DEFAULT_MODEL  # the default model beside it; the oldest entry goes
    assert cache.get(model) is second and cache.get(None) is cache.get(DEFAULT_MODEL)


def test_a_missing_model_file_is_named(tmp_path):
    from sdt_core.errors import CheckpointError

    with pytest.raises(CheckpointError, match=r"missing\.safetensors"):
        ModelCache().get(tmp_path / "missing.safetensors")


def _tiny_model(audio: AudioConfig) -> SDTModel:
    torch.manual_seed(0)
    return SDTModel(ModelConfig(name="tiny", num_templates=3, audio=audio,
                                generator=GeneratorConfig(template_dim=4, channels=16)))


@pytest.mark.parametrize("audio", [AudioConfig(fps=30),
                                   AudioConfig(sample_rate=8000, n_fft=256, win_length=200, hop_length=80,
                                               f_max=3800.0)],
                         ids=["30fps", "8kHz"])
def test_frame_and_sample_rates_come_from_the_models_config(tmp_path, audio):
    """A model at 30 fps makes 30 frames a second; one that hears 8 kHz gets its audio at 8 kHz (4 s of speech)."""
    path = save_model(_tiny_model(audio), tmp_path / "tiny.safetensors")
    take = generate_file(ARCTIC, tmp_path / "take.npz", model=path, seed=0).take
    assert take.fps == audio.fps
    assert take.num_frames == 4 * audio.fps
    long = generate_file(DEMO_SPEECH, tmp_path / "long.npz", model=path, seed=0).take  # 12 s: several windows
    assert long.num_frames == 12 * audio.fps
