"""Tests of sdt_core.dataset.layout and the torch ClipDataset on clips cut from real OpenPose keypoints and speech."""

from __future__ import annotations

import logging
import re
import struct
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from sdt_core.dataset import layout
from sdt_core.dataset.layout import CLIP_SAMPLES, MAX_PAD_SAMPLES, ClipRecord, clip_filename, write_clip
from sdt_core.dataset.torch_data import ClipDataset
from sdt_core.errors import DataError
from sdt_core.keypoints import SpeakerStats, from_openpose137, to_hierarchical
from tests.conftest import FIXTURES, SPEECH

OPENPOSE_FIXTURE = FIXTURES / "pose" / "openpose.pose"
LIBRISPEECH = sorted((SPEECH / "librispeech" / "librispeech_test-other").glob("*/*.flac"))


# --- real-data helpers (also used by test_prepare) ---------------------------------------------------------------


@cache
def read_openpose_fixture() -> tuple[np.ndarray, float]:
    """``openpose.pose`` (pose-format v0.0, one person) -> ``(93, 3, 137)`` float32 x/y/confidence and its fps.

    v0.0 layout: header (version f32; width, height, depth u16; components u16; per component name, format,
    counts, point names, limbs, colours), then fps u16, frames u16, and per frame: people u16, per person an id
    i16 and each component's points as interleaved float32 XYC.
    """
    data = OPENPOSE_FIXTURE.read_bytes()
    offset = 0

    def take(fmt: str) -> tuple:
        nonlocal offset
        values = struct.unpack_from("<" + fmt, data, offset)
        offset += struct.calcsize("<" + fmt)
        return values

    def text() -> str:
        nonlocal offset
        (n,) = take("H")
        offset += n
        return data[offset - n : offset].decode()

    version, _w, _h, _d, n_components = take("fHHHH")
    assert version == 0.0
    n_points = 0
    for _ in range(n_components):
        text(), text()
        points, limbs, colours = take("HHH")
        for _ in range(points):
            text()
        offset += 4 * limbs + 6 * colours
        n_points += points
    fps, n_frames = take("HH")
    frames = []
    for _ in range(n_frames):
        (people,) = take("H")
        assert people == 1
        offset += 2  # person id
        frames.append(np.frombuffer(data, "<f4", n_points * 3, offset).reshape(n_points, 3))
        offset += n_points * 3 * 4
    assert offset == len(data) and n_points == 137
    return np.stack(frames).transpose(0, 2, 1).copy(), float(fps)


@cache
def real_poses_15fps() -> np.ndarray:
    """The fixture resampled from 24 to 15 fps by taking the nearest real frame: ``(58, 3, 137)`` float64."""
    pose, fps = read_openpose_fixture()
    n = int((len(pose) - 1) / fps * 15) + 1
    return pose[np.rint(np.arange(n) * fps / 15).astype(int)].astype(np.float64)


def ping_pong(frames: np.ndarray, n: int) -> np.ndarray:
    """``(M, ...)`` -> ``(n, ...)``: the frames forwards, then backwards, and so on (no jump at the seams)."""
    cycle = np.concatenate([frames, frames[-2:0:-1]])
    return cycle[np.arange(n) % len(cycle)]


def real_speech(n_samples: int, first: int = 0) -> np.ndarray:
    """``(n_samples,)`` float32 16 kHz: LibriSpeech test-other utterances from number ``first`` on, end to end."""
    pieces, total, i = [], 0, first
    while total < n_samples:
        audio, rate = sf.read(LIBRISPEECH[i % len(LIBRISPEECH)], dtype="float32")
        assert rate == 16000
        pieces.append(audio)
        total += len(audio)
        i += 1
    return np.concatenate(pieces)[:n_samples]


def real_clip_pose(shift: int = 0) -> np.ndarray:
    """A ``(64, 3, 137)`` float32 clip of real keypoints, starting ``shift`` frames into the ping-pong sequence."""
    return ping_pong(real_poses_15fps(), 64 + shift)[shift:].astype(np.float32)


# --- a hand-built speaker folder ---------------------------------------------------------------------------------


def _record(split: str, i: int, speaker: str = "spk", pose_fn: str | None = None) -> ClipRecord:
    return ClipRecord(split, 5 * i, 5 * i + 64, "vid", pose_fn or clip_filename("vid", 5 * i, 5 * i + 64), speaker)


def make_speaker(root: Path, splits: tuple[str, ...] = ("train", "train", "train", "dev", "dev", "idle"),
                 index_name: str = layout.INDEX_NAME, speaker: str = "spk") -> list[ClipRecord]:
    """Write one real clip per entry of ``splits`` plus the index; return the records as written."""
    records = [_record(s, i, speaker) for i, s in enumerate(splits)]
    for i, r in enumerate(records):
        write_clip(root / speaker / r.pose_fn, real_clip_pose(3 * i), real_speech(CLIP_SAMPLES, first=i))
    layout.write_index(root, speaker, records, name=index_name)
    return records


def _raw_npz(path: Path, **arrays: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **arrays)


def test_fixture_reader_sees_openpose_137_at_24_fps():
    """The numpy reader of the real fixture finds 93 frames of 137 points whose left hand is missing in 44 frames."""
    pose, fps = read_openpose_fixture()
    assert pose.shape == (93, 3, 137) and fps == 24
    assert int((pose[:, 2, 95:116] == 0).all(axis=1).sum()) == 44  # 52.7 % detected, as the fixture README says
    assert real_poses_15fps().shape == (58, 3, 137)


def test_written_clips_round_trip_through_read_index_and_load_clip(tmp_path):
    """Clips and index written by the layout writers read back as the same records, poses and audio."""
    written = make_speaker(tmp_path)
    records = layout.read_index(tmp_path, "spk")
    assert [(r.split, r.start, r.end, r.interval_id, r.pose_fn, r.speaker) for r in records] == [
        (r.split, r.start, r.end, r.interval_id, r.pose_fn, r.speaker) for r in written]
    assert [r.row for r in records] == list(range(6))
    clip = layout.load_clip(records[1])
    assert clip.pose.dtype == np.float32 and clip.pose.shape == (64, 3, 137)
    np.testing.assert_array_equal(clip.pose, real_clip_pose(3))
    assert clip.audio.dtype == np.float32 and clip.audio.shape == (CLIP_SAMPLES,) and clip.padded_samples == 0
    np.testing.assert_array_equal(clip.audio, real_speech(CLIP_SAMPLES, first=1))
    assert "imgs" not in np.load(records[1].path).files


def test_clip_files_are_byte_identical_when_rewritten(tmp_path):
    """Writing the same clip twice gives the same bytes (no zip timestamps), and frame paths are stored as text."""
    pose, audio = real_clip_pose(), real_speech(CLIP_SAMPLES)
    a = write_clip(tmp_path / "a.npz", pose, audio, imgs=[f"f{i}.jpg" for i in range(64)])
    b = write_clip(tmp_path / "b.npz", pose, audio, imgs=[f"f{i}.jpg" for i in range(64)])
    assert a.read_bytes() == b.read_bytes()
    assert np.load(a)["imgs"][5] == "f5.jpg"


def test_processed_137_is_preferred_over_clips_csv(tmp_path):
    """With both index files present, the reference loader's processed_137.csv is the one read."""
    make_speaker(tmp_path, ("train", "dev"))
    layout.write_index(tmp_path, "spk", [_record("train", 0)], name=layout.LEGACY_INDEX_NAME)
    assert layout.index_path(tmp_path, "spk").name == "processed_137.csv"
    assert len(layout.read_index(tmp_path, "spk")) == 2


def test_clips_csv_with_val_labels_is_read_as_dev(tmp_path):
    """The preprocessing scripts' clips.csv and its `val` label are read, as `dev`."""
    make_speaker(tmp_path, ("train", "train", "dev"), index_name=layout.LEGACY_INDEX_NAME)
    path = tmp_path / "spk" / "clips.csv"
    path.write_text(path.read_text().replace("\ndev,", "\nval,"))
    assert "val," in path.read_text()
    assert [r.split for r in layout.read_index(tmp_path, "spk")] == ["train", "train", "dev"]
    stats = _stats_of([layout.load_clip(r).pose for r in layout.read_index(tmp_path, "spk")])
    assert len(ClipDataset(tmp_path, "spk", "val", stats=stats)) == 1


def test_absolute_pose_fn_and_extra_columns_are_accepted(tmp_path):
    """An absolute pose_fn is used as it is, and columns beyond the S2G set are ignored."""
    clip = write_clip(tmp_path / "elsewhere" / "c.npz", real_clip_pose(), real_speech(CLIP_SAMPLES))
    (tmp_path / "spk").mkdir()
    (tmp_path / "spk" / "processed_137.csv").write_text(
        "extra,dataset,start,end,interval_id,pose_fn,audio_fn,video_fn,speaker\n"
        f"7,train,0,64,vid,{clip},,,spk\n")
    (record,) = layout.read_index(tmp_path, "spk")
    assert record.path == clip
    assert layout.load_clip(record).pose.shape == (64, 3, 137)


def test_missing_folder_csv_and_columns_are_named(tmp_path):
    """A missing speaker folder, a missing index and missing columns raise DataError naming the path and columns."""
    with pytest.raises(DataError, match="speaker folder not found"):
        layout.read_index(tmp_path, "nobody")
    (tmp_path / "spk").mkdir()
    with pytest.raises(DataError, match=r"no index CSV; expected processed_137\.csv"):
        layout.scan(tmp_path, "spk")
    (tmp_path / "spk" / "clips.csv").write_text("dataset,start,end,pose_fn\ntrain,0,64,a.npz\n")
    with pytest.raises(DataError, match=r"clips\.csv: missing columns \['interval_id', 'audio_fn', 'video_fn', "):
        layout.read_index(tmp_path, "spk")


def test_audio_is_cropped_or_padded_under_one_frame_only(tmp_path):
    """Audio longer than 68266 samples is cropped, up to 1066 short is zero-padded, and 1067 short is an error."""
    speech = real_speech(CLIP_SAMPLES + 1)
    (tmp_path / "spk").mkdir()
    cases = {"long": speech, "pad": speech[: CLIP_SAMPLES - MAX_PAD_SAMPLES]}
    for name, audio in cases.items():
        np.savez(tmp_path / "spk" / f"{name}.npz", pose=real_clip_pose(), audio=audio)
    long = layout.load_clip(ClipRecord("train", 0, 64, "vid", "long.npz", "spk", speaker_dir=tmp_path / "spk"))
    np.testing.assert_array_equal(long.audio, speech[:CLIP_SAMPLES])
    pad = layout.load_clip(ClipRecord("train", 0, 64, "vid", "pad.npz", "spk", speaker_dir=tmp_path / "spk"))
    assert pad.padded_samples == MAX_PAD_SAMPLES == 1066
    np.testing.assert_array_equal(pad.audio[-MAX_PAD_SAMPLES:], 0)
    with pytest.raises(DataError, match=r"short\.npz: audio has 67199 samples, 1067 short of the clip's 68266"):
        write_clip(tmp_path / "short.npz", real_clip_pose(), speech[: CLIP_SAMPLES - MAX_PAD_SAMPLES - 1])


def _stats_of(poses: list[np.ndarray]) -> SpeakerStats:
    """Hierarchical statistics of real clips ``(64, 3, 137)``, for datasets built without prepare."""
    points = to_hierarchical(from_openpose137(np.swapaxes(np.stack(poses), 2, 3).astype(np.float64)))
    points = points.reshape(-1, 121, 2)
    return SpeakerStats(points.mean(0), np.maximum(points.std(0), 1e-3), 1.0, hierarchical=True, name="spk")


def _break(root: Path, records: list[ClipRecord]) -> dict[str, str]:
    """Damage clips 1-5 of ``records`` in the five ways the layout must catch; return pose_fn -> expected reason."""
    folder = root / "spk"
    (folder / records[1].pose_fn).unlink()
    nan_pose = real_clip_pose()
    nan_pose[10, 0, 4] = np.nan
    np.savez(folder / records[2].pose_fn, pose=nan_pose, audio=real_speech(CLIP_SAMPLES))
    np.savez(folder / records[3].pose_fn, pose=real_clip_pose()[:63], audio=real_speech(CLIP_SAMPLES))
    np.savez(folder / records[4].pose_fn, pose=real_clip_pose(), audio=real_speech(60000))
    index = folder / "processed_137.csv"
    lines = index.read_text().splitlines(keepends=True)
    lines[6] = lines[6].replace("train,", "test,", 1)
    index.write_text("".join(lines))
    return {records[1].pose_fn: r"clip file not found",
            records[2].pose_fn: r"pose contains NaN or infinite values in frames \[10\]",
            records[3].pose_fn: r"pose has shape \(63, 3, 137\), expected \(64, 3, 137\)",
            records[4].pose_fn: r"audio has 60000 samples, 8266 short of the clip's 68266",
            records[5].pose_fn: r"unknown split label 'test' in column 'dataset'"}


def test_scan_reports_each_bad_clip_and_keeps_the_good_ones(tmp_path):
    """Missing npz, NaN pose, wrong shape, short audio and an unknown label are each reported by scan and skipped."""
    records = make_speaker(tmp_path, ("train",) * 7)
    expected = _break(tmp_path, records)
    usable, problems = layout.scan(tmp_path, "spk")
    assert [r.pose_fn for r in usable] == [records[0].pose_fn, records[6].pose_fn]
    assert [r.pose_fn for r, _ in problems] == list(expected)
    for record, reason in problems:
        assert re.search(expected[record.pose_fn], reason), reason
    with pytest.raises(DataError, match=r"processed_137\.csv row 7: unknown split label 'test'"):
        layout.read_index(tmp_path, "spk")
    with pytest.raises(DataError, match=re.escape(str(problems[1][0].path)) + r" \(index row 4\): pose contains"):
        layout.load_clip(problems[1][0])


def test_clip_dataset_skips_bad_clips_and_logs_them(tmp_path, caplog):
    """ClipDataset trains only on clips that pass the checks, lists the others in a warning and in .problems."""
    records = make_speaker(tmp_path, ("train",) * 7 + ("dev",))
    stats = _stats_of([real_clip_pose(3 * i) for i in range(7)])
    _break(tmp_path, records)
    with caplog.at_level(logging.WARNING, logger="sdt_core.dataset.torch_data"):
        data = ClipDataset(tmp_path, "spk", "train", stats=stats)
    assert len(data) == 2 and len(data.problems) == 5
    assert [r.pose_fn for r in data.records] == [records[0].pose_fn, records[6].pose_fn]
    assert "skipping 5 unusable clips" in caplog.text and records[3].pose_fn in caplog.text
    item = data[1]
    assert item["clip_index"] == 1 and item["speaker"] == "spk"
    assert item["poses"].shape == (64, 2, 121) and item["audio"].shape == (CLIP_SAMPLES,)
    expected = stats.normalise(from_openpose137(np.swapaxes(real_clip_pose(18), 1, 2)))
    np.testing.assert_allclose(item["poses"].numpy(), np.swapaxes(expected, 1, 2), rtol=1e-5, atol=1e-5)
    dev = ClipDataset(tmp_path, "spk", "dev", stats=stats)
    assert len(dev) == 1 and [why for _, why in dev.problems] == [
        "unknown split label 'test' in column 'dataset' (expected train, dev, idle or val)"]


def test_stats_file_round_trips_and_is_required(tmp_path):
    """stats.json holds the parted and global entries in the flat layout; a missing file or mismatch is an error."""
    make_speaker(tmp_path, ("train", "dev"))
    with pytest.raises(DataError, match=r"stats\.json: statistics file not found"):
        ClipDataset(tmp_path, "spk", "train")
    parted = _stats_of([real_clip_pose()])
    flat = parted.to_flat()
    glob = SpeakerStats.from_flat(flat["mean"], flat["std"], 1.0, hierarchical=False, name="spk")
    layout.write_stats(tmp_path, "spk", parted, glob)
    back = layout.read_stats(tmp_path, "spk")
    np.testing.assert_array_equal(back.mean, parted.mean)
    assert not layout.read_stats(tmp_path, "spk", hierarchical=False).hierarchical
    with pytest.raises(DataError, match="stats are hierarchical but hierarchical=False"):
        ClipDataset(tmp_path, "spk", "train", stats=parted, hierarchical=False)
    with pytest.raises(DataError, match="unknown split 'test'"):
        ClipDataset(tmp_path, "spk", "test", stats=parted)


def test_writers_refuse_what_the_reader_would_reject(tmp_path):
    """write_clip and write_index refuse a wrong pose shape, NaN poses and unknown split labels."""
    with pytest.raises(DataError, match=r"pose has shape \(64, 2, 137\)"):
        write_clip(tmp_path / "c.npz", real_clip_pose()[:, :2], real_speech(CLIP_SAMPLES))
    pose = real_clip_pose()
    pose[0, 1, 0] = np.inf
    with pytest.raises(DataError, match=r"NaN or infinite values in frames \[0\]"):
        write_clip(tmp_path / "c.npz", pose, real_speech(CLIP_SAMPLES))
    with pytest.raises(DataError, match="cannot write index row 2: unknown split label 'test'"):
        layout.write_index(tmp_path, "spk", [_record("test", 0)])
    assert not any(tmp_path.iterdir())
