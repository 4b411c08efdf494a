"""``sdt preview``: one or several takes -> an mp4 with the speech, drawn as a skeleton or warped from a photo.

Everything that can fail on the user's input (the takes, their audio, the photo and its keypoints) is read and
checked before the video is started, and the video is written to a temp file that becomes the output only when
complete: a failed preview leaves no half-written video and does not touch an existing one.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from ..errors import SdtError
from ..formats.take_file import Take, load_take
from .side_by_side import check_same_speech, panel_size, template_label, tile_frames
from .skeleton_video import skeleton_frames
from .take_audio import take_soundtrack
from .video_writer import Soundtrack, fit_soundtrack, write_mp4

log = logging.getLogger(__name__)

RENDERERS: Final = ("skeleton", "warp")


@dataclass(frozen=True)
class PreviewOptions:
    """How to draw and what to play.

    ``audio``: the speech to mux (default: the take's own file, found by name and hash); ``silent``: no sound.
    ``renderer``: ``skeleton`` (lines on white) or ``warp`` (the photo ``source`` warped part by part; its keypoints
    from ``source_keypoints`` or extracted with MediaPipe; refined by the trained ``weights`` when given).
    """

    renderer: str = "skeleton"
    audio: Path | None = None
    silent: bool = False
    source: Path | None = None
    source_keypoints: Path | None = None
    weights: Path | None = None

    def __post_init__(self) -> None:
        if self.renderer not in RENDERERS:
            raise SdtError(f"unknown renderer {self.renderer!r}; expected one of {', '.join(RENDERERS)}")
        if self.silent and self.audio is not None:
            raise SdtError("--audio and --no-audio contradict each other: give one")
        if self.renderer == "skeleton" and (self.source or self.source_keypoints or self.weights):
            raise SdtError("--source, --source-keypoints and --weights belong to --renderer warp")
        if self.renderer == "warp" and self.source is None:
            raise SdtError("--renderer warp needs --source PHOTO (the person to animate)")


@dataclass(frozen=True)
class PreviewResult:
    output: Path
    frames: int
    fps: float
    renderer: str
    audio: Path | None  # the speech muxed in, None for a silent video
    size: tuple[int, int]  # (height, width)

    def to_dict(self) -> dict[str, object]:
        return {"output": str(self.output), "frames": self.frames, "fps": self.fps, "renderer": self.renderer,
                "audio": str(self.audio) if self.audio else None, "size": list(self.size)}


FrameSource = Callable[[Take, tuple[int, int]], Iterable[np.ndarray]]


def _skeleton(take: Take, size: tuple[int, int]) -> Iterable[np.ndarray]:
    return skeleton_frames(take.keypoints, size)


def _frame_source(options: PreviewOptions, count: int) -> tuple[FrameSource, tuple[int, int]]:
    """What draws one take's frames, and the panel size. Reads (and checks) the photo for the warp renderer."""
    if options.renderer == "skeleton":
        return _skeleton, panel_size(count)
    from .photo_source import load_photo_renderer

    if options.source is None:  # __post_init__ refuses this; the check narrows the type
        raise SdtError("--renderer warp needs --source PHOTO (the person to animate)")
    renderer = load_photo_renderer(options.source, options.source_keypoints, options.weights)
    return renderer.frames, renderer.panel_size(count)


def make_preview(take_paths: Sequence[str | Path], output: str | Path, options: PreviewOptions | None = None,
                 progress: Callable[[int, int], None] | None = None) -> PreviewResult:
    """Write the preview of ``take_paths`` (one, or several side by side) to ``output`` (mp4)."""
    options = options or PreviewOptions()
    if not take_paths:
        raise SdtError("preview needs at least one take file")
    paths = [Path(p) for p in take_paths]
    takes = [load_take(p) for p in paths]
    if len(takes) > 1:
        check_same_speech(takes, [str(p) for p in paths])
    first = takes[0]
    track: Soundtrack | None = None
    audio_path = None
    if not options.silent:
        track, audio_path = take_soundtrack(first, paths[0], options.audio)
        track = fit_soundtrack(track, first.num_frames, first.fps)
    draw, size = _frame_source(options, len(takes))
    streams = [draw(take, size) for take in takes]
    frames = streams[0] if len(takes) == 1 else tile_frames(streams, [template_label(t) for t in takes])
    out = write_mp4(output, frames, fps=first.fps, num_frames=first.num_frames, audio=track, progress=progress)
    log.info("wrote %s: %d frames at %g fps%s", out, first.num_frames, first.fps,
             f" with {audio_path.name}" if audio_path else ", silent")
    height, width = size
    return PreviewResult(out, first.num_frames, first.fps, options.renderer, audio_path,
                         (height + height % 2, width * len(takes) + (width * len(takes)) % 2))
