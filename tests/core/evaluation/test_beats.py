"""Beat consistency on 2-D keypoints: audio onsets, motion beats, the score, and its reference rows on real speech."""

import numpy as np
import pytest

from sdt_core.audio.decode import SAMPLE_RATE, load_audio
from sdt_core.evaluation.beats import (
    BeatConfig,
    beat_consistency,
    clip_beat_score,
    mean_joint_speed,
    mismatched,
    motion_beats,
    onset_times,
)
from sdt_core.keypoints import from_openpose137
from sdt_core.synthetic import Style, synthesize_speaker
from tests.conftest import FIXTURES

FPS = 15
UTTERANCES = [FIXTURES / "speech" / "librispeech" / "librispeech_test-other" / "1688" / f"1688-142285-000{i}.flac"
              for i in range(3)]


def test_onsets_of_tone_bursts():
    """Each of three plucked tones in low noise (5 ms attack, 80 ms exponential decay) gives one onset within 40 ms
    of its start, and nothing else."""
    rng = np.random.default_rng(0)
    t = np.arange(3 * SAMPLE_RATE) / SAMPLE_RATE
    x = 1e-4 * rng.standard_normal(len(t))
    starts = (0.5, 1.2, 2.1)
    for s in starts:
        u = t - s
        envelope = np.where(u >= 0, np.clip(u / 0.005, 0, 1) * np.exp(-np.clip(u, 0, None) / 0.08), 0.0)
        x += 0.3 * envelope * np.sin(2 * np.pi * 440.0 * t)
    found = onset_times(x)
    assert len(found) == 3
    assert np.abs(found - np.array(starts)).max() < 0.04


def _swaying(n: int, period: int = 16) -> np.ndarray:
    """A body translating steadily with a superimposed oscillation: its speed dips (never to rest) once a period,
    at frames period/2 + k·period."""
    x = 2.0 * np.arange(n) + (2.0 * 0.5 * period / (2 * np.pi)) * np.sin(2 * np.pi * np.arange(n) / period)
    pts = np.zeros((n, 121, 2))
    pts[:, :, 0] = x[:, None]
    return pts


def test_score_of_motion_beats_on_and_beside_the_onsets():
    """Onsets exactly on the speed minima score 1; onsets 0.1 s beside them score exp(-1/2) with σ = 0.1 s."""
    pts = _swaying(64)
    norm = mean_joint_speed([pts])
    beats = motion_beats(pts, norm)
    expected = (np.arange(8, 64 - 3, 16) + 0.5) / FPS
    assert all(np.allclose(b, expected) for b in beats)  # every joint moves alike
    on = clip_beat_score(pts, expected, norm)
    assert on.value == pytest.approx(1.0) and on.count == 6 * len(expected)
    beside = clip_beat_score(pts, expected + 0.1, norm, BeatConfig(sigma_s=0.1))
    assert beside.value == pytest.approx(np.exp(-0.5))
    assert clip_beat_score(pts, expected + 0.3, norm).value == pytest.approx(np.exp(-0.5))  # default σ 0.3 s
    # A still body has no beats (speed under the threshold): it scores 0, not a high recall.
    assert clip_beat_score(np.zeros((64, 121, 2)), expected, np.ones(6)).value == 0.0


@pytest.fixture(scope="module")
def benchmark_clips():
    """64-frame clips (every 32 frames) of the benchmark speaker on three real utterances, with their audio."""
    audio = np.concatenate([np.concatenate([load_audio(u), np.zeros(SAMPLE_RATE // 2, np.float32)])
                            for u in UTTERANCES])
    take = synthesize_speaker(audio, 0, segments=Style("right", 1.2, "low", 0.0, 0.7, "beat", 1.2))
    pts = from_openpose137(take.pose.transpose(0, 2, 1)).astype(np.float64)
    clips, onsets = [], []
    for start in range(0, len(pts) - 64, 32):
        clips.append(pts[start : start + 64])
        a = start * SAMPLE_RATE // FPS
        onsets.append(onset_times(audio[a : a + 64 * SAMPLE_RATE // FPS]))
    return clips, onsets


def test_real_motion_scores_above_mismatched_audio(benchmark_clips):
    """The benchmark speaker's beats follow its own speech: BC against its own onsets is clearly above BC against
    another clip's onsets (the mismatched-audio reference row)."""
    clips, onsets = benchmark_clips
    assert len(clips) >= 8
    norm = mean_joint_speed(clips)
    own = beat_consistency(clips, onsets, norm)
    other = beat_consistency(clips, mismatched(onsets), norm)
    assert 0.0 < other < own <= 1.0
    assert own - other > 0.03
