"""MediaPipe Holistic landmarks -> OpenPose-137 keypoints (x, y, confidence in source pixels). Pure numpy.

OpenPose-137 = BODY_25 (0-24) + face-70 (25-94) + left hand 21 (95-115) + right hand 21 (116-136), the layout
``sdt_core.keypoints.FROM_137`` and ``sdt_core.dataset.prepare`` read. Left and right are always the person's own:
MediaPipe's ``LEFT_*`` pose landmarks and ``left_hand_landmarks`` are the person's left, which is OpenPose's ``L*``
and its left hand. In a non-mirrored video the person's right side is on the image's left (smaller x).

* **Body**, :data:`BODY25_FROM_POSE33`: one MediaPipe Pose landmark per BODY_25 point, or the midpoint of two (neck =
  shoulders, MidHip = hips); the small toes have no counterpart. Confidence = MediaPipe's visibility (the smaller
  one for a midpoint).
* **Face**, :data:`FACE68_FROM_MESH`: one face-mesh index per dlib/OpenPose face point 0-67, plus the pupils 68/69
  from the iris centres 468/473 of a refined (478-point) mesh, or the eye-corner midpoints of a 468-point one.
  Confidence 1 for a detected face.
* **Hands**: MediaPipe's 21 hand landmarks are in OpenPose's order already (0 wrist, thumb 1-4, index 5-8, middle
  9-12, ring 13-16, pinky 17-20). Confidence 1 for a detected hand.

Anything not detected, not finite, or outside the image is ``(0, 0, 0)``, as OpenPose writes an undetected point,
so ``prepare``'s rule (x <= 3 and y <= 3 is undetected) drops the frame if the point is one it uses. The docs in
``docs/video_prepare.md`` carry the same tables with the landmark names.

The module also reads ``.pose`` files (pose-format v0.0/v0.1, :func:`read_pose_file`), which hold MediaPipe and
OpenPose recordings; the tests cross-check the tables against them.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from ..errors import DataError, KeypointError
from ..keypoints import NUM_OPENPOSE_POINTS

# --- MediaPipe landmark counts and OpenPose offsets --------------------------------------------------------------

NUM_POSE_LANDMARKS: Final = 33
NUM_MESH_LANDMARKS: Final = 468
NUM_REFINED_MESH_LANDMARKS: Final = 478  # + 5 iris points per eye (refine_face_landmarks=True)
NUM_HAND_LANDMARKS: Final = 21

BODY_OFFSET: Final = 0
FACE_OFFSET: Final = 25
LEFT_HAND_OFFSET: Final = 95
RIGHT_HAND_OFFSET: Final = 116

# MediaPipe Pose 33 landmark names, in index order (mediapipe.solutions.pose.PoseLandmark).
POSE33_NAMES: Final = (
    "NOSE", "LEFT_EYE_INNER", "LEFT_EYE", "LEFT_EYE_OUTER", "RIGHT_EYE_INNER", "RIGHT_EYE", "RIGHT_EYE_OUTER",
    "LEFT_EAR", "RIGHT_EAR", "MOUTH_LEFT", "MOUTH_RIGHT", "LEFT_SHOULDER", "RIGHT_SHOULDER", "LEFT_ELBOW",
    "RIGHT_ELBOW", "LEFT_WRIST", "RIGHT_WRIST", "LEFT_PINKY", "RIGHT_PINKY", "LEFT_INDEX", "RIGHT_INDEX",
    "LEFT_THUMB", "RIGHT_THUMB", "LEFT_HIP", "RIGHT_HIP", "LEFT_KNEE", "RIGHT_KNEE", "LEFT_ANKLE", "RIGHT_ANKLE",
    "LEFT_HEEL", "RIGHT_HEEL", "LEFT_FOOT_INDEX", "RIGHT_FOOT_INDEX",
)
_P = {name: i for i, name in enumerate(POSE33_NAMES)}

# OpenPose BODY_25 point names, in index order.
BODY25_NAMES: Final = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip", "RHip", "RKnee",
    "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar", "LBigToe", "LSmallToe", "LHeel", "RBigToe",
    "RSmallToe", "RHeel",
)

# BODY_25 point -> the MediaPipe Pose landmarks it is made of: one (taken as is), two (their midpoint), none
# (undetected: MediaPipe has no small toe).
BODY25_FROM_POSE33: Final[tuple[tuple[int, ...], ...]] = (
    (_P["NOSE"],),                                # 0 Nose
    (_P["LEFT_SHOULDER"], _P["RIGHT_SHOULDER"]),  # 1 Neck: midpoint of the shoulders
    (_P["RIGHT_SHOULDER"],),                      # 2 RShoulder
    (_P["RIGHT_ELBOW"],),                         # 3 RElbow
    (_P["RIGHT_WRIST"],),                         # 4 RWrist
    (_P["LEFT_SHOULDER"],),                       # 5 LShoulder
    (_P["LEFT_ELBOW"],),                          # 6 LElbow
    (_P["LEFT_WRIST"],),                          # 7 LWrist
    (_P["LEFT_HIP"], _P["RIGHT_HIP"]),            # 8 MidHip: midpoint of the hips
    (_P["RIGHT_HIP"],),                           # 9 RHip
    (_P["RIGHT_KNEE"],),                          # 10 RKnee
    (_P["RIGHT_ANKLE"],),                         # 11 RAnkle
    (_P["LEFT_HIP"],),                            # 12 LHip
    (_P["LEFT_KNEE"],),                           # 13 LKnee
    (_P["LEFT_ANKLE"],),                          # 14 LAnkle
    (_P["RIGHT_EYE"],),                           # 15 REye (MediaPipe's eye centre)
    (_P["LEFT_EYE"],),                            # 16 LEye
    (_P["RIGHT_EAR"],),                           # 17 REar
    (_P["LEFT_EAR"],),                            # 18 LEar
    (_P["LEFT_FOOT_INDEX"],),                     # 19 LBigToe
    (),                                           # 20 LSmallToe: none
    (_P["LEFT_HEEL"],),                           # 21 LHeel
    (_P["RIGHT_FOOT_INDEX"],),                    # 22 RBigToe
    (),                                           # 23 RSmallToe: none
    (_P["RIGHT_HEEL"],),                          # 24 RHeel
)

# Face-70 points 0-67 (dlib / OpenPose order) -> MediaPipe face-mesh index. Written for this project and checked on
# real meshes (tests/core/video/test_mapping.py, tests/core/video/test_extract.py): the jaw indices are spaced evenly
# along the mesh's face oval, as dlib's jaw points are; the others are the mesh's brow, nose, eye and lip landmarks.
# "Right" is the person's right (image left in a non-mirrored video): mesh 33 is the right eye's outer corner.
FACE68_FROM_MESH: Final = (
    # 0-16 jaw, from the person's right temple (image left) over the chin (8 = 152) to the left temple
    127, 234, 93, 132, 58, 136, 150, 176, 152, 400, 379, 365, 288, 361, 323, 454, 356,
    # 17-21 right brow, outer -> inner (upper brow edge); 22-26 left brow, inner -> outer
    70, 63, 105, 66, 107,
    336, 296, 334, 293, 300,
    # 27-30 nose bridge, top (between the eyes) -> tip; 31-35 nose base, right ala -> subnasale (33) -> left ala
    168, 197, 195, 4,
    98, 97, 2, 326, 327,
    # 36-41 right eye: outer corner, upper lid (outer, inner), inner corner, lower lid (inner, outer)
    33, 160, 158, 133, 153, 144,
    # 42-47 left eye: inner corner, upper lid (inner, outer), outer corner, lower lid (outer, inner)
    362, 385, 387, 263, 373, 380,
    # 48-59 outer lips: right corner, upper lip to the left corner (54), lower lip back
    61, 39, 37, 0, 267, 269, 291, 321, 314, 17, 84, 91,
    # 60-67 inner lips: right corner, upper (62 = centre) to the left corner (64), lower (66 = centre) back
    78, 82, 13, 312, 308, 317, 14, 87,
)
# Pupils 68 (right) and 69 (left): iris centres of a refined mesh, else the eye-corner midpoints.
RIGHT_IRIS_CENTRE: Final = 468
LEFT_IRIS_CENTRE: Final = 473
RIGHT_EYE_CORNERS: Final = (33, 133)
LEFT_EYE_CORNERS: Final = (362, 263)


# --- one frame ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HolisticLandmarks:
    """One frame of MediaPipe Holistic output as arrays, in MediaPipe's normalised image coordinates.

    x is a fraction of the image width, y of its height (landmarks may lie outside [0, 1]); z is MediaPipe's relative
    depth and is not used. A component that was not detected is ``None``.
    """

    pose: np.ndarray | None = None  # (33, 4): x, y, z, visibility
    face: np.ndarray | None = None  # (468 or 478, 3): x, y, z
    left_hand: np.ndarray | None = None  # (21, 3): the person's left hand
    right_hand: np.ndarray | None = None  # (21, 3)

    def __post_init__(self) -> None:
        _check(self.pose, (NUM_POSE_LANDMARKS,), 4, "pose")
        _check(self.face, (NUM_MESH_LANDMARKS, NUM_REFINED_MESH_LANDMARKS), 3, "face")
        _check(self.left_hand, (NUM_HAND_LANDMARKS,), 3, "left hand")
        _check(self.right_hand, (NUM_HAND_LANDMARKS,), 3, "right hand")

    @property
    def detected(self) -> tuple[bool, bool, bool, bool]:
        """Whether pose, face, left hand and right hand were detected."""
        return (self.pose is not None, self.face is not None, self.left_hand is not None,
                self.right_hand is not None)


def _check(arr: np.ndarray | None, counts: tuple[int, ...], min_cols: int, what: str) -> None:
    if arr is None:
        return
    shape = np.shape(arr)
    if len(shape) != 2 or shape[0] not in counts or shape[1] < min_cols:
        raise KeypointError(f"MediaPipe {what} landmarks: expected shape ({' or '.join(map(str, counts))}, "
                            f">= {min_cols}), got {shape}")


def body25_from_pose33(xy: np.ndarray, visibility: np.ndarray) -> np.ndarray:
    """BODY_25 ``(25, 3)`` (x, y, confidence) from MediaPipe Pose ``xy`` ``(33, 2)`` and ``visibility`` ``(33,)``.

    Midpoints take the smaller visibility of their two landmarks. NaN input stays NaN (use
    :func:`to_openpose137` for the final, OpenPose-style zeros).
    """
    xy = np.asarray(xy, dtype=np.float64)
    visibility = np.asarray(visibility, dtype=np.float64)
    if xy.shape != (NUM_POSE_LANDMARKS, 2) or visibility.shape != (NUM_POSE_LANDMARKS,):
        raise KeypointError(f"MediaPipe pose: expected xy (33, 2) and visibility (33,), got {xy.shape} and "
                            f"{visibility.shape}")
    out = np.zeros((len(BODY25_FROM_POSE33), 3))
    for k, sources in enumerate(BODY25_FROM_POSE33):
        if sources:
            idx = list(sources)
            out[k, :2] = xy[idx].mean(axis=0)
            out[k, 2] = visibility[idx].min()
    return out


def face70_from_mesh(xy: np.ndarray) -> np.ndarray:
    """Face-70 ``(70, 3)`` (x, y, confidence 1) from a face mesh ``xy`` ``(468 or 478, 2)``; NaN input stays NaN."""
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[0] not in (NUM_MESH_LANDMARKS, NUM_REFINED_MESH_LANDMARKS) or xy.shape[1] != 2:
        raise KeypointError(f"MediaPipe face mesh: expected (468 or 478, 2) points, got {xy.shape}")
    out = np.ones((70, 3))
    out[:68, :2] = xy[list(FACE68_FROM_MESH)]
    if len(xy) == NUM_REFINED_MESH_LANDMARKS:
        out[68, :2], out[69, :2] = xy[RIGHT_IRIS_CENTRE], xy[LEFT_IRIS_CENTRE]
    else:
        out[68, :2] = xy[list(RIGHT_EYE_CORNERS)].mean(axis=0)
        out[69, :2] = xy[list(LEFT_EYE_CORNERS)].mean(axis=0)
    return out


def hand21(xy: np.ndarray) -> np.ndarray:
    """OpenPose hand ``(21, 3)`` (x, y, confidence 1) from MediaPipe hand ``xy`` ``(21, 2)``: the same joint order."""
    xy = np.asarray(xy, dtype=np.float64)
    if xy.shape != (NUM_HAND_LANDMARKS, 2):
        raise KeypointError(f"MediaPipe hand: expected (21, 2) points, got {xy.shape}")
    return np.concatenate([xy, np.ones((NUM_HAND_LANDMARKS, 1))], axis=1)


def to_openpose137(landmarks: HolisticLandmarks, width: int, height: int, *, drop_outside: bool = True,
                   ) -> np.ndarray:
    """One frame of Holistic landmarks -> OpenPose-137 ``(3, 137)`` float32: rows x, y (pixels) and confidence.

    Normalised coordinates are scaled by the image ``width`` and ``height``. Undetected components, non-finite
    points and (with ``drop_outside``, the default) points outside ``[0, width) × [0, height)`` are ``(0, 0, 0)``:
    OpenPose never reports a point outside the image, whereas MediaPipe Pose extrapolates arms and legs beyond it.
    """
    if width <= 0 or height <= 0:
        raise KeypointError(f"image size must be positive, got {width} × {height}")
    scale = np.array([width, height], dtype=np.float64)
    points = np.zeros((NUM_OPENPOSE_POINTS, 3))
    if landmarks.pose is not None:
        pose = np.asarray(landmarks.pose, dtype=np.float64)
        points[BODY_OFFSET : BODY_OFFSET + 25] = body25_from_pose33(pose[:, :2] * scale, pose[:, 3])
    if landmarks.face is not None:
        points[FACE_OFFSET : FACE_OFFSET + 70] = face70_from_mesh(np.asarray(landmarks.face)[:, :2] * scale)
    for offset, hand in ((LEFT_HAND_OFFSET, landmarks.left_hand), (RIGHT_HAND_OFFSET, landmarks.right_hand)):
        if hand is not None:
            points[offset : offset + 21] = hand21(np.asarray(hand)[:, :2] * scale)
    bad = ~np.isfinite(points).all(axis=1)
    if drop_outside:
        with np.errstate(invalid="ignore"):
            bad |= ((points[:, 0] < 0) | (points[:, 0] >= width) | (points[:, 1] < 0) | (points[:, 1] >= height))
    points[bad] = 0.0
    return points.T.astype(np.float32)


# --- pose-format files (.pose) -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class PoseComponent:
    """One component of a ``.pose`` file: its points occupy ``[start, start + len(points))`` of the point axis."""

    name: str
    format: str  # e.g. "XYC", "XYZC"
    points: tuple[str, ...]
    start: int


@dataclass(frozen=True)
class PoseFile:
    """A ``.pose`` file: ``data`` ``(frames, people, points, dims)`` float32, ``confidence`` ``(frames, people,
    points)``; a point with confidence 0 was not detected."""

    version: float
    width: int
    height: int
    depth: int
    fps: float
    components: tuple[PoseComponent, ...]
    data: np.ndarray
    confidence: np.ndarray

    def component(self, name: str) -> tuple[np.ndarray, np.ndarray, PoseComponent]:
        """``(data, confidence, component)`` of the component called ``name``, first person only:
        ``(frames, points, dims)`` and ``(frames, points)``."""
        for c in self.components:
            if c.name == name:
                sl = slice(c.start, c.start + len(c.points))
                return self.data[:, 0, sl], self.confidence[:, 0, sl], c
        raise DataError(f"no component {name!r} in the pose file; it has {[c.name for c in self.components]}")


class _Reader:
    def __init__(self, buf: bytes, where: str) -> None:
        self.buf, self.pos, self.where = buf, 0, where

    def unpack(self, fmt: str) -> tuple:
        size = struct.calcsize("<" + fmt)
        if self.pos + size > len(self.buf):
            raise DataError(f"{self.where}: truncated .pose file at byte {self.pos}")
        out = struct.unpack_from("<" + fmt, self.buf, self.pos)
        self.pos += size
        return out

    def string(self) -> str:
        (n,) = self.unpack("H")
        raw = self.buf[self.pos : self.pos + n]
        if len(raw) != n:
            raise DataError(f"{self.where}: truncated .pose file at byte {self.pos}")
        self.pos += n
        return raw.decode("utf-8", errors="replace")

    def floats(self, count: int) -> np.ndarray:
        if self.pos + 4 * count > len(self.buf):
            raise DataError(f"{self.where}: truncated .pose file at byte {self.pos}")
        out = np.frombuffer(self.buf, dtype="<f4", count=count, offset=self.pos)
        self.pos += 4 * count
        return out


def read_pose_file(path: str | Path) -> PoseFile:
    """Read a pose-format ``.pose`` file (versions 0.0 and 0.1; the layout of pose-format's ``docs/specs``).

    Header: version (float32), width, height, depth, number of components (uint16); per component its name and
    format (uint16-length strings), point, limb and colour counts (uint16), point names, limbs (2 × uint16) and
    colours (3 × uint16). Body v0.1: fps, frames, people (uint16), then every frame's coordinates (float32) and
    then every confidence. Body v0.0: fps, frames (uint16), then per frame the people count (uint16) and per person
    an id (int16) and each component's points with their confidence interleaved; only the first person is kept.
    """
    path = Path(path)
    try:
        buf = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{path}: cannot read the .pose file: {exc}") from exc
    r = _Reader(buf, str(path))
    (version,) = r.unpack("f")
    width, height, depth, n_components = r.unpack("HHHH")
    components, start = [], 0
    for _ in range(n_components):
        name, fmt = r.string(), r.string()
        n_points, n_limbs, n_colors = r.unpack("HHH")
        names = tuple(r.string() for _ in range(n_points))
        r.unpack("HH" * n_limbs)
        r.unpack("HHH" * n_colors)
        components.append(PoseComponent(name, fmt, names, start))
        start += n_points
    dims = max(len(c.format) for c in components) - 1
    if round(version, 3) == 0.1:
        fps, _frames, people = r.unpack("HHH")
        per_frame = people * start * (dims + 1)
        frames = (len(buf) - r.pos) // (4 * per_frame) if per_frame else 0  # the uint16 count can overflow
        data = r.floats(frames * people * start * dims).reshape(frames, people, start, dims)
        confidence = r.floats(frames * people * start).reshape(frames, people, start)
    elif version == 0:
        fps, frames = r.unpack("HH")
        data = np.zeros((frames, 1, start, dims), np.float32)
        confidence = np.zeros((frames, 1, start), np.float32)
        for f in range(frames):
            (people,) = r.unpack("H")
            for person in range(people):
                r.unpack("h")
                for c in components:
                    values = r.floats(len(c.points) * len(c.format)).reshape(len(c.points), len(c.format))
                    if person == 0:
                        sl = slice(c.start, c.start + len(c.points))
                        data[f, 0, sl, : len(c.format) - 1] = values[:, :-1]
                        confidence[f, 0, sl] = values[:, -1]
    else:
        raise DataError(f"{path}: .pose version {version} is not supported (0.0 and 0.1 are)")
    return PoseFile(float(version), width, height, depth, float(fps), tuple(components),
                    np.array(data, dtype=np.float32), np.array(confidence, dtype=np.float32))
