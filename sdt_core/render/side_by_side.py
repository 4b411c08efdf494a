"""Several takes of one speech in one video: panels in a row, each labelled with the take's template."""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence

import cv2
import numpy as np

from ..errors import SdtError
from ..formats.take_file import Take

MAX_WIDTH = 1920  # the whole row; panels shrink to fit
PANEL = (720, 640)  # (height, width) of one panel at most when there are several


def panel_size(count: int, single: tuple[int, int] = (720, 1280)) -> tuple[int, int]:
    """``(height, width)`` of each of ``count`` panels: ``single`` alone, else 720 x 640 shrunk to fit 1920 wide."""
    if count == 1:
        return single
    width = min(PANEL[1], MAX_WIDTH // count)
    height = round(PANEL[0] * width / PANEL[1])
    return height - height % 2, width - width % 2


def template_label(take: Take) -> str:
    """A short label of how the take's template was chosen: ``row:3``, ``random -> row 4 (seed 7)``, ...

    The seed is shown where it chose the template (``random``, ``normal``).
    """
    info = take.template_info or {}
    spec = str(info.get("spec", "?"))
    label = f"random -> row {info['row']}" if spec == "random" and "row" in info else spec
    if spec.partition(":")[0] in ("random", "normal", "drift") and info.get("seed") is not None:
        label += f" (seed {info['seed']})"
    return label


def check_same_speech(takes: Sequence[Take], names: Sequence[str]) -> None:
    """Side-by-side takes must come from one speech (same audio hash) and have as many frames at the same rate."""
    first = takes[0]
    for take, name in zip(takes[1:], names[1:], strict=True):
        if take.audio_sha256 != first.audio_sha256:
            raise SdtError(f"{name} was made from other speech ({take.audio_name!r}) than {names[0]} "
                           f"({first.audio_name!r}): side by side needs takes of one speech")
        if take.num_frames != first.num_frames or take.fps != first.fps:
            raise SdtError(f"{name} has {take.num_frames} frames at {take.fps:g} fps, {names[0]} "
                           f"{first.num_frames} at {first.fps:g}: side by side needs equal lengths")


def draw_label(image: np.ndarray, text: str) -> np.ndarray:
    """Write ``text`` in the top left corner of a BGR image, dark on a light box (in place, and returned)."""
    scale = max(0.4, image.shape[1] / 1100)
    thickness = 1 if scale < 0.8 else 2
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = max(4, h // 3)
    cv2.rectangle(image, (0, 0), (min(image.shape[1], w + 2 * pad), h + base + 2 * pad), (235, 235, 235), -1)
    cv2.putText(image, text, (pad, pad + h), cv2.FONT_HERSHEY_SIMPLEX, scale, (30, 30, 30), thickness, cv2.LINE_AA)
    return image


def tile_frames(streams: Sequence[Iterable[np.ndarray]], labels: Sequence[str] | None) -> Iterator[np.ndarray]:
    """Join the frames of several equally long streams side by side, labelling each panel (``None``: no labels)."""
    for panels in zip(*streams, strict=True):
        if labels is not None:
            panels = [draw_label(p.copy(), text) for p, text in zip(panels, labels, strict=True)]
        yield np.concatenate(panels, axis=1)
