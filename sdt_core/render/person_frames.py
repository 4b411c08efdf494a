"""One person's frames and keypoints on the renderer's canvas, from a video prepared by ``sdt prepare-video``.

The renderer works on a fixed canvas (``(H, W)``, both divisible by 32). :class:`Framing` cuts the largest box of
the canvas's aspect ratio out of the picture, centred on the person's neck where the picture is wider or taller,
and scales it to the canvas; keypoints go through the same map.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import DataError
from .pose_layout import L_SHOULDER, NECK, R_SHOULDER, from_openpose137, person_scale

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Framing:
    """Picture pixels -> canvas pixels: ``canvas = (picture - (x0, y0)) * zoom``."""

    x0: float
    y0: float
    zoom: float
    size: tuple[int, int]  # canvas (H, W)

    @classmethod
    def around(cls, picture: tuple[int, int], neck: np.ndarray, size: tuple[int, int]) -> Framing:
        """The largest box of ``size``'s aspect inside a ``picture (H, W)``, centred on ``neck (x, y)`` if it can."""
        ph, pw = picture
        h, w = size
        zoom = max(h / ph, w / pw)  # the box (h / zoom, w / zoom) fits inside the picture
        box_w, box_h = w / zoom, h / zoom
        x0 = float(np.clip(neck[0] - box_w / 2, 0, max(pw - box_w, 0)))
        y0 = float(np.clip(neck[1] - box_h / 2, 0, max(ph - box_h, 0)))
        return cls(x0, y0, float(zoom), size)

    def points(self, xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy, np.float64) - (self.x0, self.y0)) * self.zoom

    def image(self, bgr: np.ndarray) -> np.ndarray:
        """The canvas image (BGR uint8); a shrinking zoom averages areas first (no aliasing), then shifts."""
        h, w = self.size
        sx = sy = 1.0
        if self.zoom < 1:
            small = cv2.resize(bgr, (max(1, round(bgr.shape[1] * self.zoom)), max(1, round(bgr.shape[0] * self.zoom))),
                               interpolation=cv2.INTER_AREA)
            sx, sy = small.shape[1] / bgr.shape[1], small.shape[0] / bgr.shape[0]
            bgr = small
        m = np.array([[self.zoom / sx, 0, -self.x0 * self.zoom], [0, self.zoom / sy, -self.y0 * self.zoom]])
        return cv2.warpAffine(bgr, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


@dataclass
class PersonFrames:
    """``N`` frames of one person on the canvas, with their keypoints in the renderer's 122 layout."""

    images: np.ndarray  # (N, H, W, 3) uint8 BGR
    points: np.ndarray  # (N, 122, 2) float32 canvas pixels
    valid: np.ndarray  # (N, 122) bool
    frame_numbers: np.ndarray  # (N,) decoded-frame index in the video
    scale: float  # the person's size relative to the reference's (pose_layout.person_scale)

    def __len__(self) -> int:
        return len(self.images)


def _video_path(raw_npz: Path, video: str | Path | None) -> Path:
    """The video a prepared npz came from: given, or the ``video_path`` of its ``.extract.json`` report."""
    if video is not None:
        return Path(video)
    report = raw_npz.with_suffix(".extract.json")
    try:
        return Path(json.loads(report.read_text())["video_path"])
    except (OSError, ValueError, KeyError) as exc:
        raise DataError(f"{raw_npz}: no --video given and no readable {report.name} beside it naming the video "
                        f"({exc})") from exc


def _read_frames(video: Path, wanted: set[int]) -> dict[int, np.ndarray]:
    """The decoded frames whose index is in ``wanted`` (BGR)."""
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise DataError(f"{video}: OpenCV cannot open this video")
    frames: dict[int, np.ndarray] = {}
    index = 0
    try:
        while len(frames) < len(wanted):
            ok, bgr = cap.read()
            if not ok:
                break
            if index in wanted:
                frames[index] = bgr
            index += 1
    finally:
        cap.release()
    missing = sorted(wanted - frames.keys())
    if missing:
        raise DataError(f"{video}: has {index} frames, the keypoints need frame {missing[0]} (another video?)")
    return frames


def load_person_frames(raw_npz: str | Path, size: tuple[int, int], video: str | Path | None = None) -> PersonFrames:
    """The frames of a prepared video (``sdt prepare-video``'s ``<id>.npz`` + the video) on a canvas of ``size``.

    Frames without a person, or without both shoulders, are left out. The framing is one for the whole video,
    centred on the median neck.
    """
    raw_npz = Path(raw_npz)
    try:
        with np.load(raw_npz, allow_pickle=False) as z:
            pose, numbers = z["pose"], z["source_frame"]
            missing = z["frames_missing"] if "frames_missing" in z.files else np.zeros(len(pose), bool)
    except (OSError, ValueError, KeyError) as exc:
        raise DataError(f"{raw_npz}: not a prepared video (sdt prepare-video's npz with pose and source_frame): "
                        f"{exc}") from exc
    points, valid = from_openpose137(pose)  # (N, 122, 2), (N, 122)
    keep = ~missing & valid[:, R_SHOULDER] & valid[:, L_SHOULDER] & valid[:, NECK]
    if keep.sum() < 2:
        raise DataError(f"{raw_npz}: {int(keep.sum())} frames show the person's shoulders; at least 2 are needed")
    if (~keep).any():
        log.info("%s: %d of %d frames without a person or shoulders left out", raw_npz, int((~keep).sum()), len(keep))
    video_path = _video_path(raw_npz, video)
    frames = _read_frames(video_path, {int(n) for n in numbers[keep]})
    first = frames[int(numbers[keep][0])]
    framing = Framing.around((first.shape[0], first.shape[1]), np.median(points[keep, NECK], axis=0), size)
    canvas_points = framing.points(points[keep]).astype(np.float32)
    images = np.stack([framing.image(frames[int(n)]) for n in numbers[keep]])
    return PersonFrames(images=images, points=canvas_points, valid=valid[keep], frame_numbers=numbers[keep],
                        scale=person_scale(canvas_points, valid[keep]))
