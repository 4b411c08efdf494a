"""Photo in, speech in, video out: `sdt preview --renderer warp` on a real photo with its real keypoints."""

from __future__ import annotations

import itertools
import json

import av
import cv2
import numpy as np
import pytest

from sdt_core.cli.commands import main
from sdt_core.render.networks import NetworkConfig, WarpGenerator
from sdt_core.render.pose_inputs import COARSE_SPREAD
from sdt_core.render.renderer_file import RendererInfo, save_renderer
from tests.core.render.conftest import PREPARED


def _frames(path):
    with av.open(str(path)) as f:
        return [frame.to_ndarray(format="bgr24") for frame in f.decode(video=0)]


def test_photo_and_speech_make_a_talking_video(takes, photo, tmp_path, capsys):
    """The coarse warp at the photo's size, one frame per take frame, with the speech; the person moves with the
    take while the picture's far corner stays the photo."""
    out = tmp_path / "talk.mp4"
    assert main(["preview", str(takes["a"]), "--renderer", "warp", "--source", str(photo), "--source-keypoints",
                 str(PREPARED), "-o", str(out), "-q"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["renderer"] == "warp" and summary["size"] == [720, 540] and summary["frames"] == 15
    frames = _frames(out)
    with av.open(str(out)) as f:
        assert f.streams.audio[0].codec_context.name == "aac"
    picture = cv2.imread(str(photo)).astype(int)
    assert len(frames) == 15 and frames[0].shape == (720, 540, 3)
    for frame in frames:  # the ceiling in the top left corner is far from every limb
        assert np.abs(frame[:60, :120].astype(int) - picture[:60, :120]).mean() < 4
    motion = [np.abs(a.astype(int) - b.astype(int)).mean() for a, b in itertools.pairwise(frames)]
    assert max(motion) > 0.3  # the head moves with the take


def test_a_trained_renderer_draws_on_its_canvas(takes, photo, tmp_path, capsys):
    """With --weights the photo is framed on the renderer's canvas (here 128 x 96) and enlarged for the video."""
    weights = save_renderer(WarpGenerator(NetworkConfig(ngf=4, max_channels=8)).eval(),
                            RendererInfo(NetworkConfig(ngf=4, max_channels=8), (128, 96), COARSE_SPREAD),
                            tmp_path / "r.safetensors")
    out = tmp_path / "talk.mp4"
    assert main(["preview", str(takes["a"]), "--renderer", "warp", "--source", str(photo), "--source-keypoints",
                 str(PREPARED), "--weights", str(weights), "--no-audio", "-o", str(out), "-q"]) == 0
    assert json.loads(capsys.readouterr().out)["size"] == [512, 384]
    assert len(_frames(out)) == 15


def _keypoints(tmp_path, name, change):
    with np.load(PREPARED) as z:
        pose = z["pose"][0].copy()
    change(pose)
    path = tmp_path / name
    np.savez(path, pose=pose)
    return path


def _no_shoulders(pose):
    pose[:, 1:8] = 0  # neck, shoulders, elbows, wrists undetected: a face only


@pytest.mark.parametrize(("case", "message"), [
    ("no mediapipe", "run scripts/pose_env.sh"),
    ("unreadable photo", "not a readable image"),
    ("face only", "shows a face but not both shoulders"),
    ("no person", "no person found"),
    ("no photo", "--renderer warp needs --source"),
])
def test_bad_photo_inputs_fail_clearly_and_write_nothing(takes, photo, tmp_path, capsys, case, message):
    """Each: exit 2 with a one-line reason naming the file, and no video (nor a temp file) left behind."""
    source, extra = str(photo), ["--source-keypoints", str(PREPARED)]
    if case == "no mediapipe":  # the main environment has no MediaPipe (it lives in .venv-pose)
        pytest.importorskip("cv2")
        extra = []
        try:
            import mediapipe  # noqa: F401
        except ImportError:
            pass
        else:
            pytest.skip("this environment has MediaPipe: the photo's keypoints would be found")
    elif case == "unreadable photo":
        (tmp_path / "photo.jpg").write_text("not a picture")
        source = str(tmp_path / "photo.jpg")
    elif case == "face only":
        extra = ["--source-keypoints", str(_keypoints(tmp_path, "face.npz", _no_shoulders))]
    elif case == "no person":
        extra = ["--source-keypoints", str(_keypoints(tmp_path, "nobody.npz", lambda p: p.fill(0)))]
    args = ["preview", str(takes["a"]), "--renderer", "warp", "--source", source, *extra]
    if case == "no photo":
        args = ["preview", str(takes["a"]), "--renderer", "warp"]
    out = tmp_path / "talk.mp4"
    assert main([*args, "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.suffix == ".mp4" or p.name.startswith(".")]


def test_the_workers_preview_request_draws_the_photo(takes, photo, tmp_path):
    """The add-on's path: a PreviewRequest with the photo and its keypoints file, handled as the worker does."""
    from sdt_core.worker.handlers import handle
    from sdt_core.worker.protocol import PreviewRequest

    out = tmp_path / "talk.mp4"
    stages = []
    request = PreviewRequest(take=str(takes["a"]), output=str(out), renderer="warp", source=str(photo),
                             source_keypoints=str(PREPARED))
    assert handle(request, lambda stage, done, total: stages.append((stage, done, total))) == out
    assert len(_frames(out)) == 15
    assert stages[-1] == ("rendering", 15, 15)
