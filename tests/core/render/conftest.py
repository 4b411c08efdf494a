"""Shared data of the render tests: the fixture video, its keypoints as `sdt prepare-video` wrote them, takes."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from tests.conftest import FIXTURES, SPEECH

VIDEO = FIXTURES / "pose" / "test_video.mp4"
PREPARED = Path(__file__).parent / "data" / "test_video.npz"  # see data/README.md
ARCTIC = SPEECH / "arctic" / "arctic_a0007.wav"  # 4.0 s at 16 kHz
OGG = SPEECH / "rhubarb" / "en_male_electricity.ogg"  # 1.07 s, 44.1 kHz


@pytest.fixture(scope="session")
def takes(tmp_path_factory):
    """Takes of the shipped default model, saved beside copies of their speech as `sdt generate` does:
    talk.wav (one take), short.ogg (two, other templates)."""
    from sdt_core.data import DEFAULT_MODEL
    from sdt_core.formats.checkpoint import load_model
    from sdt_core.formats.take_file import save_take
    from sdt_core.inference.generate_file import generate_take
    from sdt_core.inference.template_choice import TemplateChoice

    model = load_model(DEFAULT_MODEL)

    folder = tmp_path_factory.mktemp("takes")
    talk, short = shutil.copy(ARCTIC, folder / "talk.wav"), shutil.copy(OGG, folder / "short.ogg")
    paths = {}
    for name, speech, template in (("talk", talk, "row:1"), ("a", short, "row:1"), ("b", short, "row:5")):
        take = generate_take(model, speech, template=TemplateChoice.parse(template), seed=3)
        paths[name] = save_take(take, folder / f"{name}.take.npz")
    return paths


@pytest.fixture(scope="session")
def photo(tmp_path_factory):
    """The fixture video's first frame as a jpg (540 x 720): the photo the warp preview animates."""
    import cv2

    cap = cv2.VideoCapture(str(VIDEO))
    ok, frame = cap.read()
    cap.release()
    assert ok
    path = tmp_path_factory.mktemp("photo") / "person.jpg"
    assert cv2.imwrite(str(path), frame)
    return path


@pytest.fixture(autouse=True)
def one_torch_thread():
    """The renderer tests run torch on one thread: on a shared, busy 2-core machine two OpenMP threads spin-wait
    for each other and run several times slower (docs/preview.md §5); the previous setting is restored after."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
