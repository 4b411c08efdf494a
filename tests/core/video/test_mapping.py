"""MediaPipe -> OpenPose-137 mapping (sdt_core.video.mapping) and the extraction pipeline without mediapipe.

Runs in the main environment. Real data: the MediaPipe Holistic recordings ``mediapipe.pose`` / ``mediapipe_long.pose``
(128 of the 468 face-mesh points, 8 pose points, hands) and the OpenPose recording ``openpose.pose`` of
``shared/fixtures/pose`` (README §2). The face table is checked on the real meshes for the points present; the nose
(27-35) is not in the reduced mesh and is checked on a full mesh in ``test_video_extract.py``. The pipeline tests
(``extract_raw_video``) run on a synthetic, lossless video whose frames carry their own index, with an estimator
that replays the MediaPipe recording instead of running MediaPipe.
"""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sdt_core.audio.decode import load_audio
from sdt_core.dataset.prepare import DropReason, PrepareConfig, classify_frames, load_raw_video, prepare_speaker
from sdt_core.errors import DataError, KeypointError
from sdt_core.keypoints import FROM_137, NUM_OPENPOSE_POINTS
from sdt_core.video import extract, holistic, mapping
from sdt_core.video.mapping import (
    BODY25_FROM_POSE33,
    FACE68_FROM_MESH,
    HolisticLandmarks,
    body25_from_pose33,
    face70_from_mesh,
    read_pose_file,
    to_openpose137,
)
from tests.conftest import FIXTURES, REPO

POSE_DIR = FIXTURES / "pose"
HEADERS = json.loads((POSE_DIR / "pose_headers.json").read_text())
MEDIAPIPE_FILES = ("mediapipe.pose", "mediapipe_long.pose")
NOSE_70 = tuple(range(27, 36))  # not in the reduced mesh of the .pose recordings
GROUPS = {"jaw": range(0, 17), "brows": range(17, 27), "eyes": range(36, 48), "outer lips": range(48, 60),
          "inner lips": range(60, 68), "pupils": range(68, 70)}
# dlib/OpenPose face-70 mirrored left <-> right (a negative control: the person's sides swapped).
MIRROR_70 = (list(range(16, -1, -1)) + list(range(26, 16, -1)) + list(range(27, 31)) + list(range(35, 30, -1))
             + [45, 44, 43, 42, 47, 46, 39, 38, 37, 36, 41, 40] + [54, 53, 52, 51, 50, 49, 48, 59, 58, 57, 56, 55]
             + [64, 63, 62, 61, 60, 67, 66, 65] + [69, 68])


# --- helpers shared with test_video_extract.py -------------------------------------------------------------------


def face_conventions(face: np.ndarray, lip_tolerance: float = 0.0) -> dict[str, np.ndarray]:
    """Per-frame layout facts of face-70 points ``(N, 70, 2)`` (image x right, y down; the person faces the camera).

    The same facts hold for OpenPose's own faces and for our mapping: they pin down the convention (the person's
    right side at the image's left, jaw 0 -> 16 from image left to right, and so on). ``lip_tolerance`` is a share of
    the mouth width by which the closed inner lips 62/66 may cross (the mesh lets them).
    """
    x, y = face[..., 0], face[..., 1]
    mouth = np.abs(x[:, 54] - x[:, 48])
    with np.errstate(invalid="ignore"):
        return {
            "jaw runs down to the chin": (np.diff(y[:, 0:9], axis=1) > 0).all(axis=1),
            "jaw runs up from the chin": (np.diff(y[:, 8:17], axis=1) < 0).all(axis=1),
            "lower jaw left to right": (np.diff(x[:, 3:14], axis=1) > 0).all(axis=1),
            "jaw 0-7 left of the chin, 9-16 right": (x[:, 0:8].max(axis=1) < x[:, 8]) & (x[:, 9:17].min(axis=1)
                                                                                          > x[:, 8]),
            "eye corners 36 < 39 < 42 < 45": (x[:, 36] < x[:, 39]) & (x[:, 39] < x[:, 42]) & (x[:, 42] < x[:, 45]),
            "36/39, 42/45 are the eyes' corners": ((x[:, 36] <= x[:, 36:42].min(axis=1))
                                                   & (x[:, 39] >= x[:, 36:42].max(axis=1))
                                                   & (x[:, 42] <= x[:, 42:48].min(axis=1))
                                                   & (x[:, 45] >= x[:, 42:48].max(axis=1))),
            "upper lids above lower": ((y[:, 37] < y[:, 41]) & (y[:, 38] < y[:, 40]) & (y[:, 43] < y[:, 47])
                                       & (y[:, 44] < y[:, 46])),
            "brows above the eyes": ((y[:, 17:22].max(axis=1) < y[:, 36:42].min(axis=1))
                                     & (y[:, 22:27].max(axis=1) < y[:, 42:48].min(axis=1))),
            "brows 17 -> 26 left to right": (np.diff(x[:, 17:27], axis=1) > 0).all(axis=1),
            "48/54 are the mouth corners": ((x[:, 48] <= x[:, 48:60].min(axis=1))
                                            & (x[:, 54] >= x[:, 48:60].max(axis=1))),
            "upper lip 48 -> 54 left to right": (np.diff(x[:, 48:55], axis=1) > 0).all(axis=1),
            "lower lip 54 -> 59 right to left": (np.diff(x[:, 54:60], axis=1) < 0).all(axis=1) & (x[:, 59]
                                                                                                  > x[:, 48]),
            "outer lip 51 above 57": y[:, 51] < y[:, 57],
            "inner lip 62 above 66": y[:, 62] <= y[:, 66] + lip_tolerance * mouth,
            "inner lips inside the outer": (y[:, 51] < y[:, 62]) & (y[:, 66] < y[:, 57]),
            "inner lips 60 -> 64 left to right, 65 -> 67 back": ((np.diff(x[:, 60:65], axis=1) > 0).all(axis=1)
                                                                & (np.diff(x[:, 65:68], axis=1) < 0).all(axis=1)),
            "chin below the mouth": y[:, 8] > y[:, 57],
            "pupils between their eye's corners": ((x[:, 36] < x[:, 68]) & (x[:, 68] < x[:, 39])
                                                   & (x[:, 42] < x[:, 69]) & (x[:, 69] < x[:, 45])),
            "nose bridge 27 -> 30 downwards": (np.diff(y[:, 27:31], axis=1) > 0).all(axis=1),
            "nose base 31 -> 35 left to right": (np.diff(x[:, 31:36], axis=1) > 0).all(axis=1),
            "nose tip 30 above the base 33": y[:, 30] < y[:, 33],
            "nose bridge between the inner eye corners": ((x[:, 39] < x[:, 27:31].min(axis=1))
                                                          & (x[:, 27:31].max(axis=1) < x[:, 42])),
        }


NOSE_FACTS = ("nose bridge 27 -> 30 downwards", "nose base 31 -> 35 left to right", "nose tip 30 above the base 33",
              "nose bridge between the inner eye corners")


def normalise_face(face: np.ndarray) -> np.ndarray:
    """``(N, 70, 2)`` -> the same in units of the outer eye-corner distance, origin between them, eyes level."""
    origin = (face[:, 36] + face[:, 45]) / 2
    v = face[:, 45] - face[:, 36]
    s = np.linalg.norm(v, axis=1)
    c, si = v[:, 0] / s, v[:, 1] / s
    rot = np.stack([np.stack([c, si], -1), np.stack([-si, c], -1)], -2)
    return np.einsum("fij,fpj->fpi", rot, face - origin[:, None]) / s[:, None, None]


def procrustes_residuals(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances ``(P,)`` between ``b`` and ``a`` moved onto it by the best rotation, scale and shift (no mirror)."""
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    u, s, vt = np.linalg.svd(a.T @ b)
    d = np.sign(np.linalg.det(u @ vt))
    u[:, -1] *= d
    s[-1] *= d
    return np.linalg.norm(s.sum() / (a**2).sum() * a @ (u @ vt) - b, axis=1)


def openpose_faces() -> np.ndarray:
    """The frames of ``openpose.pose`` with all 70 face points: ``(N, 70, 2)``."""
    data, conf, _ = read_pose_file(POSE_DIR / "openpose.pose").component("face_keypoints_2d")
    return data[(conf > 0).all(axis=1)].astype(np.float64)


def mediapipe_recording(name: str) -> dict[str, np.ndarray]:
    """A MediaPipe ``.pose`` recording as full-size MediaPipe arrays in pixels, NaN where the file has no point.

    Returns ``pose`` ``(N, 33, 2)``, ``visibility`` ``(N, 33)``, ``mesh`` ``(N, 468, 2)``, ``left``/``right``
    ``(N, 21, 2)`` (NaN in frames without the hand) and ``size`` (width, height of the header).
    """
    pf = read_pose_file(POSE_DIR / name)
    n = len(pf.data)
    pose_d, pose_c, pose_comp = pf.component("POSE_LANDMARKS")
    pose, vis = np.full((n, 33, 2), np.nan), np.zeros((n, 33))
    idx = [mapping.POSE33_NAMES.index(p) for p in pose_comp.points]
    pose[:, idx], vis[:, idx] = pose_d[..., :2], pose_c
    face_d, _, face_comp = pf.component("FACE_LANDMARKS")
    mesh = np.full((n, 468, 2), np.nan)
    mesh[:, [int(p) for p in face_comp.points]] = face_d[..., :2]
    out = {"pose": pose, "visibility": vis, "mesh": mesh, "size": np.array([pf.width, pf.height])}
    for side, comp in (("left", "LEFT_HAND_LANDMARKS"), ("right", "RIGHT_HAND_LANDMARKS")):
        d, c, _ = pf.component(comp)
        hand = d[..., :2].astype(np.float64)
        hand[~(c > 0).all(axis=1)] = np.nan
        out[side] = hand
    return out


def mapped_faces(name: str) -> np.ndarray:
    """Our face-70 of a MediaPipe recording, ``(N, 70, 2)``; NaN where the reduced mesh lacks the point."""
    return np.stack([face70_from_mesh(m)[:, :2] for m in mediapipe_recording(name)["mesh"]])


# --- the .pose reader --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["openpose.pose", *MEDIAPIPE_FILES])
def test_read_pose_file_matches_the_fixture_headers(name):
    pf = read_pose_file(POSE_DIR / name)
    head = HEADERS[name]
    assert (pf.width, pf.height, pf.depth, pf.fps) == (head["width"], head["height"], head["depth"], head["fps"])
    assert list(pf.data.shape) == head["data_shape_FPKD"]
    assert list(pf.confidence.shape) == head["confidence_shape_FPK"]
    assert [c.name for c in pf.components] == [c["name"] for c in head["components"]]
    for comp, expected in zip(pf.components, head["components"], strict=True):
        assert list(comp.points) == expected["points"]
        assert [comp.start, comp.start + len(comp.points) - 1] == expected["index_range"]
        _, conf, _ = pf.component(comp.name)
        assert (conf > 0).any(axis=1).mean() == pytest.approx(expected["frac_frames_detected"], abs=1e-3)
    assert np.isfinite(pf.data).all()


def test_read_pose_file_v0_agrees_with_the_layout_tests_reader():
    from tests.core.dataset.test_layout import read_openpose_fixture

    theirs, fps = read_openpose_fixture()
    pf = read_pose_file(POSE_DIR / "openpose.pose")
    assert fps == pf.fps
    np.testing.assert_array_equal(theirs[:, :2], np.swapaxes(pf.data[:, 0], 1, 2))
    np.testing.assert_array_equal(theirs[:, 2], pf.confidence[:, 0])


def test_read_pose_file_errors(tmp_path):
    with pytest.raises(DataError, match="cannot read"):
        read_pose_file(tmp_path / "missing.pose")
    (tmp_path / "short.pose").write_bytes((POSE_DIR / "mediapipe.pose").read_bytes()[:100])
    with pytest.raises(DataError, match="truncated"):
        read_pose_file(tmp_path / "short.pose")
    with pytest.raises(DataError, match="no component"):
        read_pose_file(POSE_DIR / "mediapipe.pose").component("nope")


# --- the tables --------------------------------------------------------------------------------------------------


def test_tables_are_well_formed():
    assert len(BODY25_FROM_POSE33) == 25 and len(mapping.BODY25_NAMES) == 25
    assert [len(s) for s in BODY25_FROM_POSE33].count(0) == 2  # the small toes
    assert all(0 <= i < 33 for s in BODY25_FROM_POSE33 for i in s)
    assert len(FACE68_FROM_MESH) == 68 and len(set(FACE68_FROM_MESH)) == 68
    assert all(0 <= i < 468 for i in FACE68_FROM_MESH)
    # left/right by name: OpenPose R* <- MediaPipe RIGHT_*, L* <- LEFT_*
    for name, sources in zip(mapping.BODY25_NAMES, BODY25_FROM_POSE33, strict=True):
        src = [mapping.POSE33_NAMES[i] for i in sources]
        if name[0] == "R" and len(src) == 1:
            assert src[0].startswith("RIGHT_"), name
        if name[0] == "L" and len(src) == 1:
            assert src[0].startswith("LEFT_"), name
    assert [mapping.POSE33_NAMES[i] for i in BODY25_FROM_POSE33[1]] == ["LEFT_SHOULDER", "RIGHT_SHOULDER"]
    assert [mapping.POSE33_NAMES[i] for i in BODY25_FROM_POSE33[8]] == ["LEFT_HIP", "RIGHT_HIP"]


def test_the_reduced_mesh_holds_all_of_the_table_but_the_nose():
    present = {int(p) for p in HEADERS["mediapipe.pose"]["components"][1]["points"]}
    missing = [k for k, i in enumerate(FACE68_FROM_MESH) if i not in present]
    assert missing == list(NOSE_70)
    assert set(mapping.RIGHT_EYE_CORNERS + mapping.LEFT_EYE_CORNERS) <= present  # the pupils' fallback


# --- face geometry on real meshes --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", MEDIAPIPE_FILES)
def test_face_table_geometry_on_the_real_mesh(name):
    faces = mapped_faces(name)
    assert np.isnan(faces[:, NOSE_70]).all() and np.isfinite(np.delete(faces, NOSE_70, axis=1)).all()
    for fact, holds in face_conventions(faces).items():
        if fact not in NOSE_FACTS:
            assert holds.all(), f"{name}: {fact!r} fails in {np.count_nonzero(~holds)} of {len(holds)} frames"


def test_openpose_faces_follow_the_same_conventions():
    """The facts checked on our mapping are OpenPose's own convention: they hold on the OpenPose recording."""
    faces = openpose_faces()
    assert len(faces) > 80
    for fact, holds in face_conventions(faces).items():
        # OpenPose's two top jaw points are sometimes level; everything else holds in every frame
        assert holds.mean() >= (0.9 if fact == "jaw runs down to the chin" else 1.0), fact


def test_jaw_points_are_spaced_evenly_along_the_face_oval():
    """dlib's 17 jaw points are about evenly spaced along the contour; so are the mesh points of the table."""
    for faces in (mapped_faces("mediapipe.pose"), openpose_faces()):
        gaps = np.linalg.norm(np.diff(faces[:, 0:17], axis=1), axis=2)  # (N, 16)
        ratio = gaps / gaps.mean(axis=1, keepdims=True)
        assert ratio.min() > 0.45 and ratio.max() < 1.8


def test_mapped_face_matches_the_openpose_face_shape():
    """After the best similarity transform, our face-70 lies on OpenPose's mean face (a different person)."""
    common = [i for i in range(70) if i not in NOSE_70]
    openpose = normalise_face(openpose_faces()).mean(axis=0)[common]
    ours = normalise_face(mapped_faces("mediapipe.pose")).mean(axis=0)
    res = dict(zip(common, procrustes_residuals(ours[common], openpose), strict=True))
    for group, points in GROUPS.items():
        r = [res[i] for i in points]
        assert np.mean(r) < 0.15 and np.max(r) < 0.25, f"{group}: {np.round(r, 3)}"  # eye-corner distances
    # the negative control: the person's sides swapped cannot be aligned (no mirroring allowed)
    mirrored = procrustes_residuals(ours[MIRROR_70][common], openpose)
    assert np.mean(mirrored) > 4 * np.mean(list(res.values()))


def test_pupils_from_iris_centres_or_eye_corners():
    mesh = np.arange(478 * 2, dtype=np.float64).reshape(478, 2)
    refined = face70_from_mesh(mesh)
    np.testing.assert_array_equal(refined[68, :2], mesh[468])
    np.testing.assert_array_equal(refined[69, :2], mesh[473])
    plain = face70_from_mesh(mesh[:468])
    np.testing.assert_array_equal(plain[68, :2], mesh[[33, 133]].mean(axis=0))
    np.testing.assert_array_equal(plain[69, :2], mesh[[362, 263]].mean(axis=0))
    np.testing.assert_array_equal(refined[:68], plain[:68])
    assert (refined[:, 2] == 1).all()
    with pytest.raises(KeypointError, match="face mesh"):
        face70_from_mesh(mesh[:100])


# --- body and hands ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", MEDIAPIPE_FILES)
def test_body_mapping_on_real_pose_points(name):
    rec = mediapipe_recording(name)
    body = np.stack([body25_from_pose33(p, v) for p, v in zip(rec["pose"], rec["visibility"], strict=True)])
    pose, vis = rec["pose"], rec["visibility"]
    p = mapping.POSE33_NAMES.index
    np.testing.assert_array_equal(body[:, 2, :2], pose[:, p("RIGHT_SHOULDER")])
    np.testing.assert_array_equal(body[:, 5, :2], pose[:, p("LEFT_SHOULDER")])
    np.testing.assert_array_equal(body[:, 4, :2], pose[:, p("RIGHT_WRIST")])
    np.testing.assert_array_equal(body[:, 7, 2], vis[:, p("LEFT_WRIST")])
    np.testing.assert_allclose(body[:, 1, :2], (pose[:, p("LEFT_SHOULDER")] + pose[:, p("RIGHT_SHOULDER")]) / 2)
    np.testing.assert_allclose(body[:, 8, :2], (pose[:, p("LEFT_HIP")] + pose[:, p("RIGHT_HIP")]) / 2)
    np.testing.assert_array_equal(body[:, 1, 2], np.minimum(vis[:, p("LEFT_SHOULDER")], vis[:, p("RIGHT_SHOULDER")]))
    assert (body[:, [20, 23], 2] == 0).all()  # no small toes
    # the person's right shoulder, elbow and hip are on the image's left, as in the OpenPose recording
    op = read_pose_file(POSE_DIR / "openpose.pose").data[:, 0].astype(np.float64)
    for pts in (body, op):  # (the OpenPose recording has no hips: it is cropped at the chest)
        assert (pts[:, 2, 0] < pts[:, 5, 0]).all() and (pts[:, 3, 0] < pts[:, 6, 0]).mean() > 0.9
    assert (body[:, 9, 0] < body[:, 12, 0]).all() and (body[:, 1, 1] < body[:, 8, 1]).all()


def test_right_hand_root_is_at_the_right_wrist():
    """MediaPipe's hand 0 is the wrist, as OpenPose's; the right hand hangs at the right wrist in both recordings."""
    rec = mediapipe_recording("mediapipe.pose")
    have = np.isfinite(rec["right"][:, 0, 0])
    p = mapping.POSE33_NAMES.index
    width = np.linalg.norm(rec["pose"][:, p("LEFT_SHOULDER")] - rec["pose"][:, p("RIGHT_SHOULDER")], axis=1)
    wrist, other = rec["pose"][:, p("RIGHT_WRIST")], rec["pose"][:, p("LEFT_WRIST")]
    d = np.linalg.norm(rec["right"][:, 0] - wrist, axis=1)[have] / width[have]
    assert np.median(d) < 0.15
    assert (d < np.linalg.norm(rec["right"][:, 0] - other, axis=1)[have] / width[have]).all()
    op = read_pose_file(POSE_DIR / "openpose.pose")
    pts, conf = op.data[:, 0].astype(np.float64), op.confidence[:, 0]
    ok = conf[:, 116] > 0
    d_op = np.linalg.norm(pts[ok, 116] - pts[ok, 4], axis=1) / np.linalg.norm(pts[ok, 2] - pts[ok, 5], axis=1)
    assert np.median(d_op) < 0.15
    hand = rec["right"][np.flatnonzero(have)[0]]
    np.testing.assert_array_equal(mapping.hand21(hand), np.c_[hand, np.ones(21)])


# --- one whole frame ---------------------------------------------------------------------------------------------


def _frame_landmarks(rec: dict[str, np.ndarray], f: int, size: tuple[int, int], *, left_hand: bool = True,
                     ) -> HolisticLandmarks:
    """Frame ``f`` of a recording as normalised Holistic landmarks, with what the reduced file lacks filled in.

    Filled from the file's own points: the pose nose, eyes and ears (from the mesh), the mesh's nose points (on the
    line from between the inner eye corners to the upper lip), and a left hand (the recording never has one: its
    right hand mirrored, hung at the left wrist).
    """
    w, h = size
    mesh, pose, vis = rec["mesh"][f].copy(), rec["pose"][f].copy(), rec["visibility"][f].copy()
    top, lip = (mesh[133] + mesh[362]) / 2, mesh[0]
    across = (mesh[362] - mesh[133]) / 2
    for idx, t, side in ((168, 0.0, 0), (197, 0.25, 0), (195, 0.45, 0), (4, 0.65, 0), (2, 0.8, 0),
                         (98, 0.75, -1), (97, 0.8, -0.5), (326, 0.8, 0.5), (327, 0.75, 1)):
        mesh[idx] = top + t * (lip - top) + side * across
    p = mapping.POSE33_NAMES.index
    for name, value in (("NOSE", mesh[4]), ("RIGHT_EYE", mesh[[33, 133]].mean(axis=0)),
                        ("LEFT_EYE", mesh[[362, 263]].mean(axis=0)), ("RIGHT_EAR", mesh[127]),
                        ("LEFT_EAR", mesh[356])):
        pose[p(name)], vis[p(name)] = value, 0.99
    right = rec["right"][f]
    left = None
    if left_hand and np.isfinite(right).all():
        mirrored = right * [-1, 1]
        left = mirrored - mirrored[0] + pose[p("LEFT_WRIST")]
    scale = np.array([w, h], dtype=np.float64)
    norm_pose = np.c_[pose / scale, np.zeros(33), vis]
    z = np.zeros((21, 1))
    return HolisticLandmarks(
        pose=norm_pose, face=np.c_[mesh / scale, np.zeros((468, 1))],
        left_hand=None if left is None else np.c_[left / scale, z],
        right_hand=np.c_[right / scale, z] if np.isfinite(right).all() else None)


def test_to_openpose137_scales_and_zeroes():
    rec = mediapipe_recording("mediapipe.pose")
    size = (1250, 1500)  # taller than the header's canvas: the wrists reach below 1250
    f = int(np.flatnonzero(np.isfinite(rec["right"][:, 0, 0]))[0])
    lm = _frame_landmarks(rec, f, size)
    out = to_openpose137(lm, *size)
    assert out.shape == (3, NUM_OPENPOSE_POINTS) and out.dtype == np.float32
    np.testing.assert_allclose(out[:2, 2], rec["pose"][f, 12], rtol=1e-6)  # RShoulder <- RIGHT_SHOULDER, in pixels
    np.testing.assert_allclose(out[:2, 116:137].T, rec["right"][f], rtol=1e-6)
    assert (out[2, 116:137] == 1).all() and (out[2, 25:95] == 1).all()
    assert (out[:, [20, 23]] == 0).all()  # no small toes
    assert (out[:, [10, 11, 13, 14]] == 0).all()  # no legs in the recording: NaN -> (0, 0, 0)
    # every used point is detected: prepare keeps the frame
    assert (out[:2, (1, *FROM_137)] > 3).any(axis=0).all()
    # on the header's 1250 × 1250 canvas the wrists lie below the image: (0, 0, 0), as OpenPose would not see them
    g = int(np.flatnonzero((rec["pose"][:, [15, 16], 1] >= 1250).any(axis=1))[0])  # a wrist below the canvas
    canvas = _frame_landmarks(rec, g, (1250, 1250))
    cropped, kept = to_openpose137(canvas, 1250, 1250), to_openpose137(canvas, 1250, 1250, drop_outside=False)
    outside = kept[1] >= 1250
    assert outside[[4, 7]].any() and (cropped[:, outside] == 0).all()
    np.testing.assert_array_equal(cropped[:, ~outside], kept[:, ~outside])
    nothing = to_openpose137(HolisticLandmarks(), 640, 480)
    assert (nothing == 0).all()
    with pytest.raises(KeypointError):
        to_openpose137(lm, 0, 480)
    with pytest.raises(KeypointError, match="pose"):
        HolisticLandmarks(pose=np.zeros((25, 4)))


# --- resampling --------------------------------------------------------------------------------------------------


def test_resample_times_nearest_frame():
    fps = 359 / 12  # the fixture video: 58 frames at 29.92 fps -> 29 frames at 15 fps, as ffmpeg -r 15 gives
    idx = extract.resample_times(np.arange(58) / fps, 15, 1 / fps)
    assert len(idx) == 29
    np.testing.assert_array_equal(idx, np.arange(29) * 2)
    idx24 = extract.resample_times(np.arange(170) / 24, 15, 1 / 24)  # 24 -> 15: every 1.6th frame
    assert len(idx24) == 106 == round(170 * 15 / 24)
    np.testing.assert_array_equal(idx24, np.floor(np.arange(106) * 1.6 + 0.5 - 1e-9).astype(int))
    idx10 = extract.resample_times(np.arange(20) / 10, 15, 1 / 10)  # below 15 fps: frames repeat
    assert len(idx10) == 30 and np.bincount(idx10).min() >= 1
    tie = extract.resample_times(np.array([0.0, 2 / 30]), 15, 2 / 30)  # 1/15 s is exactly frame 1
    np.testing.assert_array_equal(tie, [0, 1])
    tie = extract.resample_times(np.array([0.0, 0.125, 0.375]), 4, 0.25)  # t = 0.25 s halfway: the earlier
    np.testing.assert_array_equal(tie, [0, 1, 2])
    assert len(extract.resample_times(np.zeros(0), 15, 0.1)) == 0


def test_streaming_resampler_equals_resample_times():
    rng = np.random.default_rng(7)
    for _ in range(50):
        n = int(rng.integers(1, 80))
        fps = float(rng.uniform(5, 60))
        times = np.cumsum(np.r_[0, rng.uniform(0.3, 1.7, n - 1) / fps])  # variable frame rate
        r = extract._Resampler(15)
        got = []
        for i, t in enumerate(times):
            got += [(k, f.index) for k, f in r.push(extract._Frame(i, float(t), np.zeros(1)))]
        got += [(k, f.index) for k, f in r.finish(1 / fps)]
        assert [k for k, _ in got] == list(range(len(got)))
        np.testing.assert_array_equal([i for _, i in got], extract.resample_times(times, 15, 1 / fps))


# --- the pipeline with a replaying estimator ---------------------------------------------------------------------

VIDEO_FPS = 24.0
VIDEO_SIZE = (250, 300)  # the recording's 1250 × 1500 px, scaled by 0.2


def write_indexed_video(path: Path, n: int, fps: float = VIDEO_FPS, size: tuple[int, int] = VIDEO_SIZE) -> Path:
    """A lossless (FFV1) video whose frame i is one flat colour with blue = i (n <= 256)."""
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), fps, size)
    assert writer.isOpened()
    for i in range(n):
        frame = np.zeros((size[1], size[0], 3), np.uint8)
        frame[..., 0] = i  # BGR: blue
        writer.write(frame)
    writer.release()
    return path


class ReplayEstimator:
    """Answers each frame with the recording's landmarks for that frame (read from the frame's colour)."""

    def __init__(self, rec: dict[str, np.ndarray], no_person: tuple[int, ...] = ()) -> None:
        self.rec, self.no_person, self.calls, self.closed = rec, set(no_person), [], False

    def process(self, rgb: np.ndarray) -> HolisticLandmarks:
        f = round(float(rgb[..., 2].mean()))  # RGB: blue is the last channel
        self.calls.append(f)
        if f in self.no_person:
            return HolisticLandmarks()
        return _frame_landmarks(self.rec, f, (1250, 1500))

    def close(self) -> None:
        self.closed = True


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    base = tmp_path_factory.mktemp("replay")
    rec = mediapipe_recording("mediapipe.pose")
    n = len(rec["mesh"])
    video = write_indexed_video(base / "signer.avi", n)
    speech = base / "speech.wav"
    t = np.arange(int(44100 * n / VIDEO_FPS)) / 44100
    sf.write(speech, 0.3 * np.c_[np.sin(2 * np.pi * 220 * t), np.sin(2 * np.pi * 330 * t)], 44100)  # stereo
    est = ReplayEstimator(rec, no_person=(160, 161, 162, 163))  # where the hand is missing anyway
    report = extract.extract_raw_video(video, base / "raw", audio=speech, estimator=est)
    return {"base": base, "rec": rec, "n": n, "video": video, "speech": speech, "estimator": est, "report": report}


def test_extract_writes_a_raw_video_prepare_reads(replayed):
    report, base, n = replayed["report"], replayed["base"], replayed["n"]
    raw = base / "raw"
    assert sorted(p.name for p in raw.iterdir()) == ["signer.extract.json", "signer.npz", "signer.wav"]
    expected = extract.resample_times(np.arange(n) / VIDEO_FPS, 15, 1 / VIDEO_FPS)
    assert (report.frames_decoded, report.frames_written, report.fps) == (n, len(expected), 15.0)
    assert (report.width, report.height, report.source_fps) == (*VIDEO_SIZE, VIDEO_FPS)
    with np.load(raw / "signer.npz") as z:
        arrays = {k: z[k] for k in z.files}
    np.testing.assert_array_equal(arrays["source_frame"], expected)
    # each distinct source frame was estimated once, in order
    assert replayed["estimator"].calls == sorted(set(expected.tolist()))
    assert not replayed["estimator"].closed  # not ours to close
    assert arrays["pose"].shape == (len(expected), 3, 137) and arrays["pose"].dtype == np.float32
    assert float(arrays["fps"]) == 15.0
    np.testing.assert_array_equal(arrays["image_size"], VIDEO_SIZE)
    missing = np.isin(expected, (160, 161, 162, 163))
    np.testing.assert_array_equal(arrays["frames_missing"], missing)
    assert (arrays["pose"][missing] == 0).all()
    # the pixels are the recording's, scaled to the video
    f = len(expected) // 2
    np.testing.assert_allclose(arrays["pose"][f, :2, 2], replayed["rec"]["pose"][expected[f], 12] * 0.2, rtol=1e-5)
    # detection counts
    right = np.isfinite(replayed["rec"]["right"][expected, 0, 0]) & ~missing
    assert report.detected == {"pose": int((~missing).sum()), "face": int((~missing).sum()),
                               "left_hand": int(right.sum()), "right_hand": int(right.sum())}
    assert report.frames_missing == int(missing.sum())
    assert report.detection_rates["right_hand"] == pytest.approx(right.mean())
    saved = json.loads((raw / "signer.extract.json").read_text())
    assert saved["frames_written"] == len(expected) and saved["detected"] == report.detected
    assert "ReplayEstimator" in report.estimator and "signer" in report.summary()
    # prepare's loader and cleaning: a frame is kept exactly when both hands were found inside the image (the
    # made-up left hand sticks out of it in a frame or two: those points are (0, 0, 0) and the frame is dropped)
    video = load_raw_video("signer", raw / "signer.npz", raw / "signer.wav")
    np.testing.assert_array_equal(video.no_person, missing)
    hands = (arrays["pose"][:, 2, 95:137] > 0).all(axis=1)
    assert (hands <= right).all() and hands.sum() >= right.sum() - 2
    reasons = classify_frames(video.pose, video.no_person, PrepareConfig())
    np.testing.assert_array_equal(reasons == DropReason.KEPT, hands)
    np.testing.assert_array_equal(reasons == DropReason.UNDETECTED, ~hands & ~missing)


def test_prepare_speaker_cuts_clips_from_the_extraction(replayed, tmp_path):
    """The whole way: extraction -> prepare_speaker -> clips and statistics (the run of frames with both hands)."""
    from sdt_core.dataset import read_index, read_stats

    report = prepare_speaker(replayed["base"] / "raw", tmp_path, "signer")
    assert report.clips()["train"] >= 1 and len(report.videos) == 1
    assert report.videos[0].frames == replayed["report"].frames_written
    assert report.videos[0].frames_dropped["no_person"] == replayed["report"].frames_missing
    assert len(read_index(tmp_path, "signer")) == sum(report.clips().values())
    assert read_stats(tmp_path, "signer").scale_factor == pytest.approx(0.955, abs=0.01)


def test_extract_audio_is_16k_mono_from_the_file(replayed):
    wav = replayed["base"] / "raw" / "signer.wav"
    info = sf.info(str(wav))
    assert (info.samplerate, info.channels, info.subtype) == (16000, 1, "PCM_16")
    expected = load_audio(replayed["speech"])
    got, _ = sf.read(wav, dtype="float32")
    assert len(got) == len(expected)
    np.testing.assert_allclose(got, expected, atol=1.5 / 32768)
    assert replayed["report"].audio_seconds == pytest.approx(replayed["n"] / VIDEO_FPS, abs=1e-3)


def test_extract_refuses_bad_inputs(replayed, tmp_path):
    est = replayed["estimator"]
    video = replayed["video"]
    with pytest.raises(DataError, match="video file not found"):
        extract.extract_raw_video(tmp_path / "none.mp4", tmp_path, audio=replayed["speech"], estimator=est)
    (tmp_path / "not_video.mp4").write_bytes(b"\x00" * 100)
    with pytest.raises(DataError, match="cannot open"):
        extract.extract_raw_video(tmp_path / "not_video.mp4", tmp_path, audio=replayed["speech"], estimator=est)
    with pytest.raises(DataError, match="cannot be a file name"):
        extract.extract_raw_video(video, tmp_path, "a/b", audio=replayed["speech"], estimator=est)
    (tmp_path / "signer.flac").write_bytes(b"")
    with pytest.raises(DataError, match="two audio files"):
        extract.extract_raw_video(video, tmp_path, audio=replayed["speech"], estimator=est)
    from sdt_core.errors import AudioError

    with pytest.raises(AudioError, match="file not found"):
        extract.extract_raw_video(video, tmp_path, "x", audio=tmp_path / "nope.wav", estimator=est)
    assert not list(tmp_path.glob("x.*"))


def test_extract_without_audio_needs_pyav_or_a_track(replayed, tmp_path):
    try:
        import av  # noqa: F401
    except ImportError:
        with pytest.raises(DataError, match=r"needs PyAV.*--audio"):
            extract.extract_raw_video(replayed["video"], tmp_path, estimator=replayed["estimator"])
    else:
        with pytest.raises(DataError, match=r"no audio track.*--audio"):
            extract.extract_raw_video(replayed["video"], tmp_path, estimator=replayed["estimator"])
    assert not list(tmp_path.iterdir())


def test_extract_warns_when_audio_and_video_lengths_differ(replayed, tmp_path, caplog):
    long = tmp_path / "long.wav"
    sf.write(long, np.zeros(16000 * 12, np.float32), 16000)
    with caplog.at_level(logging.WARNING, logger="sdt_core.video.extract"):
        report = extract.extract_raw_video(replayed["video"], tmp_path / "raw", audio=long,
                                           estimator=ReplayEstimator(replayed["rec"]))
    assert report.audio_seconds == pytest.approx(12.0)
    assert "both must start at the first frame" in caplog.text


def test_cli_without_mediapipe_says_how_to_install(replayed, tmp_path, capsys):
    if holistic.mediapipe_available():
        pytest.skip("mediapipe is importable here: test_video_extract.py runs the real thing")
    code = extract.main([str(replayed["video"]), "--raw", str(tmp_path / "raw"), "--audio",
                         str(replayed["speech"]), "-q"])
    assert code == 2
    assert "scripts/pose_env.sh" in capsys.readouterr().err
    assert not (tmp_path / "raw" / "signer.npz").exists()
    with pytest.raises(holistic.MediaPipeUnavailable, match=r"pose_env\.sh"):
        holistic.HolisticEstimator()


# --- the module and the command line -----------------------------------------------------------------------------


def test_extract_constants_and_a_cheap_import():
    from sdt_core.audio.decode import SAMPLE_RATE
    from sdt_core.dataset.layout import FPS

    assert extract.FPS == FPS and extract.SAMPLE_RATE == SAMPLE_RATE
    code = ("import sys, sdt_core.video.extract\n"
            "print(sorted(m for m in ('cv2', 'soundfile', 'soxr', 'tqdm', 'torch', 'mediapipe', 'sdt_core.dataset') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True)
    assert out.stdout.strip() == "[]", out.stdout  # the command line can build its options from add_arguments


def _options(parser: argparse.ArgumentParser) -> list[tuple[tuple[str, ...], str, object]]:
    return sorted((tuple(a.option_strings), a.dest, a.default) for a in parser._actions
                  if not isinstance(a, argparse._HelpAction))


def test_sdt_prepare_video_has_the_extractors_options():
    from sdt_core.cli import commands as cli

    subs = [a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    command = subs[0].choices.get("prepare-video") if subs else None
    if command is None:
        pytest.skip("`sdt prepare-video` is not wired into sdt_core/cli/commands.py yet")
    assert _options(command) == _options(extract.add_arguments(argparse.ArgumentParser()))
