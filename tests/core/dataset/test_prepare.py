"""Tests of sdt_core.dataset.prepare on raw videos made from the real OpenPose fixture and LibriSpeech speech."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import soxr

from sdt_core.audio.decode import load_audio
from sdt_core.dataset import layout, prepare
from sdt_core.dataset.prepare import DropReason, PrepareConfig, classify_frames, rescale_shoulder_width
from sdt_core.dataset.torch_data import ClipDataset
from sdt_core.errors import ConfigError, DataError
from sdt_core.keypoints import REFERENCE_SHOULDER_WIDTH_PX, from_openpose137, shoulder_width, to_hierarchical
from tests.core.dataset.test_layout import ping_pong, real_poses_15fps, real_speech

GOOD = slice(18, 49)  # the frames of the fixture (at 15 fps) in which every used point is detected
SPEAKER = "spk"
A_FRAMES, B_FRAMES, C_FRAMES = 900, 420, 150
# Corruptions of video "a": frame -> what was done to it.
A_UNDETECTED = (100, 101)  # left wrist set to (0, 0, 0), OpenPose's "not found"
A_NAN_ROW, A_MISSING, A_TWO_PEOPLE = 200, 250, 260
A_OUTLIER = 300  # everything scaled ×2.5 about the neck: a detector swap to a nearer person
A_LEG_NAN = 350  # NaN in a knee, a point the model never uses: kept


@dataclass(frozen=True)
class Prepared:
    raw: Path
    root: Path
    report: prepare.PrepareReport
    raw_a: np.ndarray  # (900, 3, 137) as written


def _video_a() -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Real frames ping-ponged to 60 s, each 60-frame cycle moved a little, then corrupted as listed above."""
    pose = ping_pong(real_poses_15fps()[GOOD], A_FRAMES)
    cycle = np.arange(A_FRAMES) // 60
    pose[:, 0] += 4.0 * cycle[:, None]
    pose[:, 1] -= 2.0 * cycle[:, None]
    pose[list(A_UNDETECTED), :, 7] = 0.0
    pose[A_NAN_ROW] = np.nan
    neck = pose[A_OUTLIER, :2, 1:2].copy()
    pose[A_OUTLIER, :2] = neck + 2.5 * (pose[A_OUTLIER, :2] - neck)
    pose[A_LEG_NAN, :, 10] = np.nan
    missing = np.zeros(A_FRAMES, bool)
    missing[A_MISSING] = True
    people = np.ones(A_FRAMES, np.int64)
    people[A_TWO_PEOPLE] = 2
    return pose.astype(np.float32), {"frames_missing": missing, "people": people}


def _write_raw(raw: Path) -> np.ndarray:
    """Three raw videos: "a" (corrupted, 16 kHz FLAC), "b" (×1.4, audio 20 frames short, 22.05 kHz WAV), "c"
    (the fixture's own undetected left hand, so no 64-frame run)."""
    raw.mkdir()
    pose_a, extra = _video_a()
    np.savez(raw / "a.npz", pose=pose_a, fps=15, **extra)
    sf.write(raw / "a.flac", real_speech(A_FRAMES * 16000 // 15), 16000)
    pose_b = 1.4 * ping_pong(real_poses_15fps()[GOOD][::-1], B_FRAMES)
    pose_b[:, 2] /= 1.4
    np.savez(raw / "b.npz", pose=pose_b.astype(np.float32), fps=np.float64(15.0))
    speech_b = real_speech((B_FRAMES - 20) * 16000 // 15, first=40)
    sf.write(raw / "b.wav", soxr.resample(speech_b, 16000, 22050), 22050, subtype="FLOAT")
    np.savez(raw / "c.npz", pose=ping_pong(real_poses_15fps(), C_FRAMES).astype(np.float32), fps=15)
    sf.write(raw / "c.flac", real_speech(C_FRAMES * 16000 // 15, first=70), 16000)
    return pose_a


@pytest.fixture(scope="module")
def prepared(tmp_path_factory) -> Prepared:
    base = tmp_path_factory.mktemp("prepare")
    raw_a = _write_raw(base / "raw")
    report = prepare.prepare_speaker(base / "raw", base / "data", SPEAKER)
    return Prepared(base / "raw", base / "data", report, raw_a)


def _video(prep: Prepared, video_id: str) -> prepare.VideoReport:
    return next(v for v in prep.report.videos if v.video_id == video_id)


def _clips(prep: Prepared, video_id: str, split: str | None = None) -> list[layout.ClipRecord]:
    return [r for r in layout.read_index(prep.root, SPEAKER)
            if r.interval_id == video_id and (split is None or r.split == split)]


def _a_dropped() -> set[int]:
    return {*A_UNDETECTED, A_NAN_ROW, A_MISSING, A_TWO_PEOPLE, A_OUTLIER}


def test_cleaning_drops_exactly_the_corrupted_frames(prepared):
    """Only the corrupted frames of video a are dropped, each under its reason; the unused knee's NaN is harmless."""
    video = prepare.load_raw_video("a", prepared.raw / "a.npz", prepared.raw / "a.flac")
    reasons = classify_frames(video.pose, video.no_person, PrepareConfig())
    assert set(np.nonzero(reasons)[0].tolist()) == _a_dropped()
    assert reasons[A_OUTLIER] == DropReason.OUTLIER and reasons[A_NAN_ROW] == DropReason.NO_PERSON
    assert _video(prepared, "a").frames_dropped == {"no_person": 3, "undetected_points": 2, "outlier": 1}
    knee_clip = next(r for r in _clips(prepared, "a") if r.start <= A_LEG_NAN < r.end)
    assert layout.load_clip(knee_clip).pose[A_LEG_NAN - knee_clip.start, :, 10].tolist() == [0, 0, 0]


def test_real_undetected_hand_frames_are_dropped(prepared):
    """In video c the dropped frames are exactly those where OpenPose found no left hand, so no window survives."""
    pose_c = ping_pong(real_poses_15fps(), C_FRAMES)
    undetected = (pose_c[:, 2, prepare.USED_137] == 0).any(axis=1)
    c = _video(prepared, "c")
    assert c.frames_dropped == {"no_person": 0, "undetected_points": int(undetected.sum()), "outlier": 0}
    assert c.clips == {"train": 0, "idle": 0, "dev": 0}
    assert c.windows_skipped["dropped_frames"] == len(range(0, C_FRAMES - 64 + 1, 5))


def test_windows_with_dropped_frames_are_skipped(prepared):
    """Video a keeps exactly the stride-5 windows that contain no dropped frame."""
    expected = [t0 for t0 in range(0, A_FRAMES - 63, 5) if not _a_dropped() & set(range(t0, t0 + 64))]
    assert sorted(r.start for r in _clips(prepared, "a")) == expected
    assert _video(prepared, "a").windows_skipped == {"dropped_frames": len(range(0, A_FRAMES - 63, 5)) -
                                                     len(expected), "short_audio": 0}


def test_rescaling_brings_the_mean_shoulder_width_to_331_085(prepared):
    """After rescaling, each video's mean shoulder width over its kept frames is 331.085 px, and clips store it."""
    kept = np.ones(A_FRAMES, bool)
    kept[list(_a_dropped())] = False
    rescaled, scale = rescale_shoulder_width(prepared.raw_a.astype(np.float64), kept)
    widths = np.linalg.norm(rescaled[kept, :2, 2] - rescaled[kept, :2, 5], axis=1)
    assert abs(widths.mean() - 331.085) < 1e-6
    assert scale == pytest.approx(_video(prepared, "a").scale, rel=1e-12)
    np.testing.assert_array_equal(rescaled[:, 2], prepared.raw_a[:, 2])  # the confidence is not scaled
    clip = layout.load_clip(_clips(prepared, "a")[0])
    np.testing.assert_allclose(clip.pose, rescaled[clip.record.start : clip.record.end], rtol=1e-6)
    b = _video(prepared, "b")
    assert b.scale * b.shoulder_width_px == pytest.approx(331.085, rel=1e-12)


def test_split_is_temporal_with_no_shared_frames_or_samples(prepared):
    """Per video the first 80 % of clips are train, the next 13 idle, the rest dev; train and dev share nothing."""
    for video_id in ("a", "b"):
        rows = sorted(_clips(prepared, video_id), key=lambda r: r.start)
        n_train = int(len(rows) * 0.8)
        assert [r.split for r in rows] == ["train"] * n_train + ["idle"] * 13 + ["dev"] * (len(rows) - n_train - 13)
        train, dev = [r for r in rows if r.split == "train"], [r for r in rows if r.split == "dev"]
        assert dev and max(r.end for r in train) <= min(r.start for r in dev)
        assert prepare.audio_span(max(r.start for r in train))[1] <= prepare.audio_span(min(r.start for r in dev))[0]
    assert prepared.report.clips() == {s: len([r for r in layout.read_index(prepared.root, SPEAKER) if r.split == s])
                                       for s in ("train", "idle", "dev")}


def test_clip_audio_is_the_raw_audio_at_the_window(prepared):
    """A clip's audio is raw samples [t0·16000/15, +68266); audio that ends early drops the windows past it."""
    speech = load_audio(prepared.raw / "a.flac")
    for record in _clips(prepared, "a")[::25]:
        a0, a1 = prepare.audio_span(record.start)
        np.testing.assert_array_equal(layout.load_clip(record).audio, speech[a0:a1])
    b_audio = len(load_audio(prepared.raw / "b.wav"))
    fitting = [t0 for t0 in range(0, B_FRAMES - 63, 5) if prepare.audio_span(t0)[1] - b_audio <= 1066]
    b = _video(prepared, "b")
    assert b.windows_skipped == {"dropped_frames": 0, "short_audio": len(range(0, B_FRAMES - 63, 5)) - len(fitting)}
    assert b.windows_skipped["short_audio"] > 0
    assert max(r.start for r in _clips(prepared, "b")) == fitting[-1]


def _train_points(prep: Prepared) -> np.ndarray:
    """Every frame of every train clip, ``(clips × 64, 121, 2)`` global neck-relative px, read straight from npz."""
    poses = [np.load(r.path)["pose"] for r in layout.read_index(prep.root, SPEAKER) if r.split == "train"]
    return from_openpose137(np.swapaxes(np.stack(poses), 2, 3).astype(np.float64)).reshape(-1, 121, 2)


def test_stats_reproduce_the_train_clips_mean_and_std(prepared):
    """stats.json holds 242-value parted and global mean/std that are the train clips' own, and the scale factor."""
    flat = json.loads((prepared.root / SPEAKER / "stats.json").read_text())
    assert set(flat) == {"parted", "global"}
    for key, hierarchical in (("parted", True), ("global", False)):
        entry = flat[key]
        assert entry["hierarchical"] is hierarchical and entry["name"] == SPEAKER
        assert len(entry["mean"]) == len(entry["std"]) == 242
    points = _train_points(prepared)
    parted, glob = layout.read_stats(prepared.root, SPEAKER), layout.read_stats(prepared.root, SPEAKER,
                                                                                  hierarchical=False)
    np.testing.assert_allclose(parted.mean, to_hierarchical(points).mean(0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(parted.std, to_hierarchical(points).std(0), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(glob.mean, points.mean(0), rtol=1e-9, atol=1e-9)
    assert parted.scale_factor == glob.scale_factor == pytest.approx(
        REFERENCE_SHOULDER_WIDTH_PX / float(shoulder_width(points.mean(0))), rel=1e-12)
    assert parted.scale_factor == pytest.approx(0.9549, abs=0.01)  # every video now has Oliver's shoulder width


def test_index_round_trips_in_train_idle_dev_order(prepared):
    """processed_137.csv lists train, then idle, then dev clips with the layout's file names, and rewrites as-is."""
    records = layout.read_index(prepared.root, SPEAKER)
    splits = [r.split for r in records]
    assert splits == sorted(splits, key=["train", "idle", "dev"].index)
    assert all(r.pose_fn == f"clips/npz/{r.interval_id}-{r.start}-{r.end}.npz" and r.path.is_file() for r in records)
    assert {r.speaker for r in records} == {SPEAKER} and all(r.end - r.start == 64 for r in records)
    index = prepared.root / SPEAKER / "processed_137.csv"
    copy = layout.write_index(prepared.root, "copy", records)
    assert copy.read_bytes() == index.read_bytes()


def test_clip_dataset_yields_normalised_model_layout(prepared):
    """ClipDataset gives (64, 2, 121) poses with zero mean and unit std over train, and CSV-order clip indices."""
    train = ClipDataset(prepared.root, SPEAKER, "train")
    assert len(train) == prepared.report.clips()["train"] and not train.problems
    items = [train[i] for i in range(len(train))]
    assert [it["clip_index"] for it in items] == list(range(len(train)))
    assert items[0]["audio"].shape == (68266,) and items[0]["audio"].dtype.is_floating_point
    poses = np.stack([it["poses"].numpy() for it in items])  # (clips, 64, 2, 121)
    assert poses.dtype == np.float32 and poses.shape[1:] == (64, 2, 121)
    np.testing.assert_allclose(poses.mean(axis=(0, 1)), 0, atol=1e-5)
    np.testing.assert_allclose(poses.std(axis=(0, 1)), 1, atol=1e-4)
    first = layout.load_clip(train.records[0]).pose
    np.testing.assert_allclose(poses[0, :, 0, 3], (first[:, 0, 4] - first[:, 0, 1] - train.stats.mean[3, 0])
                               / train.stats.std[3, 0], rtol=1e-5, atol=1e-5)  # [t, 0, k] is x of point k
    assert len(ClipDataset(prepared.root, SPEAKER, "dev")) == prepared.report.clips()["dev"]
    assert len(ClipDataset(prepared.root, SPEAKER, "train", hierarchical=False)) == len(train)


def test_report_is_written_and_summarised(prepared):
    """prepare_report.json holds the per-video counts, and the summary names every video and the clip totals."""
    saved = json.loads((prepared.root / SPEAKER / "prepare_report.json").read_text())
    assert saved == json.loads(json.dumps(prepared.report.to_dict()))
    assert saved["totals"]["frames"] == A_FRAMES + B_FRAMES + C_FRAMES
    assert saved["totals"]["frames_dropped"]["outlier"] == 1
    assert [v["video_id"] for v in saved["videos"]] == ["a", "b", "c"]
    text = prepared.report.summary()
    assert "a: 900 frames" in text and "total clips: train" in text


def test_prepare_is_deterministic(prepared, tmp_path):
    """Preparing the same raw videos again gives byte-identical files."""
    prepare.prepare_speaker(prepared.raw, tmp_path, SPEAKER)
    first, second = ({p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}
                     for folder in (prepared.root / SPEAKER, tmp_path / SPEAKER))
    assert first.keys() == second.keys() and all(first[k] == second[k] for k in first)


def test_start_frame_and_stride_are_parameters(prepared, tmp_path):
    """start_frame delays the first window and the stride spaces them; too few idle clips for the stride is refused."""
    raw = tmp_path / "raw"
    raw.mkdir()
    for name in ("b.npz", "b.wav"):
        (raw / name).write_bytes((prepared.raw / name).read_bytes())
    config = PrepareConfig(start_frame=80, stride=8, idle_clips=8)
    report = prepare.prepare_speaker(raw, tmp_path / "data", SPEAKER, config)
    starts = [r.start for r in layout.read_index(tmp_path / "data", SPEAKER)]
    assert min(starts) == 80 and {s % 8 for s in starts} == {0} and sum(report.clips().values()) == len(starts)
    with pytest.raises(ConfigError, match="idle_clips × stride = 13 × 4 is under 64 frames"):
        PrepareConfig(stride=4)


def test_no_training_clip_is_an_error_with_a_report(prepared, tmp_path):
    """Raw videos that yield no train clip raise DataError and still leave the report explaining why."""
    raw = tmp_path / "raw"
    raw.mkdir()
    for name in ("c.npz", "c.flac"):
        (raw / name).write_bytes((prepared.raw / name).read_bytes())
    with pytest.raises(DataError, match=r"no training clip could be cut from 1 videos .*'undetected_points': 70"):
        prepare.prepare_speaker(raw, tmp_path / "data", SPEAKER)
    saved = json.loads((tmp_path / "data" / SPEAKER / "prepare_report.json").read_text())
    assert saved["videos"][0]["frames_dropped"]["undetected_points"] > 0
    assert not (tmp_path / "data" / SPEAKER / "processed_137.csv").exists()


def test_bad_raw_inputs_are_all_named_before_any_work(tmp_path):
    """Wrong fps, wrong shapes, missing or doubled audio and unreadable audio are each reported with the file."""
    raw = tmp_path / "raw"
    raw.mkdir()
    pose = ping_pong(real_poses_15fps(), 80).astype(np.float32)
    speech = real_speech(16000 * 6)
    with pytest.raises(DataError, match="no raw videos"):
        prepare.prepare_speaker(raw, tmp_path / "data", SPEAKER)
    np.savez(raw / "fps24.npz", pose=pose, fps=24)
    np.savez(raw / "shape.npz", pose=pose[:, :2], fps=15)
    np.savez(raw / "mask.npz", pose=pose, fps=15, frames_missing=np.zeros(79, bool))
    np.savez(raw / "nofps.npz", pose=pose)
    np.savez(raw / "garbled.npz", pose=pose, fps=15)
    for name in ("fps24", "shape", "mask", "nofps"):
        sf.write(raw / f"{name}.wav", speech, 16000)
    (raw / "garbled.flac").write_bytes(b"not audio at all" * 100)
    with pytest.raises(DataError) as info:
        prepare.prepare_speaker(raw, tmp_path / "data", SPEAKER)
    message = str(info.value)
    assert "fps24.npz: 'fps' is 24; the model works at 15 fps" in message
    assert "shape.npz: 'pose' has shape (80, 2, 137), expected (N, 3, 137)" in message
    assert "mask.npz: 'frames_missing' has shape (79,), expected (80,)" in message
    assert "nofps.npz: raw video npz needs 'pose' (N, 3, 137) and 'fps' (15)" in message
    assert "raw video garbled:" in message and "garbled.flac: not a readable audio file" in message
    assert not (tmp_path / "data").exists()
    np.savez(raw / "orphan.npz", pose=pose, fps=15)
    sf.write(raw / "fps24.flac", speech, 16000)
    with pytest.raises(DataError, match=r"orphan\.npz: expected one audio file orphan\.wav or orphan\.flac") as info:
        prepare.prepare_speaker(raw, tmp_path / "data", SPEAKER)
    assert "fps24.npz: expected one audio file" in str(info.value)
