"""The photo's keypoints by MediaPipe Holistic (in .venv-pose: scripts/test.sh runs this file there)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from sdt_core.cli.commands import main
from sdt_core.render.photo_source import photo_keypoints
from sdt_core.render.pose_layout import from_openpose137
from tests.core.render.conftest import PREPARED

pytest.importorskip("mediapipe", reason="MediaPipe lives in .venv-pose (bash scripts/pose_env.sh)")


def test_the_photos_keypoints_match_the_prepared_videos(photo):
    """On the video's first frame, Holistic in still-image mode finds what prepare-video found in frame 0."""
    points, valid = from_openpose137(photo_keypoints(cv2.imread(str(photo)), photo))
    with np.load(PREPARED) as z:
        ref, ref_valid = from_openpose137(z["pose"][0])
    assert (valid[:80] == ref_valid[:80]).all() and valid[[0, 1, 2, 5]].all()
    assert np.abs(points[:80] - ref[:80])[valid[:80]].max() < 6  # px, body and face (jpg, no tracking)


def test_preview_from_a_photo_alone(takes, photo, tmp_path, capsys):
    """No --source-keypoints: they come from the photo; the video is written."""
    out = tmp_path / "talk.mp4"
    assert main(["preview", str(takes["a"]), "--renderer", "warp", "--source", str(photo), "-o", str(out),
                 "-q"]) == 0
    assert json.loads(capsys.readouterr().out)["frames"] == 15 and out.stat().st_size > 0


@pytest.mark.parametrize(("crop", "message"), [
    ((slice(0, 150), slice(None)), "no person found"),  # the ceiling and the lights above the head
    ((slice(60, 330), slice(130, 430)), "shows a face but not both shoulders"),  # the head alone
])
def test_a_photo_without_an_upper_body_fails_clearly(takes, photo, tmp_path, capsys, crop, message):
    """Parts of the real frame: no person, or a face only. Exit 2, the reason, no video."""
    part = tmp_path / "part.png"
    cv2.imwrite(str(part), cv2.imread(str(photo))[crop])
    out = tmp_path / "talk.mp4"
    assert main(["preview", str(takes["a"]), "--renderer", "warp", "--source", str(part), "-o", str(out),
                 "-q"]) == 2
    err = capsys.readouterr().err
    assert "part.png" in err and message in err
    assert not out.exists()
