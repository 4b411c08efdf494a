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


def test_the_shipped_speaker_reaches_a_few_hundred_pixels():
    """The extent the check scales with: the shipped speaker's points reach ~300 px from the neck."""
    extent = speaker_extent(load_model(DEFAULT_MODEL).speaker)
    assert 200 < extent < 500 and MAX_EXTENT_MULTIPLE == 10
