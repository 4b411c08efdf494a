"""The Speech2Gesture / SDT training-data layout: read it, check it, write it.

One speaker is one folder::

    <root>/<speaker>/processed_137.csv      index, one row per clip (``clips.csv`` is read too)
    <root>/<speaker>/clips/npz/<video>-<start>-<end>.npz
    <root>/<speaker>/stats.json             normalisation statistics (written by ``prepare``)

Index columns (S2G naming): ``dataset, start, end, interval_id, pose_fn, audio_fn, video_fn, speaker``. ``dataset``
is ``train``, ``dev`` or ``idle``; the reference preprocessing writes ``val``, read here as ``dev``
(ShenhanQian/SpeechDrivesTemplates @ 7d2232a, ``data_preprocess/3_2_split_train_val_test.py``). ``pose_fn`` is
relative to the speaker folder or absolute. Clip npz keys: ``pose`` ``(64, 3, 137)`` (x, y, OpenPose confidence in
source pixels), ``audio`` 16 kHz mono float32 of about 68,266 samples, optional ``imgs`` ``(64,)`` frame paths.

Every problem raises :class:`~sdt_core.errors.DataError` naming the file; :func:`scan` collects the per-clip problems
instead, so training can skip and report bad clips.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Final, NamedTuple

import numpy as np

from ..audio.rate import SAMPLE_RATE as MODEL_SAMPLE_RATE
from ..errors import DataError, KeypointError
from ..formats.atomic import atomic_write
from ..keypoints import NUM_OPENPOSE_POINTS, SpeakerStats

logger = logging.getLogger(__name__)

FPS: Final = 15
SAMPLE_RATE: Final = MODEL_SAMPLE_RATE  # the dataset stores speech at the model's rate
NUM_FRAMES: Final = 64
# The reference asks for 68,267 samples and keeps int(int(L / (16000/15)) * 16000/15) = 68,266 of them (digest §2.6).
CLIP_SAMPLES: Final = math.floor(NUM_FRAMES * SAMPLE_RATE / FPS)
# Audio this many samples short (less than one pose frame, 1066.67 samples) is zero-padded; shorter is an error.
MAX_PAD_SAMPLES: Final = math.ceil(SAMPLE_RATE / FPS) - 1

INDEX_NAME: Final = "processed_137.csv"  # what the reference loader reads; preferred
LEGACY_INDEX_NAME: Final = "clips.csv"  # what the reference preprocessing writes
STATS_NAME: Final = "stats.json"
COLUMNS: Final = ("dataset", "start", "end", "interval_id", "pose_fn", "audio_fn", "video_fn", "speaker")
SPLITS: Final = ("train", "dev", "idle")
SPLIT_ALIASES: Final = {"val": "dev"}


@dataclass(frozen=True)
class ClipRecord:
    """One index row. ``split`` is normalised (``val`` -> ``dev``) and may be an unknown label, which :func:`scan`
    reports; ``start``/``end`` are frame indices (kept as text when a producer wrote something else, e.g. S2G times).

    ``speaker_dir`` and ``row`` (0-based data row; the CSV line is ``row + 2``) say where the record was read from;
    they are ignored by :func:`write_index`.
    """

    split: str
    start: int | str
    end: int | str
    interval_id: str
    pose_fn: str
    speaker: str
    audio_fn: str = ""
    video_fn: str = ""
    speaker_dir: Path = Path()
    row: int = -1

    @property
    def path(self) -> Path:
        """The clip npz: ``pose_fn`` joined to the speaker folder (an absolute ``pose_fn`` stays as it is)."""
        return self.speaker_dir / self.pose_fn

    def where(self) -> str:
        """``<npz> (index row N)`` (N the CSV line), for messages."""
        return f"{self.path}" if self.row < 0 else f"{self.path} (index row {self.row + 2})"


@dataclass(frozen=True)
class Clip:
    """A loaded clip: ``pose`` ``(64, 3, 137)`` float32 source pixels, ``audio`` ``(68266,)`` float32 16 kHz."""

    record: ClipRecord
    pose: np.ndarray
    audio: np.ndarray
    padded_samples: int = 0  # zeros appended because the stored audio was a little short


class ScanResult(NamedTuple):
    """What :func:`scan` found: the records that load cleanly, and ``(record, reason)`` for every other one."""

    usable: list[ClipRecord]
    problems: list[tuple[ClipRecord, str]]


def speaker_dir(root: str | Path, speaker: str) -> Path:
    """``<root>/<speaker>``."""
    return Path(root) / speaker


def clip_filename(video_id: str, start: int, end: int) -> str:
    """The layout's clip path relative to the speaker folder: ``clips/npz/<video>-<start>-<end>.npz``."""
    return f"clips/npz/{video_id}-{start}-{end}.npz"


def index_path(root: str | Path, speaker: str) -> Path:
    """The speaker's index CSV: ``processed_137.csv`` if present, else ``clips.csv``."""
    folder = speaker_dir(root, speaker)
    for name in (INDEX_NAME, LEGACY_INDEX_NAME):
        if (folder / name).is_file():
            return folder / name
    if not folder.is_dir():
        raise DataError(f"{folder}: speaker folder not found")
    raise DataError(f"{folder}: no index CSV; expected {INDEX_NAME} (or the preprocessing's {LEGACY_INDEX_NAME})")


def normalise_split(label: str) -> str:
    """``val`` -> ``dev``; other labels unchanged (stripped, lower case)."""
    label = label.strip().lower()
    return SPLIT_ALIASES.get(label, label)


def _frame_value(text: str) -> int | str:
    text = text.strip()
    try:
        return int(text)
    except ValueError:
        return text


def _read_records(root: str | Path, speaker: str) -> tuple[Path, list[ClipRecord]]:
    """Every data row of the index, unchecked beyond the columns being present."""
    path = index_path(root, speaker)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:  # tolerate a BOM
            reader = csv.DictReader(f)
            missing = [c for c in COLUMNS if c not in (reader.fieldnames or ())]
            if missing:
                raise DataError(f"{path}: missing columns {missing}; expected {list(COLUMNS)}, "
                                f"found {list(reader.fieldnames or [])}")
            rows = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DataError(f"{path}: cannot read the index CSV: {exc}") from exc
    folder = path.parent
    records = [ClipRecord(split=normalise_split(r["dataset"] or ""), start=_frame_value(r["start"] or ""),
                          end=_frame_value(r["end"] or ""), interval_id=(r["interval_id"] or "").strip(),
                          pose_fn=(r["pose_fn"] or "").strip(), speaker=(r["speaker"] or "").strip(),
                          audio_fn=(r["audio_fn"] or "").strip(), video_fn=(r["video_fn"] or "").strip(),
                          speaker_dir=folder, row=i)
               for i, r in enumerate(rows)]
    return path, records


def _row_problem(record: ClipRecord) -> str | None:
    if record.split not in SPLITS:
        return f"unknown split label {record.split!r} in column 'dataset' (expected {', '.join(SPLITS)} or val)"
    if not record.pose_fn:
        return "empty pose_fn"
    return None


def read_index(root: str | Path, speaker: str) -> list[ClipRecord]:
    """All rows of ``<root>/<speaker>``'s index, in CSV order; raises :class:`DataError` on the first bad row."""
    path, records = _read_records(root, speaker)
    for record in records:
        if (problem := _row_problem(record)) is not None:
            raise DataError(f"{path} row {record.row + 2}: {problem}")
    return records


def _fit_audio(audio: np.ndarray, where: str) -> tuple[np.ndarray, int]:
    """Crop to :data:`CLIP_SAMPLES`, or zero-pad a shortfall of less than one pose frame."""
    if audio.ndim != 1:
        raise DataError(f"{where}: audio must be 1-D 16 kHz mono, got shape {audio.shape}")
    if not np.issubdtype(audio.dtype, np.floating):
        raise DataError(f"{where}: audio must be floating point, got dtype {audio.dtype}")
    shortfall = CLIP_SAMPLES - len(audio)
    if shortfall > MAX_PAD_SAMPLES:
        raise DataError(f"{where}: audio has {len(audio)} samples, {shortfall} short of the clip's {CLIP_SAMPLES} "
                        f"(at most {MAX_PAD_SAMPLES}, under one frame, is padded)")
    audio = np.asarray(audio[:CLIP_SAMPLES], dtype=np.float32)
    if not np.all(np.isfinite(audio)):
        raise DataError(f"{where}: audio contains NaN or infinite samples")
    if shortfall > 0:
        audio = np.concatenate([audio, np.zeros(shortfall, np.float32)])
    return audio, max(shortfall, 0)


def _check_pose(pose: np.ndarray, where: str) -> np.ndarray:
    expected = (NUM_FRAMES, 3, NUM_OPENPOSE_POINTS)
    if pose.shape != expected:
        raise DataError(f"{where}: pose has shape {pose.shape}, expected {expected} (frames, x/y/confidence, points)")
    if not np.issubdtype(pose.dtype, np.number) or np.issubdtype(pose.dtype, np.complexfloating):
        raise DataError(f"{where}: pose must be real numbers, got dtype {pose.dtype}")
    pose = pose.astype(np.float32)
    bad = ~np.isfinite(pose)
    if bad.any():
        frames = sorted({int(t) for t in np.nonzero(bad)[0]})
        raise DataError(f"{where}: pose contains NaN or infinite values in frames {frames[:10]}"
                        f"{' ...' if len(frames) > 10 else ''}")
    return pose


def load_clip(record: ClipRecord) -> Clip:
    """Read and check one clip npz: pose ``(64, 3, 137)`` finite, audio cropped/padded to ``(68266,)``."""
    where = record.where()
    if not record.path.is_file():
        raise DataError(f"{where}: clip file not found")
    try:
        with np.load(record.path, allow_pickle=False) as npz:
            missing = [k for k in ("pose", "audio") if k not in npz.files]
            if missing:
                raise DataError(f"{where}: clip npz lacks {missing}; it has {sorted(npz.files)}")
            pose, audio = npz["pose"], npz["audio"]
    except DataError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise DataError(f"{where}: not a readable clip npz: {exc}") from exc
    pose = _check_pose(pose, where)
    audio, padded = _fit_audio(audio, where)
    return Clip(record=record, pose=pose, audio=audio, padded_samples=padded)


def scan(root: str | Path, speaker: str, splits: Sequence[str] | None = None) -> ScanResult:
    """Load every clip of the index (or of ``splits``) and sort them into usable records and ``(record, reason)``.

    A missing or malformed CSV still raises :class:`DataError`: there is nothing to scan. Rows with an unknown split
    label are reported whatever ``splits`` asks for, since nobody can tell which split they were meant for.
    """
    wanted = None if splits is None else {normalise_split(s) for s in splits}
    _, records = _read_records(root, speaker)
    usable: list[ClipRecord] = []
    problems: list[tuple[ClipRecord, str]] = []
    for record in records:
        if wanted is not None and record.split in SPLITS and record.split not in wanted:
            continue
        problem = _row_problem(record)
        if problem is None:
            try:
                load_clip(record)
            except DataError as exc:
                problem = str(exc).removeprefix(f"{record.where()}: ")
        if problem is None:
            usable.append(record)
        else:
            problems.append((record, problem))
    return ScanResult(usable, problems)


def _write_npz(f: BinaryIO, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez`` without the wall-clock timestamps, so the same arrays always give the same bytes."""
    with zipfile.ZipFile(f, "w", compression=zipfile.ZIP_STORED) as zf:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            with zf.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)


def write_clip(path: str | Path, pose: np.ndarray, audio: np.ndarray, imgs: Sequence[str] | None = None) -> Path:
    """Atomically write one clip npz after the same checks :func:`load_clip` makes.

    Args:
        path: the npz file (usually ``speaker_dir / clip_filename(...)``).
        pose: ``(64, 3, 137)`` x, y, confidence in source pixels; stored as float32.
        audio: 16 kHz mono, :data:`CLIP_SAMPLES` samples or at most :data:`MAX_PAD_SAMPLES` fewer; float32.
        imgs: optional ``(64,)`` frame paths.
    """
    path = Path(path)
    pose = _check_pose(np.asarray(pose), str(path))
    audio = np.asarray(audio)
    _fit_audio(audio, str(path))
    arrays = {"pose": pose, "audio": audio.astype(np.float32)}
    if imgs is not None:
        arrays["imgs"] = np.asarray([str(i) for i in imgs])
    return atomic_write(path, lambda f: _write_npz(f, arrays))


def write_index(root: str | Path, speaker: str, records: Iterable[ClipRecord], *, name: str = INDEX_NAME) -> Path:
    """Atomically write ``<root>/<speaker>/<name>`` with the S2G columns, in the order given."""
    rows = list(records)
    for i, record in enumerate(rows):
        if (problem := _row_problem(record)) is not None:
            raise DataError(f"cannot write index row {i + 2}: {problem}")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for r in rows:
        writer.writerow([r.split, r.start, r.end, r.interval_id, r.pose_fn, r.audio_fn, r.video_fn, r.speaker])
    data = buf.getvalue().encode("utf-8")
    return atomic_write(speaker_dir(root, speaker) / name, lambda f: f.write(data))


def write_stats(root: str | Path, speaker: str, parted: SpeakerStats, global_: SpeakerStats) -> Path:
    """Atomically write ``stats.json``: ``{"parted": ..., "global": ...}``, each :meth:`SpeakerStats.to_flat`."""
    if not parted.hierarchical or global_.hierarchical:
        raise DataError("write_stats: 'parted' must be hierarchical statistics and 'global' must not be")
    text = json.dumps({"parted": parted.to_flat(), "global": global_.to_flat()}, indent=1) + "\n"
    return atomic_write(speaker_dir(root, speaker) / STATS_NAME, lambda f: f.write(text.encode("utf-8")))


def read_stats(root: str | Path, speaker: str, *, hierarchical: bool = True) -> SpeakerStats:
    """The ``parted`` (hierarchical) or ``global`` statistics from ``<root>/<speaker>/stats.json``."""
    path = speaker_dir(root, speaker) / STATS_NAME
    key = "parted" if hierarchical else "global"
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))[key]
        stats = SpeakerStats.from_dict(entry)
    except FileNotFoundError as exc:
        raise DataError(f"{path}: statistics file not found (run `sdt prepare`, or pass stats explicitly)") from exc
    except (OSError, ValueError, KeyError, TypeError, KeypointError) as exc:
        raise DataError(f"{path}: cannot read the {key!r} statistics: {exc!r}") from exc
    if stats.hierarchical != hierarchical:
        raise DataError(f"{path}: the {key!r} entry says hierarchical={stats.hierarchical}")
    return stats
