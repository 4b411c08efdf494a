"""A picture grid of the renderer's test frames: source, target skeleton, coarse warp, refined, ground truth.

``blur_faces`` hides the faces in every column (a strong blur over the box of the face keypoints), for pictures of
an identifiable person that go into documentation.
"""

from __future__ import annotations

import cv2
import numpy as np

from .. import keypoints as kp
from .pose_layout import FACE_OFFSET


def _to_122(i: int) -> int:
    """121-layout index -> the renderer's 122-layout index (the neck is 122 #1)."""
    return 0 if i == 0 else i + 1


BONES_122 = (*tuple((_to_122(a), _to_122(b)) for a, b in kp.LIMBS), (1, 2), (1, 5), (1, 0))


def draw_skeleton(points: np.ndarray, valid: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """The 122-point pose as lines on white, BGR uint8 ``(H, W, 3)``."""
    canvas = np.full((*size, 3), 255, np.uint8)
    for a, b in BONES_122:
        if valid[a] and valid[b]:
            p0, p1 = (tuple(int(v) for v in np.rint(points[i])) for i in (a, b))
            colour = (25, 175, 25) if a < FACE_OFFSET and b < FACE_OFFSET else (90, 90, 90)
            cv2.line(canvas, p0, p1, colour, 2 if colour[1] == 175 else 1, cv2.LINE_AA)
    return canvas


def face_box(points: np.ndarray, valid: np.ndarray, size: tuple[int, int], grow: float = 0.6) -> tuple[int, ...]:
    """``(x0, y0, x1, y1)`` around the face points, grown by ``grow`` of its size on every side."""
    face = [i for i in range(FACE_OFFSET, FACE_OFFSET + 70) if valid[i]] or [0, 8, 9]
    xy = points[face]
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    pad = (hi - lo).max() * grow
    x0, y0 = np.maximum(lo - pad, 0).astype(int)
    x1, y1 = np.minimum(hi + pad, (size[1] - 1, size[0] - 1)).astype(int)
    return int(x0), int(y0), int(x1), int(y1)


def blur_box(image: np.ndarray, box: tuple[int, ...]) -> np.ndarray:
    """``image`` with a heavy blur (pixelate, then blur) inside ``box``."""
    x0, y0, x1, y1 = box
    out = image.copy()
    part = out[y0 : y1 + 1, x0 : x1 + 1]
    if part.size:
        tiny = (max(1, part.shape[1] // 10), max(1, part.shape[0] // 10))
        small = cv2.resize(part, tiny, interpolation=cv2.INTER_AREA)
        out[y0 : y1 + 1, x0 : x1 + 1] = cv2.GaussianBlur(cv2.resize(small, part.shape[1::-1]), (0, 0), 4)
    return out


def comparison_grid(columns: dict[str, list[np.ndarray]], face_boxes: list[tuple[int, ...]] | None = None,
                    ) -> np.ndarray:
    """Rows of images under a header naming each column; ``face_boxes`` (one per row) blurs those boxes."""
    names = list(columns)
    rows = []
    for r in range(len(columns[names[0]])):
        cells = [columns[n][r] for n in names]
        if face_boxes is not None:
            cells = [blur_box(c, face_boxes[r]) for c in cells]
        rows.append(np.concatenate(cells, axis=1))
    w = columns[names[0]][0].shape[1]
    header = np.full((28, w * len(names), 3), 255, np.uint8)
    for i, name in enumerate(names):
        cv2.putText(header, name, (i * w + 6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
    return np.concatenate([header, *rows], axis=0)
