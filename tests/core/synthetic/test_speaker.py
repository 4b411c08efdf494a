"""Tests of sdt_core.synthetic: prosody features, the procedural speaker and the benchmark build, on real speech."""

from __future__ import annotations

import itertools
import json
import wave
import zlib
from pathlib import Path

import numpy as np
import pytest

from sdt_core.audio.decode import SAMPLE_RATE, load_audio
from sdt_core.errors import DataError
from sdt_core.keypoints import L_WRIST, R_WRIST, from_openpose137, lip_opening
from sdt_core.synthetic import (
    ATTRIBUTION_CREDIT,
    REST_POSES,
    Style,
    StyleSegment,
    build_benchmark,
    default_speech_files,
    extract_prosody,
    plan_videos,
    read_raw_video,
    synthesize_speaker,
)
from sdt_core.synthetic.speaker import synthesize_pose
from tests.conftest import FIXTURES

LIBRI = FIXTURES / "speech" / "librispeech"
UTT_A = LIBRI / "librispeech_test-other" / "1688" / "1688-142285-0000.flac"
UTT_B = LIBRI / "librispeech_test-other" / "533" / "533-1066-0000.flac"
FPS = 15
ARM_SEGMENTS = ((1, 2), (2, 3), (4, 5), (5, 6))  # shoulder-elbow, elbow-wrist of each arm (121 indices)


@pytest.fixture(scope="module")
def speech_a() -> np.ndarray:
    return load_audio(UTT_A)


@pytest.fixture(scope="module")
def with_pause() -> tuple[np.ndarray, int, int]:
    """Two real utterances with 1.2 s of digital silence between them: (audio, first, end sample of the gap)."""
    a, b = load_audio(UTT_A), load_audio(UTT_B)
    gap = np.zeros(int(1.2 * SAMPLE_RATE), np.float32)
    return np.concatenate([a, gap, b]), len(a), len(a) + len(gap)


def _points(pose: np.ndarray) -> np.ndarray:
    """(N, 3, 137) -> neck-relative (N, 121, 2) float64."""
    return from_openpose137(pose.transpose(0, 2, 1)).astype(np.float64)


def _frame_db(audio: np.ndarray) -> np.ndarray:
    """Frame RMS in dB on the 15 fps grid, computed here independently, floored 50 dB below the loudest frame."""
    n = len(audio) * FPS // SAMPLE_RATE
    bounds = np.arange(n + 1) * SAMPLE_RATE // FPS
    db = np.array([10 * np.log10(np.mean(audio[a:b].astype(np.float64) ** 2) + 1e-12)
                   for a, b in itertools.pairwise(bounds)])
    return np.maximum(db, db.max() - 50.0)


def _mixed_segments(n: int) -> list[StyleSegment]:
    """Three segments that change hand and rest pose, so that transitions are exercised too."""
    styles = [Style("right", 1.5, "low", -8.0, 0.6, "sweep", 1.4), Style("left", 1.5, "raised", 8.0, 0.6, "point"),
              Style("both", 0.6, "clasped", 0.0, 0.15, "frame", 0.7)]
    cuts = [0, n // 3, 2 * n // 3, n]
    return [StyleSegment(cuts[i], cuts[i + 1], styles[i]) for i in range(3)]


def test_same_seed_gives_identical_keypoints_and_another_seed_does_not(speech_a: np.ndarray) -> None:
    """The same audio and seed give bit-identical keypoints and style; a different seed gives different ones."""
    one = synthesize_speaker(speech_a, 11)
    two = synthesize_speaker(speech_a, 11)
    other = synthesize_speaker(speech_a, 12)
    assert one.pose.dtype == np.float32
    assert one.pose.shape == (len(speech_a) * FPS // SAMPLE_RATE, 3, 137)
    assert np.array_equal(one.pose, two.pose)
    assert one.segments == two.segments
    assert not np.array_equal(one.pose, other.pose)
    # Even with the style fixed, the seed changes the motion (beat directions, noise, blinks).
    style = one.segments[0].style
    a = synthesize_speaker(speech_a, 1, segments=style).pose
    b = synthesize_speaker(speech_a, 2, segments=style).pose
    assert np.abs(a - b).max() > 1.0


def test_lip_opening_follows_speech_energy_and_closes_in_pauses(with_pause: tuple[np.ndarray, int, int]) -> None:
    """The inner-lip gap (121 points 71-75) correlates with frame energy above 0.6 and is nearly shut in a pause."""
    audio, gap_start, gap_end = with_pause
    take = synthesize_speaker(audio, 3, segments=Style("right", 1.0, "low", 0.0, 0.4))
    opening = lip_opening(_points(take.pose))
    db = _frame_db(audio)
    r = float(np.corrcoef(opening, db)[0, 1])
    assert r > 0.6, f"lip-energy Pearson r = {r:.3f}"
    inside_gap = np.arange((gap_start + 3200) * FPS // SAMPLE_RATE, (gap_end - 3200) * FPS // SAMPLE_RATE)
    assert len(inside_gap) >= 10
    assert opening[inside_gap].max() < 3.0
    loud = db > np.percentile(db, 75)
    assert np.median(opening[loud]) > 10.0


def test_arm_segments_keep_their_lengths(speech_a: np.ndarray) -> None:
    """Upper arms and forearms keep a constant length (within 1 %) through beats and style changes."""
    n = len(speech_a) * FPS // SAMPLE_RATE
    take = synthesize_speaker(speech_a, 5, segments=_mixed_segments(n))
    pts = _points(take.pose)
    for a, b in ARM_SEGMENTS:
        length = np.linalg.norm(pts[:, b] - pts[:, a], axis=-1)
        assert np.ptp(length) / length.mean() < 0.01, (a, b)


@pytest.mark.parametrize("rest_pose", REST_POSES)
def test_points_stay_in_the_image_and_out_of_the_undetected_corner(speech_a: np.ndarray, rest_pose: str) -> None:
    """Every produced point lies inside the 1280x720 image and none has x <= 3 and y <= 3."""
    take = synthesize_speaker(speech_a, 7, segments=Style("both", 1.5, rest_pose, 8.0, 0.6))
    pose = take.pose
    produced = pose[0, 2] > 0
    assert produced.sum() >= 121 + 1  # the 121 kept points and the neck
    x, y = pose[:, 0, produced], pose[:, 1, produced]
    assert not np.any((x <= 3) & (y <= 3))
    assert x.min() > 0 and x.max() < 1280 and y.min() > 0 and y.max() < 720
    assert np.all(pose[:, 1, ~produced] > 720)  # hips, legs, feet: undetected, below the frame


def test_frame_to_frame_motion_is_bounded(speech_a: np.ndarray) -> None:
    """At 15 fps no wrist moves more than 60 px between frames (0.18 shoulder widths: about 1 m/s, a fast stroke of
    the largest, most energetic style), and the face no more than 20 px."""
    n = len(speech_a) * FPS // SAMPLE_RATE
    pts = _points(synthesize_speaker(speech_a, 9, segments=_mixed_segments(n)).pose)
    step = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    assert step[:, [R_WRIST, L_WRIST]].max() < 60.0
    assert step[:, 9:79].max() < 20.0
    assert step[:, [R_WRIST, L_WRIST]].max() > 3.0  # and it does move


def test_styles_are_visible_in_the_motion(speech_a: np.ndarray) -> None:
    """Every hidden style factor shows in the motion: the dominant hand moves most and 'both' moves both hands
    alike; the rest pose sets where the hands are held ('raised' highest, 'sides' lowest and widest); a larger
    amplitude and a higher energy move the hands more; a preferred 'point' or 'sweep' reaches further out than
    'beat'. (Version 2: the idle hand joins two-handed strokes and holds, so the dominant hand leads by ~1.4x, no
    longer the 2x of the version-1 speaker.)"""
    def wrist_stats(style: Style) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pts = _points(synthesize_speaker(speech_a, 4, segments=style).pose)
        wrists = pts[:, [R_WRIST, L_WRIST]]
        energy = (np.diff(wrists, axis=0) ** 2).sum(-1).mean(0)  # (right, left) mean squared speed
        return energy, wrists[..., 1].mean(0), np.abs(wrists[..., 0]).max(0)  # heights (image y, down), reach

    right, _, _ = wrist_stats(Style("right", 1.0, "low", 0.0, 0.4))
    left, _, _ = wrist_stats(Style("left", 1.0, "low", 0.0, 0.4))
    both, _, _ = wrist_stats(Style("both", 1.0, "low", 0.0, 0.4))
    assert right[0] > 1.3 * right[1]
    assert left[1] > 1.3 * left[0]
    assert 0.67 < both[0] / both[1] < 1.5
    held = {rest: wrist_stats(Style("right", 1.0, rest, 0.0, 0.4)) for rest in REST_POSES}
    heights = {rest: stats[1][0] for rest, stats in held.items()}
    assert heights["raised"] + 30 < heights["clasped"] < heights["low"] - 30 < heights["sides"] - 30
    assert held["sides"][2][0] > held["clasped"][2][0] + 50
    small, _, _ = wrist_stats(Style("right", 0.6, "clasped", 0.0, 0.4))
    large, _, _ = wrist_stats(Style("right", 1.5, "clasped", 0.0, 0.4))
    assert large[0] > 2 * small[0]
    calm, _, _ = wrist_stats(Style("right", 1.0, "clasped", 0.0, 0.4, "beat", 0.7))
    lively, _, _ = wrist_stats(Style("right", 1.0, "clasped", 0.0, 0.4, "beat", 1.4))
    assert lively.sum() > 1.3 * calm.sum()
    reach = {form: wrist_stats(Style("right", 1.0, "low", 0.0, 0.6, form))[2][0]
             for form in ("beat", "point", "sweep")}
    assert reach["point"] > reach["beat"] + 20 and reach["sweep"] > reach["beat"] + 20


def test_yin_finds_the_pitch_of_a_200_hz_tone() -> None:
    """A 200 Hz tone gets F0 within 3 Hz in every frame it fills, full voicing there, and F0 0 in the silence."""
    t = np.arange(3 * SAMPLE_RATE) / SAMPLE_RATE
    x = np.where((t >= 1.0) & (t < 2.0), 0.3 * np.sin(2 * np.pi * 200.0 * t), 0.0)
    p = extract_prosody(x)
    inside = np.arange(16, 29)
    assert np.all(np.abs(p.f0_hz[inside] - 200.0) < 3.0)
    assert np.all(p.voicing[inside] > 0.9)
    assert np.all(p.f0_hz[:13] == 0) and np.all(p.f0_hz[32:] == 0)


def test_energy_envelope_follows_a_tone_burst() -> None:
    """The energy, loudness, pause and onset features switch exactly where a 1.0-2.0 s tone burst starts and ends."""
    t = np.arange(3 * SAMPLE_RATE) / SAMPLE_RATE
    rng = np.random.default_rng(0)
    x = np.where((t >= 1.0) & (t < 2.0), 0.3 * np.sin(2 * np.pi * 440.0 * t), 0.0) + 1e-4 * rng.standard_normal(len(t))
    p = extract_prosody(x)
    assert p.num_frames == 45
    assert np.all(p.loudness[15:30] > 0.95) and np.all(p.energy_db[15:30] > -1.0)
    assert np.all(p.loudness[:15] == 0) and np.all(p.loudness[30:] == 0)
    assert not p.pause[15:30].any() and p.pause[:14].all() and p.pause[31:].all()
    assert abs(int(np.argmax(p.onset)) - 15) <= 1


def test_prosody_of_real_speech_is_plausible(speech_a: np.ndarray) -> None:
    """On a real utterance the voiced share, median F0 and syllable-nucleus rate fall in ranges typical of speech."""
    p = extract_prosody(speech_a)
    voiced = p.f0_hz > 0
    assert 0.2 < voiced.mean() < 0.8
    assert 70.0 < np.median(p.f0_hz[voiced]) < 300.0
    speech_seconds = (~p.pause).sum() / FPS
    assert 1.0 < len(p.nuclei_s) / speech_seconds < 6.0
    assert np.all(np.diff(p.nuclei_s) > 0.1)
    assert p.nuclei_prominence.max() == 1.0 and p.nuclei_prominence.min() > 0


def test_default_files_and_video_plan_cover_the_fixtures() -> None:
    """All 351 LibriSpeech fixtures are listed; the plan uses each once and pools single-utterance readers."""
    files = default_speech_files(FIXTURES)
    assert len(files) == 351
    assert sum("test-other" in str(f) for f in files) == 100
    plans = plan_videos(files, min_video_seconds=45.0, max_video_seconds=150.0)
    used = [u.path for p in plans for u in p.utterances]
    assert sorted(used) == sorted(files)
    assert all(p.speech_seconds >= 45.0 for p in plans)
    pooled = [p for p in plans if p.video_id.startswith("lspool_")]
    assert pooled and all("+" in p.speaker_id for p in pooled)
    assert {p.speaker_id for p in plans if not p.video_id.startswith("lspool_")} >= {"1688", "533"}
    with pytest.raises(DataError, match="99999"):
        plan_videos(files, speakers=["1688", "99999"])


def test_build_writes_the_documented_raw_videos(tmp_path: Path) -> None:
    """build_benchmark on two readers writes npz/wav pairs with the documented keys, shapes, fps and lengths."""
    files = default_speech_files(FIXTURES)
    kwargs = {"speakers": ["533", "3005"], "fixtures_root": FIXTURES, "min_video_seconds": 20.0,
              "max_video_seconds": 40.0, "min_segment_seconds": 8.0, "max_segment_seconds": 14.0}
    result = build_benchmark(tmp_path / "a", files, 3, **kwargs)
    out = tmp_path / "a"
    ids = sorted(v.video_id for v in result.videos)
    assert ids == ["ls3005_00", "ls3005_01", "ls533_00", "ls533_01"]
    styles = json.loads((out / "styles.json").read_text())
    assert sorted(styles["videos"]) == ids and styles["_meta"]["seed"] == 3
    attribution = (out / "ATTRIBUTION.md").read_text()
    assert ATTRIBUTION_CREDIT in attribution

    keys = {"pose", "fps", "style", "speaker_id", "source_files", "utterances"}
    for vid in ids:
        with np.load(out / f"{vid}.npz", allow_pickle=False) as d:
            assert set(d.files) == keys
            pose = d["pose"]
            assert pose.dtype == np.float32 and pose.ndim == 3 and pose.shape[1:] == (3, 137)
            assert d["fps"].dtype.kind == "i" and int(d["fps"]) == 15
            assert str(d["speaker_id"]) == vid[2:].split("_")[0]
            sources = json.loads(str(d["source_files"]))
            labels = json.loads(str(d["style"]))
        assert all((FIXTURES / s).is_file() and s in attribution for s in sources)
        assert labels[0]["start_frame"] == 0 and labels[-1]["end_frame"] == pose.shape[0]
        for prev, nxt in itertools.pairwise(labels):
            assert prev["end_frame"] == nxt["start_frame"]
        assert all(set(seg) == {"start_frame", "end_frame", "dominant_hand", "amplitude", "rest_pose", "head_tilt",
                                "gesture_rate", "preferred_form", "energy"} for seg in labels)
        assert labels == styles["videos"][vid]["segments"]
        with wave.open(str(out / f"{vid}.wav"), "rb") as w:
            assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (1, 2, 16000)
            samples = w.getnframes()
        assert pose.shape[0] == samples * 15 // 16000
        assert len(load_audio(out / f"{vid}.wav")) == samples
        raw = read_raw_video(out / f"{vid}.npz")
        assert raw.fps == 15 and len(raw.segments) == len(labels)
    assert any(len(styles["videos"][v]["segments"]) > 1 for v in ids)

    # The keypoints are a function of the written wav: re-made from it, the labels and the video's seed stream
    # (SeedSequence([seed, crc32(video_id)]), third child), they equal the stored ones.
    first = ids[0]
    motion = np.random.SeedSequence([3, zlib.crc32(first.encode())]).spawn(3)[2]
    remade = synthesize_pose(extract_prosody(load_audio(out / f"{first}.wav")), read_raw_video(out / f"{first}.npz")
                             .segments, motion)
    assert np.array_equal(remade, read_raw_video(out / f"{first}.npz").pose)

    # The same seed and files give byte-identical files.
    again = build_benchmark(tmp_path / "b", files, 3, **kwargs)
    assert [v.video_id for v in again.videos] == [v.video_id for v in result.videos]
    for name in sorted(p.name for p in out.iterdir()):
        assert (out / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name

