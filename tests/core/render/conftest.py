"""Paths of the renderer tests: the fixture video and its keypoints as `sdt prepare-video` wrote them."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import FIXTURES

VIDEO = FIXTURES / "pose" / "test_video.mp4"
PREPARED = Path(__file__).parent / "data" / "test_video.npz"  # see data/README.md
