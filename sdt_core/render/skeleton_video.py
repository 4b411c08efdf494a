"""A 2-D skeleton preview of a take: the reference's drawing style (OpenCV), written as an H.264 mp4 with sound.

Body lines green, face grey, fingers in five shades, on a white 1280x720 canvas with the neck a little above
the centre (narrower canvases draw smaller). This is the quick look; the part-wise image-warp renderer of the
paper is ``warp_renderer``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np

from .. import keypoints as kp
from ..formats.take_file import Take
from .video_writer import Soundtrack, fit_soundtrack, write_mp4

BODY_COLOUR = (25, 175, 25)  # BGR
FACE_COLOUR = (100, 100, 100)
FINGER_COLOURS = tuple((255, int(255 / 8 * (i + 3)), 0) for i in range(5))


Point = tuple[int, int]
Segment = tuple[Point, Point, tuple[int, int, int], int]  # p0, p1, BGR colour, thickness


def _lines(frame: np.ndarray) -> list[Segment]:
    """Line segments of one frame ``(121, 2)`` canvas pixels -> [(p0, p1, colour, thickness)]."""
    pts = [(int(x), int(y)) for x, y in np.round(frame).astype(int)]
    out: list[Segment] = []
    for a, b in kp.BODY_LIMBS:
        out.append((pts[a], pts[b], BODY_COLOUR, 4))
    for a, b in kp.FACE_LIMBS:
        out.append((pts[a], pts[b], FACE_COLOUR, 2))
    for limbs in (kp.LEFT_HAND_LIMBS, kp.RIGHT_HAND_LIMBS):
        for i, (a, b) in enumerate(limbs):
            out.append((pts[a], pts[b], FINGER_COLOURS[i // 4], 3))
    return out


def draw_frame(points: np.ndarray, size: tuple[int, int] = (720, 1280), scale: float = 0.85,
               centre: tuple[float, float] | None = None) -> np.ndarray:
    """Draw one frame of neck-relative pixels ``(121, 2)`` -> a BGR image ``(H, W, 3)`` uint8."""
    h, w = size
    cx, cy = centre if centre is not None else (w / 2, h * 0.42)
    canvas = np.full((h, w, 3), 255, np.uint8)
    # far-off points are clipped (OpenCV's coordinates are 32-bit); the line still leaves the canvas the same way
    xy = np.clip(np.asarray(points, np.float64) * scale + (cx, cy), -1e6, 1e6)
    for p0, p1, colour, thickness in _lines(xy):
        cv2.line(canvas, p0, p1, colour, thickness, cv2.LINE_AA)
    return canvas


def skeleton_frames(keypoints: np.ndarray, size: tuple[int, int] = (720, 1280),
                    scale: float = 0.85) -> Iterator[np.ndarray]:
    """Draw every frame of ``(F, 121, 2)`` neck-relative keypoints -> BGR images ``(H, W, 3)``.

    ``scale`` is for a canvas at least 640 wide and 720 high (the skeleton spans about 450 x 400 px there);
    smaller canvases draw it smaller.
    """
    scale *= min(1.0, size[0] / 720, size[1] / 640)
    for frame in keypoints:
        yield draw_frame(frame, size, scale)


def render_video(take: Take, path: str | Path, *, audio: Soundtrack | None = None,
                 size: tuple[int, int] = (720, 1280), progress: Callable[[int, int], None] | None = None) -> Path:
    """Write the take as an H.264 mp4 at its own frame rate, with ``audio`` muxed in sync when given.

    The soundtrack is cut or padded to the take's length; the file appears only when it is complete.
    """
    track = fit_soundtrack(audio, take.num_frames, take.fps) if audio is not None else None
    return write_mp4(path, skeleton_frames(take.keypoints, size), fps=take.fps, num_frames=take.num_frames,
                     audio=track, progress=progress)
