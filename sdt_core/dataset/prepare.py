"""Raw per-video keypoints + audio -> the SDT training layout (clips, ``processed_137.csv``, ``stats.json``).

Follows the reference preprocessing (ShenhanQian/SpeechDrivesTemplates @ 7d2232a, ``data_preprocess/2_2`` to ``4_2``;
digest §2.7), written fresh:

1. Clean: drop frames with no single person, frames where any used point is undetected (x <= 3 and y <= 3, the
   reference rule), and frames whose shoulder width is more than 50 % off the video's median (a detector swap or
   glitch; our addition, the paper's Appendix A only says bad poses were removed).
2. Rescale each video's x and y about the image origin so its mean shoulder width is Oliver's 331.085 px.
3. Cut 64-frame windows every 5 frames; a window containing a dropped frame is skipped (no interpolation).
4. Split each video in time: first 80 % of its clips train, the next 13 idle (13 × 5 = 65 > 64 frames, so no frame
   or audio sample is shared), the rest dev.
5. Mean/std over the train clips in the hierarchical and global neck-relative 121 spaces, float64.

Raw input, one pair per video in ``raw_dir``: ``<video>.npz`` with ``pose`` ``(N, 3, 137)`` (x, y, confidence per
frame, OpenPose-137 order, source pixels), ``fps`` (must be 15), optional ``frames_missing`` ``(N,)`` bool and
``people`` ``(N,)`` int (detected persons per frame); frames with no detection may instead be all-NaN. Audio:
``<video>.wav`` or ``<video>.flac``, any sample rate or channel count, starting at frame 0.
"""

from __future__ import annotations

import json
import logging
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from enum import IntEnum
from pathlib import Path
from typing import Final

import numpy as np
from tqdm import tqdm

from ..audio.decode import load_audio, probe_audio
from ..errors import ConfigError, DataError, SdtError
from ..formats.atomic import atomic_write
from ..keypoints import (
    FROM_137,
    L_SHOULDER,
    NUM_OPENPOSE_POINTS,
    OPENPOSE_NECK,
    R_SHOULDER,
    REFERENCE_SHOULDER_WIDTH_PX,
    SpeakerStats,
    from_openpose137,
    shoulder_width,
    to_hierarchical,
)
from .layout import (
    CLIP_SAMPLES,
    FPS,
    INDEX_NAME,
    MAX_PAD_SAMPLES,
    NUM_FRAMES,
    SAMPLE_RATE,
    STATS_NAME,
    ClipRecord,
    clip_filename,
    speaker_dir,
    write_clip,
    write_index,
    write_stats,
)

logger = logging.getLogger(__name__)

# Oliver's raw mean shoulder width (2_3_rescale_shoulder_width.py has 331.0850066245443).
TARGET_SHOULDER_WIDTH_PX: Final = 331.085
REPORT_NAME: Final = "prepare_report.json"
AUDIO_SUFFIXES: Final = (".wav", ".flac")
# The points a frame needs: the neck every point is measured from, then the 121 kept points.
USED_137: Final = (OPENPOSE_NECK, *FROM_137)
_OPENPOSE_R_SHOULDER, _OPENPOSE_L_SHOULDER = FROM_137[R_SHOULDER], FROM_137[L_SHOULDER]


class DropReason(IntEnum):
    """Why a frame was dropped; each dropped frame gets the first reason that applies, in this order."""

    KEPT = 0
    NO_PERSON = 1  # frames_missing, people != 1, or an all-NaN frame
    UNDETECTED = 2  # a used point at (<= 3, <= 3) or non-finite
    OUTLIER = 3  # shoulder width more than max_shoulder_deviation off the video's median

    @property
    def label(self) -> str:
        return {1: "no_person", 2: "undetected_points", 3: "outlier"}.get(self.value, "kept")


@dataclass(frozen=True)
class PrepareConfig:
    """Knobs of :func:`prepare_speaker`; the defaults are the reference's except ``start_frame`` (it used 80)."""

    start_frame: int = 0  # first window start, frames
    stride: int = 5  # frames between window starts (the reference's FPS // 3)
    train_fraction: float = 0.8  # of each video's clips, the first int(n × fraction) are train
    idle_clips: int = 13  # clips between train and dev; idle_clips × stride must reach 64 frames
    undetected_px: float = 3.0  # a point with x <= this and y <= this is undetected (OpenPose writes 0, 0)
    max_shoulder_deviation: float = 0.5  # relative to the video's median shoulder width
    target_shoulder_width: float = TARGET_SHOULDER_WIDTH_PX  # px, each video's mean after rescaling
    min_std: float = 1e-3  # px; smaller standard deviations are raised to this (a constant coordinate)

    def __post_init__(self) -> None:
        if self.start_frame < 0 or self.stride < 1:
            raise ConfigError(f"start_frame must be >= 0 and stride >= 1, got {self.start_frame} and {self.stride}")
        if not 0 < self.train_fraction <= 1:
            raise ConfigError(f"train_fraction must be in (0, 1], got {self.train_fraction}")
        if self.idle_clips * self.stride < NUM_FRAMES:
            raise ConfigError(f"idle_clips × stride = {self.idle_clips} × {self.stride} is under {NUM_FRAMES} frames: "
                              "train and dev clips would share frames")
        if not (self.max_shoulder_deviation > 0 and self.target_shoulder_width > 0 and self.min_std > 0):
            raise ConfigError("max_shoulder_deviation, target_shoulder_width and min_std must be positive, got "
                              f"{self.max_shoulder_deviation}, {self.target_shoulder_width}, {self.min_std}")


@dataclass(frozen=True)
class RawVideo:
    """One raw video: ``pose`` ``(N, 3, 137)`` float64 source pixels, ``no_person`` ``(N,)`` bool, ``audio`` 16 kHz."""

    video_id: str
    pose: np.ndarray
    no_person: np.ndarray
    audio: np.ndarray
    pose_path: Path
    audio_path: Path


@dataclass
class VideoReport:
    """What :func:`prepare_speaker` did with one video."""

    video_id: str
    frames: int
    frames_dropped: dict[str, int]  # no_person, undetected_points, outlier
    shoulder_width_px: float | None  # mean over kept frames, before rescaling
    scale: float | None  # applied to x and y
    windows_skipped: dict[str, int]  # dropped_frames, short_audio
    clips: dict[str, int]  # train, idle, dev
    pose_seconds: float
    audio_seconds: float

    @property
    def frames_kept(self) -> int:
        return self.frames - sum(self.frames_dropped.values())


@dataclass
class PrepareReport:
    """The whole run; ``to_dict()`` is what ``prepare_report.json`` holds."""

    speaker: str
    speaker_dir: Path
    config: PrepareConfig
    videos: list[VideoReport] = field(default_factory=list)
    scale_factor: float | None = None  # the speaker's, from the statistics; None until they exist

    def clips(self) -> dict[str, int]:
        return {s: sum(v.clips[s] for v in self.videos) for s in ("train", "idle", "dev")}

    def frames_dropped(self) -> dict[str, int]:
        return {r.label: sum(v.frames_dropped[r.label] for v in self.videos) for r in list(DropReason)[1:]}

    def to_dict(self) -> dict[str, object]:
        return {"speaker": self.speaker, "index": INDEX_NAME, "stats": STATS_NAME, "config": asdict(self.config),
                "scale_factor": self.scale_factor,
                "totals": {"videos": len(self.videos), "frames": sum(v.frames for v in self.videos),
                           "frames_kept": sum(v.frames_kept for v in self.videos),
                           "frames_dropped": self.frames_dropped(), "clips": self.clips()},
                "videos": [{**asdict(v), "frames_kept": v.frames_kept} for v in self.videos]}

    def summary(self) -> str:
        """A few lines for a terminal."""
        lines = [f"{self.speaker}: {len(self.videos)} videos -> {self.speaker_dir}"]
        for v in self.videos:
            dropped = ", ".join(f"{k} {n}" for k, n in v.frames_dropped.items() if n) or "none"
            lines.append(f"  {v.video_id}: {v.frames} frames, dropped {dropped}; clips train {v.clips['train']}, "
                         f"idle {v.clips['idle']}, dev {v.clips['dev']}")
        c = self.clips()
        scale = "none" if self.scale_factor is None else f"{self.scale_factor:.4f}"
        lines.append(f"total clips: train {c['train']}, idle {c['idle']}, dev {c['dev']}; scale_factor {scale}")
        return "\n".join(lines)


# --- raw input ---------------------------------------------------------------------------------------------------


def find_raw_videos(raw_dir: str | Path) -> list[tuple[str, Path, Path]]:
    """``(video_id, npz, audio)`` for every ``<video>.npz`` in ``raw_dir``, sorted; every npz needs one audio file."""
    raw_dir = Path(raw_dir)
    if not raw_dir.is_dir():
        raise DataError(f"{raw_dir}: raw videos folder not found")
    found, problems = [], []
    for npz in sorted(raw_dir.glob("*.npz")):
        audio = [npz.with_suffix(s) for s in AUDIO_SUFFIXES if npz.with_suffix(s).is_file()]
        if len(audio) == 1:
            found.append((npz.stem, npz, audio[0]))
        else:
            problems.append(f"{npz}: expected one audio file {npz.stem}.wav or {npz.stem}.flac beside it, "
                            f"found {[a.name for a in audio]}")
    if problems:
        raise DataError("raw videos: " + "; ".join(problems))
    if not found:
        raise DataError(f"{raw_dir}: no raw videos (<video>.npz with pose and fps, plus <video>.wav|.flac)")
    return found


def _frame_mask(npz: np.lib.npyio.NpzFile, key: str, n: int, where: str, convert: Callable) -> np.ndarray | None:
    if key not in npz.files:
        return None
    value = np.asarray(npz[key])
    if value.shape != (n,):
        raise DataError(f"{where}: {key!r} has shape {value.shape}, expected ({n},) (one value per frame)")
    return convert(value)


def _load_pose(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``pose`` ``(N, 3, 137)`` float64 and the ``(N,)`` no-person mask from a raw npz."""
    try:
        with np.load(path, allow_pickle=False) as npz:
            if "pose" not in npz.files or "fps" not in npz.files:
                raise DataError(f"{path}: raw video npz needs 'pose' (N, 3, 137) and 'fps' (15); has {npz.files}")
            pose, fps = np.asarray(npz["pose"]), np.asarray(npz["fps"])
            if pose.ndim != 3 or pose.shape[1:] != (3, NUM_OPENPOSE_POINTS) or len(pose) == 0:
                raise DataError(f"{path}: 'pose' has shape {pose.shape}, expected (N, 3, 137) with N >= 1")
            if fps.size != 1 or not np.isclose(float(fps.reshape(-1)[0]), FPS):
                raise DataError(f"{path}: 'fps' is {fps.tolist()}; the model works at {FPS} fps (resample first)")
            missing = _frame_mask(npz, "frames_missing", len(pose), str(path), lambda v: v.astype(bool))
            people = _frame_mask(npz, "people", len(pose), str(path), lambda v: v.astype(np.int64) != 1)
    except DataError:
        raise
    except (OSError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(f"{path}: not a readable raw video npz: {exc}") from exc
    pose = pose.astype(np.float64)
    no_person = ~np.isfinite(pose[:, :2]).any(axis=(1, 2))
    for mask in (missing, people):
        if mask is not None:
            no_person |= mask
    return pose, no_person


def _check_inputs(videos: list[tuple[str, Path, Path]]) -> None:
    """Read every raw npz and probe every audio file, and raise one :class:`DataError` listing all problems."""
    problems = []
    for video_id, npz, audio in videos:
        try:
            _load_pose(npz)
            probe_audio(audio)
        except SdtError as exc:
            problems.append(f"raw video {video_id}: {exc}")
    if problems:
        raise DataError("; ".join(problems))


def load_raw_video(video_id: str, pose_path: str | Path, audio_path: str | Path) -> RawVideo:
    """Read and check one raw video's keypoints and audio (decoded to 16 kHz mono)."""
    pose, no_person = _load_pose(Path(pose_path))
    try:
        audio = load_audio(audio_path)
    except SdtError as exc:
        raise DataError(f"raw video {video_id}: {exc}") from exc
    return RawVideo(video_id, pose, no_person, audio, Path(pose_path), Path(audio_path))


# --- cleaning, rescaling, windows, split -------------------------------------------------------------------------


def classify_frames(pose: np.ndarray, no_person: np.ndarray, config: PrepareConfig) -> np.ndarray:
    """Per-frame :class:`DropReason` codes ``(N,)`` uint8 for ``pose`` ``(N, 3, 137)`` and ``no_person`` ``(N,)``."""
    reasons = np.where(no_person, DropReason.NO_PERSON, DropReason.KEPT).astype(np.uint8)
    xy = pose[:, :2, USED_137]  # (N, 2, 122)
    with np.errstate(invalid="ignore"):
        undetected = ((xy[:, 0] <= config.undetected_px) & (xy[:, 1] <= config.undetected_px)).any(axis=1)
    undetected |= ~np.isfinite(xy).all(axis=(1, 2))
    reasons[(reasons == DropReason.KEPT) & undetected] = DropReason.UNDETECTED
    candidates = reasons == DropReason.KEPT
    if candidates.any():
        width = _shoulder_width_137(pose)
        median = float(np.median(width[candidates]))
        with np.errstate(invalid="ignore"):
            outlier = np.abs(width - median) > config.max_shoulder_deviation * median
        reasons[candidates & outlier] = DropReason.OUTLIER
    return reasons


def _shoulder_width_137(pose: np.ndarray) -> np.ndarray:
    """``(N, 3, 137)`` -> ``(N,)`` distance between OpenPose points 2 and 5."""
    return np.linalg.norm(pose[:, :2, _OPENPOSE_R_SHOULDER] - pose[:, :2, _OPENPOSE_L_SHOULDER], axis=1)


def rescale_shoulder_width(pose: np.ndarray, kept: np.ndarray, target: float = TARGET_SHOULDER_WIDTH_PX,
                           ) -> tuple[np.ndarray, float]:
    """Scale x and y (not the confidence) about the origin so the mean shoulder width over ``kept`` is ``target``.

    Args:
        pose: ``(N, 3, 137)`` source pixels.
        kept: ``(N,)`` bool, the frames the mean is taken over (at least one).

    Returns:
        The rescaled ``(N, 3, 137)`` float64 copy and the scale applied.
    """
    width = float(np.mean(_shoulder_width_137(pose[kept])))
    if not width > 0:
        raise DataError(f"mean shoulder width over the kept frames is {width} px; the shoulders cannot be rescaled")
    scale = target / width
    out = np.array(pose, dtype=np.float64)
    out[:, :2] *= scale
    return out, scale


def window_starts(kept: np.ndarray, config: PrepareConfig) -> tuple[list[int], int]:
    """Window starts (every ``stride`` frames from ``start_frame``) whose 64 frames are all kept, and the number of
    fitting windows skipped because they contain a dropped frame."""
    starts, skipped = [], 0
    for t0 in range(config.start_frame, len(kept) - NUM_FRAMES + 1, config.stride):
        if kept[t0 : t0 + NUM_FRAMES].all():
            starts.append(t0)
        else:
            skipped += 1
    return starts, skipped


def audio_span(t0: int) -> tuple[int, int]:
    """Sample range ``[a0, a0 + 68266)`` of the window starting at frame ``t0``, 16 kHz from frame 0."""
    a0 = t0 * SAMPLE_RATE // FPS
    return a0, a0 + CLIP_SAMPLES


def split_labels(n_clips: int, config: PrepareConfig) -> list[str]:
    """Labels of one video's clips in time order: ``int(n × train_fraction)`` train, ``idle_clips`` idle, then dev."""
    n_train = int(n_clips * config.train_fraction)
    n_idle = min(config.idle_clips, n_clips - n_train)
    return ["train"] * n_train + ["idle"] * n_idle + ["dev"] * (n_clips - n_train - n_idle)


# --- statistics --------------------------------------------------------------------------------------------------


class _Moments:
    """Weighted mean and M2 of ``(121, 2)`` points, merged batch by batch (Chan et al.), float64."""

    def __init__(self) -> None:
        self.weight = 0.0
        self.mean = np.zeros((121, 2))
        self.m2 = np.zeros((121, 2))

    def add(self, points: np.ndarray, weights: np.ndarray) -> None:
        """``points`` ``(M, 121, 2)``, ``weights`` ``(M,)`` (how many train clips contain each frame)."""
        w = float(weights.sum())
        if w == 0:
            return
        mean = np.einsum("m,mkc->kc", weights, points) / w
        m2 = np.einsum("m,mkc->kc", weights, (points - mean) ** 2)
        total = self.weight + w
        delta = mean - self.mean
        self.mean = self.mean + delta * (w / total)
        self.m2 = self.m2 + m2 + delta**2 * (self.weight * w / total)
        self.weight = total

    def mean_std(self, min_std: float) -> tuple[np.ndarray, np.ndarray, int]:
        std = np.sqrt(self.m2 / self.weight)
        return self.mean.copy(), np.maximum(std, min_std), int((std < min_std).sum())


def _speaker_stats(parted: _Moments, global_: _Moments, speaker: str, min_std: float,
                   ) -> tuple[SpeakerStats, SpeakerStats]:
    """Hierarchical and global :class:`SpeakerStats`; scale_factor from the global mean pose's shoulder width."""
    g_mean, g_std, g_floored = global_.mean_std(min_std)
    p_mean, p_std, p_floored = parted.mean_std(min_std)
    if g_floored or p_floored:
        logger.warning("%s: %d global and %d parted standard deviations were below %g px and were raised to it",
                       speaker, g_floored, p_floored, min_std)
    scale = REFERENCE_SHOULDER_WIDTH_PX / float(shoulder_width(g_mean))
    return (SpeakerStats(p_mean, p_std, scale, hierarchical=True, name=speaker),
            SpeakerStats(g_mean, g_std, scale, hierarchical=False, name=speaker))


# --- the pipeline ------------------------------------------------------------------------------------------------


@dataclass
class _VideoClips:
    report: VideoReport
    records: list[ClipRecord]


def _process_video(video: RawVideo, out_dir: Path, speaker: str, config: PrepareConfig,
                   moments: tuple[_Moments, _Moments]) -> _VideoClips:
    """Clean, rescale, cut and write one video's clips; add its train frames to ``moments`` (parted, global)."""
    n = len(video.pose)
    reasons = classify_frames(video.pose, video.no_person, config)
    kept = reasons == DropReason.KEPT
    dropped = {r.label: int((reasons == r).sum()) for r in list(DropReason)[1:]}
    report = VideoReport(video.video_id, n, dropped, None, None, {"dropped_frames": 0, "short_audio": 0},
                         {"train": 0, "idle": 0, "dev": 0}, n / FPS, len(video.audio) / SAMPLE_RATE)
    if abs(report.pose_seconds - report.audio_seconds) > 1.0:
        logger.warning("%s: keypoints cover %.2f s but the audio %.2f s; both must start at frame 0",
                       video.video_id, report.pose_seconds, report.audio_seconds)
    if not kept.any():
        return _VideoClips(report, [])
    report.shoulder_width_px = float(np.mean(_shoulder_width_137(video.pose[kept])))
    rescaled, report.scale = rescale_shoulder_width(video.pose, kept, config.target_shoulder_width)
    # What is stored, and what the statistics see: float32, undetected leftovers (legs, NaN) as OpenPose's zeros.
    stored = np.nan_to_num(rescaled, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)
    starts, report.windows_skipped["dropped_frames"] = window_starts(kept, config)
    usable = [t0 for t0 in starts if audio_span(t0)[1] - len(video.audio) <= MAX_PAD_SAMPLES]
    report.windows_skipped["short_audio"] = len(starts) - len(usable)
    labels = split_labels(len(usable), config)
    records, weights = [], np.zeros(n)
    for t0, label in zip(usable, labels, strict=True):
        a0, a1 = audio_span(t0)
        audio = video.audio[a0:a1]
        audio = np.concatenate([audio, np.zeros(CLIP_SAMPLES - len(audio), np.float32)])
        pose_fn = clip_filename(video.video_id, t0, t0 + NUM_FRAMES)
        write_clip(out_dir / pose_fn, stored[t0 : t0 + NUM_FRAMES], audio)
        records.append(ClipRecord(label, t0, t0 + NUM_FRAMES, video.video_id, pose_fn, speaker,
                                  audio_fn=pose_fn, video_fn=video.video_id))
        report.clips[label] += 1
        if label == "train":
            weights[t0 : t0 + NUM_FRAMES] += 1
    frames = weights > 0
    global_points = from_openpose137(np.swapaxes(stored[frames], 1, 2).astype(np.float64))  # (M, 121, 2)
    moments[0].add(to_hierarchical(global_points), weights[frames])
    moments[1].add(global_points, weights[frames])
    return _VideoClips(report, records)


def prepare_speaker(raw_dir: str | Path, root: str | Path, speaker: str, config: PrepareConfig | None = None, *,
                    progress: bool = False) -> PrepareReport:
    """Build ``<root>/<speaker>/`` (clips, ``processed_137.csv``, ``stats.json``, ``prepare_report.json``).

    Every raw input is checked before anything is written. Deterministic: videos in name order, no randomness,
    byte-identical npz files. Index rows are all train clips (video by video, in time order), then idle, then dev,
    as the reference's split script writes them. Raises :class:`DataError` if no train clip survives.
    """
    config = config or PrepareConfig()
    videos = find_raw_videos(raw_dir)
    _check_inputs(videos)
    out_dir = speaker_dir(root, speaker)
    report = PrepareReport(speaker, out_dir, config)
    moments = (_Moments(), _Moments())
    records: list[ClipRecord] = []
    for video_id, npz, audio in tqdm(videos, desc=f"prepare {speaker}", unit="video", disable=not progress):
        done = _process_video(load_raw_video(video_id, npz, audio), out_dir, speaker, config, moments)
        report.videos.append(done.report)
        records.extend(done.records)
    if moments[1].weight == 0:
        atomic_write(out_dir / REPORT_NAME, lambda f: f.write(_json(report.to_dict())))
        raise DataError(f"{speaker}: no training clip could be cut from {len(videos)} videos (frames dropped: "
                        f"{report.frames_dropped()}; a clip needs {NUM_FRAMES} kept frames in a row); "
                        f"see {out_dir / REPORT_NAME}")
    if report.clips()["dev"] == 0:
        logger.warning("%s: no dev clips: no video is long enough to give any after its first %.0f %% (train) "
                       "and the %d idle clips that follow", speaker, 100 * config.train_fraction, config.idle_clips)
    parted, global_ = _speaker_stats(*moments, speaker, config.min_std)
    report.scale_factor = parted.scale_factor
    order = {"train": 0, "idle": 1, "dev": 2}
    write_index(root, speaker, sorted(records, key=lambda r: order[r.split]))  # stable: time order within a split
    write_stats(root, speaker, parted, global_)
    atomic_write(out_dir / REPORT_NAME, lambda f: f.write(_json(report.to_dict())))
    logger.info("%s", report.summary())
    return report


def _json(data: object) -> bytes:
    return (json.dumps(data, indent=1) + "\n").encode("utf-8")
