"""Video -> raw video with the real MediaPipe Holistic (sdt_core.video.extract), on the fixture video.

Needs mediapipe, which lives in its own environment: ``bash scripts/pose_env.sh`` then
``.venv-pose/bin/python -m pytest tests/core/video/test_extract.py tests/core/video/test_mapping.py -q``.
Skipped elsewhere.

The video (``shared/fixtures/pose/test_video.mp4``: 540 × 720, 58 frames at 29.92 fps, no audio track) shows an
identifiable signer: it is used here only, never in docs or images. Its speech is a real recording instead, CMU
ARCTIC ``arctic_a0007.wav`` cropped to the video's 1.94 s (the video has none; the words do not match, which no test
looks at). The output is cross-checked against the OpenPose recording ``openpose.pose`` for the layout conventions.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import soundfile as sf

try:
    from sdt_core.video.holistic import HolisticEstimator, import_mediapipe

    import_mediapipe()
except ImportError:  # MediaPipeUnavailable is an ImportError
    pytest.skip("mediapipe not installed: run scripts/pose_env.sh", allow_module_level=True)

from sdt_core.dataset.prepare import DropReason, PrepareConfig, classify_frames, load_raw_video
from sdt_core.errors import DataError
from sdt_core.video import extract
from sdt_core.video.mapping import FACE68_FROM_MESH, HolisticLandmarks, read_pose_file
from tests.conftest import FIXTURES, SPEECH
from tests.core.video.test_mapping import (
    GROUPS,
    face_conventions,
    normalise_face,
    openpose_faces,
    procrustes_residuals,
)

VIDEO = FIXTURES / "pose" / "test_video.mp4"
WIDTH, HEIGHT, SOURCE_FRAMES, SOURCE_FPS = 540, 720, 58, 359 / 12
ARCTIC = SPEECH / "arctic" / "arctic_a0007.wav"


class Recording:
    """Wraps the real estimator and keeps what it returned, z included, for checks on the raw mesh."""

    def __init__(self, inner: HolisticEstimator) -> None:
        self.inner, self.landmarks = inner, []

    def process(self, rgb: np.ndarray) -> HolisticLandmarks:
        lm = self.inner.process(rgb)
        self.landmarks.append(lm)
        return lm

    def close(self) -> None:
        self.inner.close()


@pytest.fixture(scope="module")
def speech(tmp_path_factory):
    """The ARCTIC utterance cropped to the video's length (1.94 s of 4 s)."""
    audio, rate = sf.read(ARCTIC, dtype="float32")
    path = tmp_path_factory.mktemp("speech") / "speech.wav"
    sf.write(path, audio[: round(rate * SOURCE_FRAMES / SOURCE_FPS)], rate)
    return path


@pytest.fixture(scope="module")
def extracted(tmp_path_factory, speech):
    raw = tmp_path_factory.mktemp("raw")
    rec = Recording(HolisticEstimator(model_complexity=1))
    try:
        report = extract.extract_raw_video(VIDEO, raw, audio=speech, estimator=rec)
    finally:
        rec.close()
    with np.load(raw / "test_video.npz") as z:
        arrays = {k: z[k] for k in z.files}
    pose = arrays["pose"].astype(np.float64)  # (N, 3, 137)
    return {"raw": raw, "report": report, "arrays": arrays, "xy": np.swapaxes(pose[:, :2], 1, 2),
            "conf": pose[:, 2], "landmarks": rec.landmarks}


def shoulder_width(xy: np.ndarray) -> np.ndarray:
    return np.linalg.norm(xy[:, 2] - xy[:, 5], axis=1)


def test_frame_counts_and_resampling(extracted):
    report, arrays = extracted["report"], extracted["arrays"]
    assert report.frames_decoded == SOURCE_FRAMES
    assert report.source_fps == pytest.approx(SOURCE_FPS)
    assert abs(report.frames_written - 29) <= 1 and report.fps == 15.0
    assert (report.width, report.height) == (WIDTH, HEIGHT)
    expected = extract.resample_times(np.arange(SOURCE_FRAMES) / SOURCE_FPS, 15, 1 / SOURCE_FPS)
    np.testing.assert_array_equal(arrays["source_frame"], expected)
    assert len(extracted["landmarks"]) == len(set(expected.tolist()))  # each chosen frame estimated once
    assert float(arrays["fps"]) == 15.0 and arrays["pose"].shape == (report.frames_written, 3, 137)


def test_pose_and_face_in_every_frame(extracted):
    report = extracted["report"]
    n = report.frames_written
    assert report.detected["pose"] == n and report.detected["face"] == n and report.frames_missing == 0
    assert not extracted["arrays"]["frames_missing"].any()
    assert all(lm.face is not None and len(lm.face) == 478 for lm in extracted["landmarks"])  # refined mesh
    rates = report.detection_rates
    assert rates["pose"] == rates["face"] == 1.0
    assert 0 <= rates["left_hand"] <= 1 and 0 < rates["right_hand"] < 1  # the right hand moves in and out of view
    saved = json.loads((extracted["raw"] / "test_video.extract.json").read_text())
    assert saved["detection_rates"] == {k: round(v, 4) for k, v in rates.items()}


def test_body_points_inside_the_frame(extracted):
    xy, conf = extracted["xy"], extracted["conf"]
    seen = conf[:, :25] > 0
    assert (seen[:, [0, 1, 2, 5, 15, 16, 17, 18]]).all()  # nose, neck, shoulders, eyes, ears
    x, y = xy[:, :25, 0], xy[:, :25, 1]
    assert ((x[seen] >= 0) & (x[seen] < WIDTH) & (y[seen] >= 0) & (y[seen] < HEIGHT)).all()
    assert (xy[:, :25][~seen] == 0).all() and (conf[:, :25][~seen] == 0).all()
    np.testing.assert_allclose(xy[:, 1], (xy[:, 2] + xy[:, 5]) / 2, rtol=1e-5)  # neck between the shoulders


def test_sides_are_the_persons_own(extracted):
    """The person's right shoulder, eye and ear are on the image's left (smaller x), as OpenPose has them."""
    xy = extracted["xy"]
    for right, left in ((2, 5), (15, 16), (17, 18)):
        assert (xy[:, right, 0] < xy[:, left, 0]).all(), (right, left)
    op = read_pose_file(FIXTURES / "pose" / "openpose.pose").data[:, 0]
    assert (op[:, 2, 0] < op[:, 5, 0]).all() and (op[:, 15, 0] < op[:, 16, 0]).all()


def test_face_inside_the_head_region(extracted):
    xy, conf = extracted["xy"], extracted["conf"]
    face, nose, neck, width = xy[:, 25:95], xy[:, 0], xy[:, 1], shoulder_width(xy)
    assert (conf[:, 25:95] == 1).all()
    off = np.abs(face - nose[:, None]) / width[:, None, None]
    assert (off.max(axis=(1, 2)) < 0.8).all()  # within the head, not somewhere else in the picture
    assert (face[..., 1].max(axis=1) < neck[:, 1]).all()  # above the shoulder line
    assert (np.linalg.norm(face[:, 30] - nose, axis=1) / width < 0.2).all()  # face nose tip ~ body nose
    for pupil, eye in ((68, 15), (69, 16)):
        assert (np.linalg.norm(face[:, pupil] - xy[:, eye], axis=1) / width < 0.15).all()


def test_face_conventions_on_the_full_mesh(extracted):
    """Every layout fact of the face, the nose included, holds on the real 478-point mesh, as on OpenPose's."""
    faces = extracted["xy"][:, 25:95]
    for fact, holds in face_conventions(faces, lip_tolerance=0.02).items():
        assert holds.all(), f"{fact!r} fails in {np.count_nonzero(~holds)} of {len(holds)} frames"
    for fact, holds in face_conventions(openpose_faces()).items():
        assert holds.mean() >= (0.9 if fact == "jaw runs down to the chin" else 1.0), fact


def test_face_matches_the_openpose_face_shape_nose_included(extracted):
    openpose = normalise_face(openpose_faces()).mean(axis=0)
    ours = normalise_face(extracted["xy"][:, 25:95]).mean(axis=0)
    res = procrustes_residuals(ours, openpose)
    for group, points in {**GROUPS, "nose": range(27, 36)}.items():
        r = res[list(points)]
        assert np.mean(r) < 0.15 and np.max(r) < 0.25, f"{group}: {np.round(r, 3)}"  # eye-corner distances


def test_nose_tip_and_pupils_on_the_raw_mesh(extracted):
    """Face point 30 is the nose tip (the mesh point nearest the camera); the pupils are the iris centres."""
    meshes = [lm.face for lm in extracted["landmarks"]]
    for mesh in meshes:
        px = mesh[:, :2] * [WIDTH, HEIGHT]
        eyes = np.linalg.norm(px[263] - px[33])
        tip = px[np.argmin(mesh[:468, 2])]
        assert np.linalg.norm(px[FACE68_FROM_MESH[30]] - tip) < 0.12 * eyes
        for iris, corners in ((468, (33, 133)), (473, (362, 263))):
            lo, hi = sorted(px[list(corners), 0])
            assert lo < px[iris, 0] < hi
    np.testing.assert_allclose(extracted["xy"][0, 25 + 68], meshes[0][468, :2] * [WIDTH, HEIGHT], rtol=1e-5)


def test_hands_hang_at_their_wrists(extracted):
    """Hand point 0 is the wrist: the detected right hand's root is at the body's right wrist, as in OpenPose."""
    xy, conf = extracted["xy"], extracted["conf"]
    for offset in (95, 116):
        found = conf[:, offset : offset + 21]
        assert ((found == 1) | (found == 0)).all() and (found == found[:, :1]).all()  # whole hands, confidence 1
        assert (xy[:, offset : offset + 21][found == 0] == 0).all()
    right = (conf[:, 116] == 1) & (conf[:, 4] > 0)
    assert right.sum() >= 3
    width = shoulder_width(xy)[right]
    to_right = np.linalg.norm(xy[right, 116] - xy[right, 4], axis=1) / width
    to_left = np.linalg.norm(xy[right, 116] - xy[right, 7], axis=1) / width
    assert np.median(to_right) < 0.3 and (to_right < to_left).all()
    op = read_pose_file(FIXTURES / "pose" / "openpose.pose")
    pts, c = op.data[:, 0].astype(np.float64), op.confidence[:, 0]
    for hand, wrist in ((116, 4), (95, 7)):
        ok = c[:, hand] > 0
        d = np.linalg.norm(pts[ok, hand] - pts[ok, wrist], axis=1) / shoulder_width(pts[ok])
        assert np.median(d) < 0.3, (hand, np.median(d))


def test_prepare_reads_the_output(extracted, speech):
    raw, arrays = extracted["raw"], extracted["arrays"]
    video = load_raw_video("test_video", raw / "test_video.npz", raw / "test_video.wav")
    assert len(video.pose) == extracted["report"].frames_written and not video.no_person.any()
    reasons = classify_frames(video.pose, video.no_person, PrepareConfig())
    both = arrays["detected"][:, 2] & arrays["detected"][:, 3]
    # a frame survives only with both hands (the signer's left hand is mostly out of view)
    assert (reasons[~both] == DropReason.UNDETECTED).all()
    assert ((reasons == DropReason.KEPT) <= both).all()
    info = sf.info(str(raw / "test_video.wav"))
    assert (info.samplerate, info.channels) == (16000, 1)
    assert info.frames == pytest.approx(16000 * sf.info(str(speech)).duration, abs=2)
    assert extracted["report"].audio_seconds == pytest.approx(SOURCE_FRAMES / SOURCE_FPS, abs=1e-3)


def test_command_line(tmp_path, speech, capsys):
    code = extract.main([str(VIDEO), "--raw", str(tmp_path), "--audio", str(speech), "--id", "clip", "-q"])
    assert code == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["frames"] == 29 and out["fps"] == 15.0 and out["detection_rates"]["face"] == 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.extract.json", "clip.npz", "clip.wav"]
    report = json.loads((tmp_path / "clip.extract.json").read_text())
    assert report["estimator"].startswith("mediapipe 0.10.21 Holistic, model_complexity=1")


def test_no_audio_track_and_no_audio_file(tmp_path):
    with pytest.raises(DataError, match="--audio"):
        extract.extract_raw_video(VIDEO, tmp_path)
    assert not list(tmp_path.iterdir())


def _video_with_audio(path, seconds: float = 2.0, fps: int = 25, rate: int = 44100):
    """A small video of flat grey frames (no person) with a stereo 440 Hz track, written with PyAV."""
    av = pytest.importorskip("av", reason="PyAV not installed: the video-track audio path is not tested")
    n = round(seconds * fps)
    t = np.arange(round(seconds * rate)) / rate
    tone = (0.3 * np.sin(2 * np.pi * 440 * t) * 32767).astype(np.int16)
    with av.open(str(path), "w") as out:
        v = out.add_stream("ffv1", rate=fps)
        v.width, v.height, v.pix_fmt = 96, 64, "yuv420p"
        a = out.add_stream("pcm_s16le", rate=rate)
        a.layout = "stereo"
        for i in range(n):
            frame = av.VideoFrame.from_ndarray(np.full((64, 96, 3), 100 + i, np.uint8), format="rgb24")
            out.mux(v.encode(frame))
        for start in range(0, len(tone), 1024):
            block = np.repeat(tone[start : start + 1024], 2)[None]  # interleaved stereo
            frame = av.AudioFrame.from_ndarray(block, format="s16", layout="stereo")
            frame.sample_rate, frame.pts = rate, start
            out.mux(a.encode(frame))
        out.mux(v.encode())
        out.mux(a.encode())
    return path, n


def test_audio_from_the_video_track_and_frames_with_no_person(tmp_path):
    video, n = _video_with_audio(tmp_path / "grey.mkv")
    report = extract.extract_raw_video(video, tmp_path / "raw")
    assert report.audio_source.startswith("the audio track")
    assert report.frames_decoded == n and report.frames_written == 30
    assert report.detected == {"pose": 0, "face": 0, "left_hand": 0, "right_hand": 0}
    with np.load(tmp_path / "raw" / "grey.npz") as z:
        assert z["frames_missing"].all() and (z["pose"] == 0).all()
    audio, rate = sf.read(tmp_path / "raw" / "grey.wav", dtype="float32")
    assert rate == 16000 and len(audio) == pytest.approx(32000, abs=16)
    assert np.abs(audio).max() == pytest.approx(0.3, abs=0.01)  # the channels averaged, not summed
    video_raw = load_raw_video("grey", tmp_path / "raw" / "grey.npz", tmp_path / "raw" / "grey.wav")
    assert video_raw.no_person.all()


def test_a_pose_model_that_cannot_be_downloaded_is_a_clear_error(monkeypatch):
    """model_complexity 0 and 2 are fetched by mediapipe on first use; offline that is an SdtError, not a trace."""
    from urllib.error import URLError

    import mediapipe as mp

    from sdt_core.errors import SdtError

    def offline(**kwargs):
        raise URLError("no network")

    monkeypatch.setattr(mp.solutions.holistic, "Holistic", offline)
    with pytest.raises(SdtError, match="only model_complexity=1 works offline"):
        HolisticEstimator(model_complexity=2)
