"""Windows for audio of any length, without torch: the plan, the sample buffer and the cross-fade blending.

The audio arrives as a stream of blocks at the model's sample rate (16 kHz). Each window of ``window`` frames
(24 s by default) goes through a model on its own; consecutive windows overlap by at least ``overlap`` frames and
are cross-faded there with a raised-cosine ramp. Only the current window's samples and the not-yet-final tail are
held, so memory does not grow with the audio beyond the output keypoints themselves. Frame and sample rates are the
model's (``config.audio``); the defaults are the reference's (15 fps, 16 kHz), for callers without a model.

Both generators drive this module: the torch core (``windows.py``) and the numpy engine
(``sdt_core.numpy_engine``), each with its own ``infer`` callable, so the two cut and blend long audio identically.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from ..audio.rate import SAMPLE_RATE
from ..models.config import AudioConfig
from .template_drift import HOLD_JITTER, TemplateDrift

REFERENCE_FPS = AudioConfig().fps  # 15: the default frame rate where no model is at hand
MIN_WINDOW_FRAMES = 64  # shorter audio is padded with silence to one training-clip length, then cropped
DRIFT_CONTEXT_S = 2.0  # audio a drifting take's stretch sees past each of its ends

ProgressFn = Callable[[int], None]  # called with the number of frames finished so far
# (samples (N,), frames, template (C,) or None) -> raw output (frames, 2K)
InferFn = Callable[[np.ndarray, int, "np.ndarray | None"], np.ndarray]


@dataclass(frozen=True)
class WindowConfig:
    """Window length and minimum overlap in keypoint frames (at the reference's 15 fps, 360 frames are 24 s, the
    reference demo's longest window)."""

    window: int = 360  # 24 s, the reference demo's longest input
    overlap: int = 30  # 2 s

    def __post_init__(self) -> None:
        if self.window < MIN_WINDOW_FRAMES:
            raise ValueError(f"window must be at least {MIN_WINDOW_FRAMES} frames, got {self.window}")
        if not 1 <= self.overlap <= self.window // 2:
            raise ValueError(f"overlap must be within 1..{self.window // 2} frames, got {self.overlap}")

    @property
    def hop(self) -> int:
        return self.window - self.overlap


def frame_to_sample(frame: int, fps: int = REFERENCE_FPS, sample_rate: int = SAMPLE_RATE) -> int:
    """First audio sample of keypoint frame ``frame`` (at 15 fps and 16 kHz, frame f covers samples
    [f·1066.67, (f+1)·1066.67))."""
    return frame * sample_rate // fps


def frames_in(samples: int, fps: int = REFERENCE_FPS, sample_rate: int = SAMPLE_RATE) -> int:
    """Keypoint frames in ``samples`` samples, as the reference counts them: floor(samples · fps / sample rate)."""
    return samples * fps // sample_rate


class _SampleBuffer:
    """Holds the samples of the stream from ``offset`` on; earlier samples are dropped."""

    def __init__(self, blocks: Iterable[np.ndarray]) -> None:
        self._blocks: Iterator[np.ndarray] = iter(blocks)
        self._chunks: list[np.ndarray] = []
        self.offset = 0  # stream index of the first held sample
        self.held = 0
        self.exhausted = False

    @property
    def end(self) -> int:
        return self.offset + self.held

    def fill_to(self, sample: int) -> bool:
        """Read until ``sample`` samples of the stream are available; False if the stream ends first."""
        while self.end < sample and not self.exhausted:
            block = next(self._blocks, None)
            if block is None:
                self.exhausted = True
            elif block.size:
                self._chunks.append(np.asarray(block, np.float32))
                self.held += block.size
        return self.end >= sample

    def read_all(self) -> None:
        while not self.exhausted:
            self.fill_to(self.end + 1)

    def take(self, lo: int, hi: int) -> np.ndarray:
        data = np.concatenate(self._chunks) if len(self._chunks) != 1 else self._chunks[0]
        self._chunks = [data]
        return data[lo - self.offset : hi - self.offset]

    def drop_before(self, sample: int) -> None:
        if sample <= self.offset:
            return
        data = np.concatenate(self._chunks) if self._chunks else np.zeros(0, np.float32)
        cut = min(sample - self.offset, data.size)
        self._chunks, self.offset, self.held = [data[cut:]], self.offset + cut, data.size - cut


def _crossfade(length: int) -> np.ndarray:
    """Weights of the incoming window over an overlap of ``length`` frames, rising from ~0 to ~1."""
    t = (np.arange(length) + 0.5) / length
    return (0.5 - 0.5 * np.cos(np.pi * t)).astype(np.float32)


class _Blender:
    """Joins window outputs ``(T, 242)``: frames before the newest window's start are final and emitted."""

    def __init__(self) -> None:
        self.done: list[np.ndarray] = []
        self.tail: np.ndarray | None = None
        self.tail_start = 0

    @property
    def finished(self) -> int:
        return self.tail_start

    def add(self, start: int, out: np.ndarray) -> None:
        if self.tail is None:
            self.tail, self.tail_start = out, start
            return
        tail_end = self.tail_start + len(self.tail)
        overlap = tail_end - start
        if not 0 < overlap <= len(out):
            raise AssertionError(f"windows must overlap: tail ends at {tail_end}, new window starts at {start}")
        keep = start - self.tail_start
        self.done.append(self.tail[:keep])
        w = _crossfade(overlap)[:, None]
        blended = (1 - w) * self.tail[keep:] + w * out[:overlap]
        self.tail, self.tail_start = np.concatenate([blended, out[overlap:]]), start

    def result(self) -> np.ndarray:
        parts = [*self.done, self.tail] if self.tail is not None else self.done
        return np.concatenate(parts) if parts else np.zeros((0, 0), np.float32)


def run_padded(infer: InferFn, wave: np.ndarray, frames: int, template: np.ndarray | None,
               fps: int = REFERENCE_FPS, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """``infer`` on one window with ``template``; a window under :data:`MIN_WINDOW_FRAMES` is padded with silence,
    then cropped."""
    if wave.size < frame_to_sample(frames, fps, sample_rate) - sample_rate // fps:
        raise AssertionError(f"a window of {frames} frames got {wave.size} samples: the plan read past its audio")
    padded = frames
    if frames < MIN_WINDOW_FRAMES:
        padded = MIN_WINDOW_FRAMES
        wave = np.concatenate([wave, np.zeros(frame_to_sample(padded, fps, sample_rate) - wave.size, np.float32)])
    return infer(np.ascontiguousarray(wave), padded, template)[:frames]  # (frames, 2K)


def window_length(total_frames: int, cfg: WindowConfig) -> int:
    """Length of the windows for ``total_frames``: the fewest windows of at most ``cfg.window`` frames that
    overlap by at least ``cfg.overlap``, made as short as that count allows so that little audio is processed
    twice (60 s = 900 frames with the defaults: 3 windows of 320 frames, 960 frames in all).
    """
    if total_frames <= cfg.window:
        return total_frames
    n = math.ceil((total_frames - cfg.overlap) / cfg.hop)
    return max(math.ceil((total_frames + (n - 1) * cfg.overlap) / n), MIN_WINDOW_FRAMES)


def generate_windows(infer: InferFn, blocks: Iterable[np.ndarray], *, fps: int, expected_samples: int,
                     template: np.ndarray | TemplateDrift | None = None, windows: WindowConfig | None = None,
                     progress: ProgressFn | None = None, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """Stream of mono blocks at ``sample_rate`` -> the blended raw output ``(F, 2K)`` of ``infer`` over every
    window (``fps`` and ``sample_rate``: the model's).

    Args:
        infer: one window's samples, frame count and template -> its raw output ``(frames, 2K)`` (see
            :func:`run_padded`).
        expected_samples: the stream's length as probed from the file. It sets the window length; the
            stream itself decides how many windows run, and the last one is placed flush with its true end.
            (An estimate within one window that turns out long is generated as one window.)
        template: the take's template vector (None for a model without one), or a drifting style
            (:func:`generate_drifting`, whose windows follow its stretches: ``windows`` does not apply to it).

    Audio that fits one window goes through ``infer`` whole, exactly as the reference's demo does.
    """
    if isinstance(template, TemplateDrift):
        return generate_drifting(infer, blocks, template, fps=fps, progress=progress, sample_rate=sample_rate)
    windows = windows or WindowConfig()
    planned = frames_in(expected_samples, fps, sample_rate)
    length = window_length(planned, windows)
    step = length - windows.overlap
    buf, blend = _SampleBuffer(blocks), _Blender()

    def run(start: int, frames: int) -> None:
        lo, hi = frame_to_sample(start, fps, sample_rate), frame_to_sample(start + frames, fps, sample_rate)
        blend.add(start, run_padded(infer, buf.take(lo, hi), frames, template, fps, sample_rate))
        buf.drop_before(lo)
        if progress:
            progress(blend.finished)

    start = 0
    # Full windows while more audio follows them; the stream, not the estimate, decides when to stop.
    while planned > windows.window and buf.fill_to(frame_to_sample(start + length, fps, sample_rate) + 1):
        run(start, length)
        start += step
    buf.read_all()
    total = frames_in(buf.end, fps, sample_rate)
    if total == 0:
        raise ValueError("the audio is shorter than one keypoint frame")
    if blend.tail is None:  # one window holds it all: the whole audio at once, as the reference's demo does
        blend.add(0, run_padded(infer, buf.take(0, buf.end), total, template, fps, sample_rate))
    elif blend.tail_start + len(blend.tail) < total:  # the last window, flush with the end
        start = max(total - length, blend.tail_start + 1)
        run(start, total - start)
    if progress:
        progress(total)
    return blend.result()  # (F, 2K)


def _widen(lo: int, hi: int, total: int | None, length: int) -> tuple[int, int]:
    """``[lo, hi)`` (within ``[0, total)``) grown to at least ``length`` frames, evenly on both sides as far as
    ``[0, total)`` allows: ``lo`` moves back by less than ``length``."""
    grow = max(0, length - (hi - lo))
    lo = max(0, lo - grow // 2)
    hi = max(hi, lo + length)
    if total is not None and hi > total:
        lo, hi = max(0, lo - (hi - total)), total
    return lo, hi


def generate_drifting(infer: InferFn, blocks: Iterable[np.ndarray], drift: TemplateDrift, *, fps: int,
                      progress: ProgressFn | None = None, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
    """A drifting take: each of ``drift``'s rows generated with a fixed template over its own stretch, the
    stretches cross-faded into each other (raised cosine over the drift's ease, at least one frame).

    Each stretch runs as one window reaching at least :data:`DRIFT_CONTEXT_S` seconds past both of its ends, so
    every row's gestures come out as strong as in a take of that row alone: a template track fed to one window
    would be averaged over the network's wide receptive field instead. Every window has the same length (the
    longest stretch's with its context; less only where the audio is shorter), so ``WindowConfig`` does not apply.
    """
    context = round(DRIFT_CONTEXT_S * fps)
    ease = max(1, round(drift.ease_s * fps))
    half = ease // 2
    # Every stretch's window has one length (the longest stretch's, with its context): the torch path then plans
    # its kernels once, where windows of varying length made it plan them anew for each (12x slower for 60 s).
    # (+ 2 frames: the change times are rounded to frames)
    length = max(MIN_WINDOW_FRAMES, math.ceil(drift.hold_s * (1 + HOLD_JITTER) * fps) + ease + 2 * context + 2)
    buf, blend = _SampleBuffer(blocks), _Blender()
    total: int | None = None
    seg_start, k = 0, 0  # frame where row k takes over (before its fade in), and k
    while total is None or seg_start < total:
        change = drift.change_frame(k, fps)  # row k + 1 takes over here
        seg_end = change - half + ease  # row k is used until its fade out ends
        lo, hi = (max(0, seg_start - half - context) if k else 0), seg_end + context
        if total is None:
            lo, hi = _widen(lo, hi, None, length)
            if not buf.fill_to(frame_to_sample(hi, fps, sample_rate) + 1):  # the stream ends within this window
                total = frames_in(buf.end, fps, sample_rate)
                if total == 0:
                    raise ValueError("the audio is shorter than one keypoint frame")
        if total is not None:
            lo, hi = _widen(lo, min(hi, total), total, length)
        out = run_padded(infer, buf.take(frame_to_sample(lo, fps, sample_rate), frame_to_sample(hi, fps,
                         sample_rate)), hi - lo, drift.row_vector(k), fps, sample_rate)
        first = max(0, seg_start - half) if k else 0
        last = min(seg_end, hi)
        blend.add(first, out[first - lo:last - lo])
        # The next stretch's window starts at change - half - context, or up to one window length earlier.
        buf.drop_before(frame_to_sample(max(0, change - half - context - length), fps, sample_rate))
        if progress:
            progress(blend.finished)
        seg_start, k = change, k + 1
    if progress:
        progress(total)
    return blend.result()[:total]  # (F, 2K)
