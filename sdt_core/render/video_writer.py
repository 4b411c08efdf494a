"""Browser-playable mp4 files with sound: H.264 (yuv420p) + AAC, moov atom first ("faststart"), via PyAV.

PyAV's wheels ship FFmpeg with libx264 and FFmpeg's own AAC encoder, so no system ffmpeg is needed. The file
appears only when it is complete: it is written to a hidden temp file beside the target and renamed; any failure
removes the temp file and leaves an existing file at the target untouched.
"""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SdtError

log = logging.getLogger(__name__)

AAC_FRAME = 1024  # samples per AAC frame
AUDIO_BITRATE = 96_000
X264_OPTIONS = {"preset": "superfast", "crf": "23"}


@dataclass(frozen=True)
class Soundtrack:
    """Mono audio for a video: ``samples`` ``(n,)`` float32 in [-1, 1] at ``sample_rate`` Hz, starting at frame 0."""

    samples: np.ndarray
    sample_rate: int

    @property
    def seconds(self) -> float:
        return len(self.samples) / self.sample_rate


def import_av() -> Any:  # PyAV's module (it has no type information)
    """PyAV, or a clear error saying how to get it."""
    try:
        import av
    except ImportError as exc:
        raise SdtError(f"PyAV is not installed ({exc}): preview videos need it (pip install av; it is one of the "
                       "project's dependencies, so `source scripts/env.sh` installs it)") from exc
    return av


def even_size(height: int, width: int) -> tuple[int, int]:
    """The nearest even dimensions at or above ``(height, width)`` (H.264 in yuv420p needs even sizes)."""
    return height + height % 2, width + width % 2


def _pad_even(frame: np.ndarray) -> np.ndarray:
    """Pad a ``(H, W, 3)`` frame by edge replication to even dimensions."""
    h, w = frame.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return frame
    return np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


class _Muxer:
    """One open mp4 container: a video stream and, with a soundtrack, an AAC stream fed in step with the frames."""

    def __init__(self, av: Any, path: Path, fps: float, size: tuple[int, int], audio: Soundtrack | None) -> None:
        self.av, self.fps, self.audio, self.audio_pos = av, fps, audio, 0
        self.container = av.open(str(path), "w", format="mp4", options={"movflags": "+faststart"})
        self.video = self.container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
        self.video.height, self.video.width = size
        self.video.pix_fmt = "yuv420p"
        self.video.options = dict(X264_OPTIONS)
        self.sound: Any = None
        if audio is not None:
            self.sound = self.container.add_stream("aac", rate=audio.sample_rate)
            self.sound.layout = "mono"
            self.sound.bit_rate = AUDIO_BITRATE

    def add_frame(self, index: int, bgr: np.ndarray) -> None:
        frame = self.av.VideoFrame.from_ndarray(np.ascontiguousarray(bgr), format="bgr24").reformat(format="yuv420p")
        frame.pts = index
        for packet in self.video.encode(frame):
            self.container.mux(packet)
        if self.audio is not None:
            self._add_audio(round((index + 1) / self.fps * self.audio.sample_rate))

    def _add_audio(self, end: int) -> None:
        """Encode the soundtrack up to sample ``end`` (in whole AAC frames, the last one short)."""
        audio = self.audio
        if audio is None:  # no soundtrack: add_frame and finish never call this then
            return
        samples = audio.samples
        end = min(end, len(samples))
        while self.audio_pos < end and (end - self.audio_pos >= AAC_FRAME or end == len(samples)):
            chunk = samples[self.audio_pos : min(self.audio_pos + AAC_FRAME, end)]
            frame = self.av.AudioFrame.from_ndarray(np.ascontiguousarray(chunk[None, :]), format="fltp",
                                                    layout="mono")
            frame.sample_rate, frame.pts = audio.sample_rate, self.audio_pos
            for packet in self.sound.encode(frame):
                self.container.mux(packet)
            self.audio_pos += len(chunk)

    def finish(self) -> None:
        if self.audio is not None:
            self._add_audio(len(self.audio.samples))
        for stream in (self.video, self.sound):
            if stream is not None:
                for packet in stream.encode():
                    self.container.mux(packet)
        self.container.close()


def write_mp4(path: str | Path, frames: Iterable[np.ndarray], *, fps: float, num_frames: int,
              audio: Soundtrack | None = None, progress: Callable[[int, int], None] | None = None) -> Path:
    """Encode ``frames`` (BGR uint8 ``(H, W, 3)``, all of one size) as an mp4 at ``fps``, with ``audio`` if given.

    ``num_frames`` is the count the caller promises (for ``progress`` and the check at the end); the soundtrack
    should last ``num_frames / fps`` seconds (:func:`fit_soundtrack`). Odd sizes are padded to even ones.
    """
    av = import_av()
    path = Path(path)
    if not fps > 0:
        raise SdtError(f"{path}: the frame rate must be positive, got {fps}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".partial.mp4", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    muxer, count = None, 0
    try:
        for count, frame in enumerate(frames, start=1):
            frame = _pad_even(np.asarray(frame, np.uint8))
            if muxer is None:
                muxer = _Muxer(av, tmp, fps, (frame.shape[0], frame.shape[1]), audio)
            muxer.add_frame(count - 1, frame)
            if progress:
                progress(count, num_frames)
        if muxer is None:
            raise SdtError(f"{path}: no frames to write")
        if count != num_frames:
            raise SdtError(f"{path}: {count} frames were drawn, {num_frames} expected")
        muxer.finish()
        tmp.chmod(0o666 & ~_umask())
        tmp.replace(path)
    except BaseException:
        if muxer is not None:
            try:
                muxer.container.close()
            except Exception:  # the first error is the one to report
                log.debug("closing the half-written %s failed too", tmp, exc_info=True)
        tmp.unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def fit_soundtrack(track: Soundtrack, num_frames: int, fps: float) -> Soundtrack:
    """Cut or pad (with silence) ``track`` to last exactly ``num_frames / fps`` seconds."""
    want = round(num_frames / fps * track.sample_rate)
    samples = np.asarray(track.samples, np.float32)[:want]
    if len(samples) < want:
        samples = np.concatenate([samples, np.zeros(want - len(samples), np.float32)])
    return Soundtrack(np.clip(samples, -1.0, 1.0), track.sample_rate)
