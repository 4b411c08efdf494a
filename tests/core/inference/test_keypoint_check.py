"""Broken models whose files are intact: their takes are refused before anything is written.

Both models are the shipped default model with its head's weights changed: once the float32 bits read as int32
(issue 10's probe, keypoints up to 9e10 px), once weights so large that the output overflows to infinity.
"""

from __future__ import annotations

import re

import pytest
import torch

from sdt_core.cli.commands import main
from sdt_core.data import DEFAULT_MODEL
from sdt_core.formats.checkpoint import load_model, save_model
from sdt_core.inference.keypoint_check import MAX_EXTENT_MULTIPLE, speaker_extent
from tests.conftest import SPEECH

OGG = SPEECH / "rhubarb" / "en_male_electricity.ogg"


def _as_int32(weight: torch.Tensor) -> torch.Tensor:
    return weight.view(torch.int32).float()  # the same bits read as integers: values near 1e9


def _overflowing(weight: torch.Tensor) -> torch.Tensor:
    return torch.full_like(weight, 3e38)


@pytest.mark.parametrize(("change", "message"), [
    (_as_int32, r"generated keypoints [\d.e+]+ units from the neck, more than 10 times the speaker's extent"),
    (_overflowing, "generated [0-9]+ non-finite keypoint values"),
])
def test_a_broken_model_writes_no_take(tmp_path, capsys, change, message):
    """`sdt generate` with such a model exits 2 with one line naming the model, and writes no take."""
    model = load_model(DEFAULT_MODEL)
    with torch.no_grad():
        model.generator.head.out.weight.copy_(change(model.generator.head.out.weight))
    broken = save_model(model, tmp_path / "broken.safetensors")
    out = tmp_path / "take.npz"
    assert main(["generate", str(OGG), "-m", str(broken), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "the take is refused" in err
    assert re.search(message, err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.safetensors"]


def test_the_numpy_engine_refuses_the_same_takes(tmp_path):
    """Blender's torch-free path checks its takes too: the I32-read model's take is refused there as well."""
    from sdt_core.errors import KeypointError
    from sdt_core.numpy_engine.model import load_model as load_numpy
    from sdt_core.numpy_engine.take import generate_take as generate_numpy

    model = load_model(DEFAULT_MODEL)
    with torch.no_grad():
        model.generator.head.out.weight.copy_(_as_int32(model.generator.head.out.weight))
    broken = load_numpy(save_model(model, tmp_path / "broken.safetensors"))
    with pytest.raises(KeypointError, match="more than 10 times the speaker's extent"):
        generate_numpy(broken, OGG, seed=0)


def test_the_shipped_model_stays_well_inside_the_bound():
    """The shipped model on real speech reaches about the speaker's extent (~300 px), far below the bound."""
    from sdt_core.inference.generate_file import generate_take

    model = load_model(DEFAULT_MODEL)
    extent = speaker_extent(model.speaker)
    reach = abs(generate_take(model, OGG, seed=0).keypoints).max()
    assert 200 < extent < 500 and reach < 2 * extent < MAX_EXTENT_MULTIPLE * extent
