"""Paths of the renderer tests: the fixture video and its keypoints as `sdt prepare-video` wrote them."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tests.conftest import FIXTURES

VIDEO = FIXTURES / "pose" / "test_video.mp4"
PREPARED = Path(__file__).parent / "data" / "test_video.npz"  # see data/README.md


@pytest.fixture(autouse=True)
def one_torch_thread():
    """The renderer tests run torch on one thread: on a shared, busy 2-core machine two OpenMP threads spin-wait
    for each other and run several times slower (docs/preview.md §5); the previous setting is restored after."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
