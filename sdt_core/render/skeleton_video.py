"""A 2-D skeleton preview of a take: the reference's drawing style (OpenCV), written as an mp4 video.

Body lines green, face grey, fingers in five shades, on a white 1280x720 canvas with the neck a little above
the centre. This is the quick look; the part-wise warp renderer of the paper is a separate piece.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from .. import keypoints as kp
from ..errors import SdtError
from ..formats.take_file import Take

BODY_COLOUR = (25, 175, 25)  # BGR
FACE_COLOUR = (100, 100, 100)
FINGER_COLOURS = tuple((255, int(255 / 8 * (i + 3)), 0) for i in range(5))


def _lines(frame: np.ndarray) -> list[tuple[tuple[int, int], ...]]:
    """Line segments of one frame ``(121, 2)`` canvas pixels -> [(p0, p1, colour, thickness)]."""
    pts = np.round(frame).astype(int)
    out = []
    for a, b in kp.BODY_LIMBS:
        out.append((tuple(pts[a]), tuple(pts[b]), BODY_COLOUR, 4))
    for a, b in kp.FACE_LIMBS:
        out.append((tuple(pts[a]), tuple(pts[b]), FACE_COLOUR, 2))
    for limbs in (kp.LEFT_HAND_LIMBS, kp.RIGHT_HAND_LIMBS):
        for i, (a, b) in enumerate(limbs):
            out.append((tuple(pts[a]), tuple(pts[b]), FINGER_COLOURS[i // 4], 3))
    return out


def draw_frame(points: np.ndarray, size: tuple[int, int] = (720, 1280), scale: float = 0.85,
               centre: tuple[float, float] | None = None) -> np.ndarray:
    """Draw one frame of neck-relative pixels ``(121, 2)`` -> a BGR image ``(H, W, 3)`` uint8."""
    h, w = size
    cx, cy = centre if centre is not None else (w / 2, h * 0.42)
    canvas = np.full((h, w, 3), 255, np.uint8)
    xy = np.asarray(points, np.float64) * scale + (cx, cy)
    for p0, p1, colour, thickness in _lines(xy):
        cv2.line(canvas, p0, p1, colour, thickness, cv2.LINE_AA)
    return canvas


def render_video(take: Take, path: str | Path, *, size: tuple[int, int] = (720, 1280),
                 progress: Callable[[int, int], None] | None = None) -> Path:
    """Write the take as an mp4 (mp4v) at its own frame rate; the file appears only when it is complete."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.partial{path.suffix}")
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(take.fps), (size[1], size[0]))
    if not writer.isOpened():
        raise SdtError(f"OpenCV cannot write an mp4 video at {path}")
    try:
        for i, frame in enumerate(take.keypoints):
            writer.write(draw_frame(frame, size))
            if progress:
                progress(i + 1, take.num_frames)
    finally:
        writer.release()
    if not tmp.is_file() or tmp.stat().st_size == 0:
        tmp.unlink(missing_ok=True)
        raise SdtError(f"OpenCV wrote no video at {path}")
    tmp.replace(path)
    return path
