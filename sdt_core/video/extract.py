"""A video file -> one raw video for ``sdt prepare``: ``<raw>/<video_id>.npz`` (OpenPose-137 at 15 fps) + ``.wav``.

Pipeline (``docs/video_prepare.md``):

1. Decode with OpenCV (``cv2.VideoCapture``), frame by frame, with each frame's timestamp (``CAP_PROP_POS_MSEC``,
   or index / fps where the container gives none).
2. Resample to 15 fps by time: output frame k (at k / 15 s) is the source frame whose timestamp is nearest (a tie goes
   to the earlier frame). Output frames run while k / 15 s is at most the last frame's timestamp plus half a source
   frame, so a video of N frames at F fps gives about N × 15 / F frames, as ``ffmpeg -r 15`` does (58 frames at
   29.92 fps -> 29). Frames are duplicated below 15 fps and skipped above it; nothing is interpolated.
3. MediaPipe Holistic on each chosen frame (RGB), in order, so it can track (:mod:`.holistic`).
4. Landmarks -> OpenPose-137 pixels with confidences (:mod:`.mapping`); a frame with no pose is
   ``frames_missing``.
5. Audio: a separate speech file (``audio=``, any format ``sdt_core.audio.decode`` reads) or, without one, the
   video's own audio track when PyAV (``av``) is importable; written as 16 kHz mono 16-bit ``<video_id>.wav`` from
   frame 0.

Everything is written atomically (the audio first, then the npz, then ``<video_id>.extract.json``, the report), so
an interrupted run never leaves a half file and ``prepare`` only ever sees complete pairs.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from collections.abc import Generator, Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO, Final, Protocol

import numpy as np

from ..audio.rate import SAMPLE_RATE as MODEL_SAMPLE_RATE
from ..errors import DataError, SdtError
from ..formats.atomic import atomic_write

if TYPE_CHECKING:
    from .mapping import HolisticLandmarks

# Importing this module stays cheap (numpy and the standard library: the command line builds its options from
# add_arguments); audio, OpenCV, tqdm, the mapping and mediapipe are imported where they are used.
FPS: Final = 15  # the raw-video rate prepare needs, sdt_core.dataset.layout.FPS (a test checks they agree)
SAMPLE_RATE: Final = MODEL_SAMPLE_RATE  # the raw videos' speech is at the model's rate

logger = logging.getLogger(__name__)

COMPONENTS: Final = ("pose", "face", "left_hand", "right_hand")
REPORT_SUFFIX: Final = ".extract.json"
AUDIO_SUFFIX: Final = ".wav"
_OTHER_AUDIO: Final = (".flac",)  # prepare wants exactly one audio file per video


class FrameEstimator(Protocol):
    """What :func:`extract_raw_video` needs from a pose estimator (:class:`.holistic.HolisticEstimator`)."""

    def process(self, rgb: np.ndarray) -> HolisticLandmarks: ...

    def close(self) -> None: ...


@dataclass
class ExtractReport:
    """What :func:`extract_raw_video` did; ``to_dict()`` is what ``<video_id>.extract.json`` holds."""

    video_id: str
    video_path: str
    pose_path: str
    audio_path: str
    width: int
    height: int
    source_fps: float  # the container's nominal rate
    frames_decoded: int
    frames_written: int
    fps: float
    detected: dict[str, int] = field(default_factory=dict)  # frames written with pose, face, left_hand, right_hand
    frames_missing: int = 0  # frames written with no person (no pose)
    video_seconds: float = 0.0  # frames_written / fps
    audio_seconds: float = 0.0
    audio_source: str = ""
    estimator: str = ""
    seconds: float = 0.0  # wall-clock time of the whole extraction

    @property
    def detection_rates(self) -> dict[str, float]:
        """Share of the written frames in which each component was detected."""
        n = max(self.frames_written, 1)
        return {k: self.detected.get(k, 0) / n for k in COMPONENTS}

    def to_dict(self) -> dict[str, object]:
        return {**asdict(self), "detection_rates": {k: round(v, 4) for k, v in self.detection_rates.items()}}

    def summary(self) -> str:
        """A few lines for a terminal."""
        rates = ", ".join(f"{k.replace('_', ' ')} {100 * v:.0f} %" for k, v in self.detection_rates.items())
        return (f"{self.video_id}: {self.frames_decoded} frames at {self.source_fps:.2f} fps -> {self.frames_written} "
                f"at {self.fps:g} fps ({self.width}×{self.height}); detected: {rates}; no person in "
                f"{self.frames_missing}\n  wrote {self.pose_path} and {self.audio_path} ({self.audio_seconds:.2f} s "
                f"of audio from {self.audio_source}; video {self.video_seconds:.2f} s) in {self.seconds:.1f} s")


# --- decoding and resampling -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Frame:
    index: int
    time: float  # seconds from the first frame
    bgr: np.ndarray


class _VideoReader:
    """Frames of a video with their timestamps, from ``cv2.VideoCapture``."""

    def __init__(self, path: Path) -> None:
        import cv2

        self._cv2 = cv2
        if not path.is_file():
            raise DataError(f"{path}: video file not found")
        self.cap = cv2.VideoCapture(str(path))
        if not self.cap.isOpened():
            raise DataError(f"{path}: OpenCV cannot open this video (not a video file, or a codec it lacks)")
        self.path = path
        self.cap.set(cv2.CAP_PROP_ORIENTATION_AUTO, 1)  # apply rotation metadata (phone videos)
        fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.nominal_fps = fps if math.isfinite(fps) and 0 < fps < 1000 else 0.0
        count = self.cap.get(cv2.CAP_PROP_FRAME_COUNT)
        self.frame_count = int(count) if math.isfinite(count) and count > 0 else None

    def frames(self) -> Iterator[_Frame]:
        cv2, index, first, last = self._cv2, 0, None, -math.inf
        while True:
            ok, bgr = self.cap.read()
            if not ok or bgr is None:
                return
            msec = self.cap.get(cv2.CAP_PROP_POS_MSEC)
            t = msec / 1000.0 if math.isfinite(msec) else math.nan
            if first is None:
                first = t if math.isfinite(t) else 0.0
            t -= first
            if not (math.isfinite(t) and t > last):  # no usable timestamp: step by the nominal rate
                if not self.nominal_fps:
                    raise DataError(f"{self.path}: frame {index} has no timestamp and the video no frame rate")
                t = max(last, 0.0) + 1.0 / self.nominal_fps if index else 0.0
            yield _Frame(index, t, bgr)
            last = t
            index += 1

    def close(self) -> None:
        self.cap.release()


def resample_times(times: np.ndarray, fps: float, frame_seconds: float) -> np.ndarray:
    """Source frame index for each output frame at ``fps``: the nearest in time, a tie to the earlier frame.

    Args:
        times: increasing timestamps of the source frames in seconds, the first at 0.
        fps: output rate.
        frame_seconds: one source frame's duration; output frames run while k / fps <= last time + half of it.

    This is the batch form of what :func:`extract_raw_video` does while streaming (and is tested against it).
    """
    times = np.asarray(times, dtype=np.float64)
    if times.ndim != 1 or len(times) == 0:
        return np.zeros(0, dtype=np.int64)
    n_out = math.floor((times[-1] + 0.5 * frame_seconds) * fps + 1e-9) + 1
    out_t = np.arange(n_out) / fps
    right = np.clip(np.searchsorted(times, out_t, side="left"), 0, len(times) - 1)
    left = np.clip(right - 1, 0, len(times) - 1)
    pick_left = np.abs(out_t - times[left]) <= np.abs(times[right] - out_t)
    return np.where(pick_left, left, right).astype(np.int64)


class _Resampler:
    """Streaming :func:`resample_times`: push frames in order, get ``(output index, frame)`` pairs back."""

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self.k = 0
        self.prev: _Frame | None = None
        self.deltas: list[float] = []

    def push(self, frame: _Frame) -> Iterator[tuple[int, _Frame]]:
        if self.prev is not None:
            self.deltas.append(frame.time - self.prev.time)
        while self.k / self.fps <= frame.time:
            t = self.k / self.fps
            if self.prev is not None and t - self.prev.time <= frame.time - t:
                yield self.k, self.prev
            else:
                yield self.k, frame
            self.k += 1
        self.prev = frame

    def finish(self, frame_seconds: float) -> Iterator[tuple[int, _Frame]]:
        if self.prev is None:
            return
        while self.k <= (self.prev.time + 0.5 * frame_seconds) * self.fps + 1e-9:  # as resample_times
            yield self.k, self.prev
            self.k += 1


# --- audio -------------------------------------------------------------------------------------------------------


def _write_wav(f: BinaryIO, pieces: Iterable[np.ndarray]) -> int:
    """Write 16 kHz mono float pieces as 16-bit PCM WAV; return the number of samples."""
    import soundfile as sf

    n = 0
    with sf.SoundFile(f, mode="w", samplerate=SAMPLE_RATE, channels=1, format="WAV", subtype="PCM_16") as out:
        for piece in pieces:
            out.write(np.clip(np.asarray(piece, dtype=np.float32), -1.0, 32767 / 32768))
            n += len(piece)
    return n


def _video_track_audio(video: Path) -> Generator[np.ndarray, None, None]:
    """The first audio track of ``video`` as 16 kHz mono float32 pieces, aligned to the first video frame (PyAV)."""
    try:
        import av
    except ImportError as exc:
        raise DataError(f"{video}: no audio file given, and reading the video's own audio track needs PyAV (`pip "
                        "install av`, which scripts/pose_env.sh does); or pass the speech as --audio FILE "
                        "(wav, flac or ogg, starting with the video's first frame)") from exc
    try:
        container = av.open(str(video))
    except (av.FFmpegError, OSError) as exc:
        raise DataError(f"{video}: PyAV cannot open it to read its audio: {exc}") from exc
    return _decode_track(av, container, video)


def _decode_track(av: Any, container: Any, video: Path) -> Generator[np.ndarray, None, None]:
    with container:
        if not container.streams.audio:
            raise DataError(f"{video}: the video has no audio track; pass the speech as --audio FILE (wav, flac or "
                            "ogg, starting with the video's first frame)")
        stream = container.streams.audio[0]
        video_start = 0.0
        if container.streams.video and container.streams.video[0].start_time is not None:
            v = container.streams.video[0]
            video_start = float(v.start_time * v.time_base)
        # resample only: the channels are averaged here, as sdt_core.audio.decode does (FFmpeg's downmix weighs them)
        resampler = av.AudioResampler(format="fltp", rate=SAMPLE_RATE)
        skip = None  # samples to drop (audio starts before the first video frame) or, if negative, to pad

        def convert(frames: list) -> Iterator[np.ndarray]:
            nonlocal skip
            for out in frames:
                piece = out.to_ndarray().astype(np.float32, copy=False).mean(axis=0, dtype=np.float32)
                if skip is None:
                    start = float(out.pts * out.time_base) if out.pts is not None else video_start
                    skip = round((video_start - start) * SAMPLE_RATE)
                    if skip < 0:
                        yield np.zeros(-skip, np.float32)
                        skip = 0
                if skip > 0:
                    cut = min(skip, len(piece))
                    piece, skip = piece[cut:], skip - cut
                if len(piece):
                    yield piece

        try:
            for packet_frame in container.decode(stream):
                yield from convert(resampler.resample(packet_frame))
            yield from convert(resampler.resample(None))
        except av.FFmpegError as exc:
            raise DataError(f"{video}: its audio track cannot be decoded: {exc}") from exc


# --- the extraction ----------------------------------------------------------------------------------------------


def _check_video_id(video_id: str) -> str:
    if not video_id or video_id in (".", "..") or "/" in video_id or "\\" in video_id:
        raise DataError(f"video id {video_id!r} cannot be a file name (it names <raw>/<video_id>.npz)")
    return video_id


def extract_raw_video(video_path: str | Path, raw_dir: str | Path, video_id: str | None = None, *,
                      audio: str | Path | None = None, fps: float = FPS, model_complexity: int = 1,
                      refine_face_landmarks: bool = True, progress: bool = False,
                      estimator: FrameEstimator | None = None) -> ExtractReport:
    """Extract one video into ``raw_dir`` as ``<video_id>.npz`` + ``<video_id>.wav`` (the input of ``prepare``).

    Args:
        video_path: any video OpenCV decodes (mp4, mov, mkv, avi, ...).
        raw_dir: the raw-video folder (created if missing).
        video_id: file stem to write; default the video's stem.
        audio: the speech as a separate file (wav, flac, ogg, mp3), starting at the video's first frame. Without it
            the video's own audio track is read with PyAV if that is importable; no audio at all is a
            :class:`DataError`.
        fps: output frame rate; ``prepare`` needs 15.
        model_complexity: MediaPipe Pose model: 1 (full, in the wheel); 0 (lite) and 2 (heavy) are downloaded by
            mediapipe on first use, which needs a network.
        refine_face_landmarks: use the iris points of the refined face mesh for the pupils (68, 69).
        progress: show a progress bar over the decoded frames.
        estimator: use this instead of a new MediaPipe Holistic graph (any object with ``process(rgb) ->
            HolisticLandmarks``); it is not closed here.

    Returns:
        The :class:`ExtractReport`, also written as ``<video_id>.extract.json``.

    The npz holds ``pose`` ``(N, 3, 137)`` float32 (x, y, confidence, source pixels), ``fps`` (15),
    ``frames_missing`` ``(N,)`` bool (no person found), and for reference ``source_frame`` ``(N,)`` (the decoded
    frame each output frame is), ``detected`` ``(N, 4)`` bool (pose, face, left hand, right hand),
    ``source_fps`` and ``image_size`` (width, height).
    """
    from ..audio.decode import stream_audio

    started = time.perf_counter()
    video_path, raw_dir = Path(video_path), Path(raw_dir)
    video_id = _check_video_id(video_id if video_id is not None else video_path.stem)
    if not (math.isfinite(fps) and fps > 0):
        raise DataError(f"fps must be positive, got {fps}")
    clash = [raw_dir / f"{video_id}{s}" for s in _OTHER_AUDIO if (raw_dir / f"{video_id}{s}").exists()]
    if clash:
        raise DataError(f"{clash[0]} exists: prepare would find two audio files for {video_id!r}; remove it or "
                        "choose another video id")
    # Check the audio before the long part: stream_audio probes the file at once; a video's track is opened now.
    audio_pieces = stream_audio(audio) if audio is not None else _Prefetched(_video_track_audio(video_path))
    audio_source = f"file {audio}" if audio is not None else f"the audio track of {video_path}"
    pose_path, audio_path = raw_dir / f"{video_id}.npz", raw_dir / f"{video_id}{AUDIO_SUFFIX}"
    try:
        reader = _VideoReader(video_path)
        try:
            own = estimator is None
            if estimator is None:
                from .holistic import HolisticEstimator

                estimator = HolisticEstimator(model_complexity=model_complexity,
                                              refine_face_landmarks=refine_face_landmarks)
            try:
                poses, detected, source_frame, frames_decoded, size = _run(reader, estimator, fps, progress)
            finally:
                if own:
                    estimator.close()
        finally:
            reader.close()
        if not len(poses):
            raise DataError(f"{video_path}: no frame could be decoded")
        n_audio = _save_audio(audio_path, audio_pieces, audio_source)
    finally:
        audio_pieces.close()  # the audio file or container, if an error came first
    width, height = size
    missing = ~detected[:, 0]
    report = ExtractReport(
        video_id=video_id, video_path=str(video_path), pose_path=str(pose_path), audio_path=str(audio_path),
        width=width, height=height, source_fps=reader.nominal_fps, frames_decoded=frames_decoded,
        frames_written=len(poses), fps=float(fps),
        detected={k: int(detected[:, i].sum()) for i, k in enumerate(COMPONENTS)},
        frames_missing=int(missing.sum()), video_seconds=len(poses) / fps, audio_seconds=n_audio / SAMPLE_RATE,
        audio_source=audio_source,
        estimator=_describe(estimator))
    arrays = {"pose": np.stack(poses).astype(np.float32), "fps": np.array(float(fps)), "frames_missing": missing,
              "source_frame": np.asarray(source_frame, np.int64), "detected": detected,
              "source_fps": np.array(reader.nominal_fps), "image_size": np.array([width, height], np.int64)}
    atomic_write(pose_path, lambda f: np.savez_compressed(f, **arrays))
    if abs(report.video_seconds - report.audio_seconds) > 1.0:
        logger.warning("%s: the video covers %.2f s but the audio %.2f s; both must start at the first frame",
                       video_id, report.video_seconds, report.audio_seconds)
    report.seconds = time.perf_counter() - started
    atomic_write(raw_dir / f"{video_id}{REPORT_SUFFIX}",
                 lambda f: f.write((json.dumps(report.to_dict(), indent=1) + "\n").encode("utf-8")))
    logger.info("%s", report.summary())
    return report


class _Prefetched:
    """A generator started now, so that its errors surface now; iterates over all of it, first piece included."""

    def __init__(self, pieces: Generator[np.ndarray, None, None]) -> None:
        self._pieces = pieces
        self._first = next(pieces, None)

    def __iter__(self) -> _Prefetched:
        return self

    def __next__(self) -> np.ndarray:
        if self._first is not None:
            first, self._first = self._first, None
            return first
        return next(self._pieces)

    def close(self) -> None:
        self._first = None
        self._pieces.close()


def _save_audio(path: Path, pieces: Iterable[np.ndarray], source: str) -> int:
    counted = []

    def write(f: BinaryIO) -> None:
        n = _write_wav(f, pieces)
        if not n:
            raise DataError(f"{source}: no audio samples")
        counted.append(n)

    atomic_write(path, write)
    return counted[0]


def _describe(estimator: object) -> str:
    from .holistic import MEDIAPIPE_VERSION, HolisticEstimator

    if isinstance(estimator, HolisticEstimator):
        return (f"mediapipe {MEDIAPIPE_VERSION} Holistic, model_complexity={estimator.model_complexity}, "
                f"refine_face_landmarks={estimator.refine_face_landmarks}")
    return type(estimator).__name__


def _run(reader: _VideoReader, estimator: FrameEstimator, fps: float, progress: bool,
         ) -> tuple[list[np.ndarray], np.ndarray, list[int], int, tuple[int, int]]:
    import cv2
    from tqdm import tqdm

    from .mapping import to_openpose137

    poses: list[np.ndarray] = []
    detected: list[tuple[bool, ...]] = []
    source: list[int] = []
    size: tuple[int, int] | None = None
    cache: tuple[int, np.ndarray, tuple[bool, ...]] | None = None  # the last frame run, for duplicates
    resampler = _Resampler(fps)
    decoded = 0

    def emit(frame: _Frame) -> None:
        nonlocal cache, size
        height, width = frame.bgr.shape[:2]
        if size is None:
            size = (width, height)
        elif size != (width, height):
            raise DataError(f"{reader.path}: frame {frame.index} is {width}×{height}, the first was "
                            f"{size[0]}×{size[1]}")
        if cache is None or cache[0] != frame.index:
            landmarks = estimator.process(cv2.cvtColor(frame.bgr, cv2.COLOR_BGR2RGB))
            cache = (frame.index, to_openpose137(landmarks, width, height), landmarks.detected)
        poses.append(cache[1])
        detected.append(cache[2])
        source.append(frame.index)

    with tqdm(total=reader.frame_count, unit="frame", desc=f"holistic {reader.path.name}",
              disable=not progress) as bar:
        for frame in reader.frames():
            decoded += 1
            for _, chosen in resampler.push(frame):
                emit(chosen)
            bar.update(1)
    deltas = np.asarray(resampler.deltas)
    frame_seconds = (1.0 / reader.nominal_fps if reader.nominal_fps else
                     float(np.median(deltas)) if len(deltas) else 1.0 / fps)
    for _, chosen in resampler.finish(frame_seconds):
        emit(chosen)
    det = np.array(detected, dtype=bool).reshape(-1, len(COMPONENTS))
    return poses, det, source, decoded, size or (0, 0)


# --- command line ------------------------------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``sdt prepare-video`` / ``python -m sdt_core.video.extract`` (imports nothing heavy)."""
    parser.add_argument("video", help="the video file (anything OpenCV decodes: mp4, mov, mkv, ...)")
    parser.add_argument("--raw", required=True, help="raw-video folder to write <id>.npz and <id>.wav into")
    parser.add_argument("--audio", help="the speech as a separate file (wav, flac, ogg), starting at the video's "
                                        "first frame; default: the video's own audio track (needs PyAV)")
    parser.add_argument("--id", dest="video_id", help="video id, the files' stem (default: the video's stem)")
    parser.add_argument("--model-complexity", type=int, choices=(0, 1, 2), default=1,
                        help="MediaPipe Pose model: 1 (default, works offline); 0 (lite) and 2 (heavy) are "
                             "downloaded by mediapipe on first use")
    parser.add_argument("--no-iris", action="store_true",
                        help="plain 468-point face mesh: pupils from the eye corners instead of the iris model")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run an extraction from parsed :func:`add_arguments` options; print the report as one JSON line."""
    report = extract_raw_video(args.video, args.raw, args.video_id, audio=args.audio,
                               model_complexity=args.model_complexity, refine_face_landmarks=not args.no_iris,
                               progress=not args.quiet)
    print(json.dumps({"pose": report.pose_path, "audio": report.audio_path, "frames": report.frames_written,
                      "fps": report.fps, "detection_rates": report.to_dict()["detection_rates"]}))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m sdt_core.video.extract VIDEO --raw DIR [--audio FILE]``; exit 2 on a data error."""
    parser = add_arguments(argparse.ArgumentParser(
        prog="python -m sdt_core.video.extract",
        description="video -> raw keypoints (MediaPipe Holistic, OpenPose-137 at 15 fps) + 16 kHz audio for "
                    "`sdt prepare`"))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    try:
        return run(args)
    except SdtError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
