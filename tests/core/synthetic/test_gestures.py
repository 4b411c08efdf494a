"""The v2 speaker's gesture structure on real speech: Kendon's phases, the stroke vocabulary, rest and posture
changes, and the calibration against the targets and the nine real speakers for a fixed seed."""

from __future__ import annotations

import collections

import numpy as np
import pytest

from sdt_core.audio.decode import SAMPLE_RATE, load_audio
from sdt_core.keypoints import from_openpose137
from sdt_core.synthetic import FORMS, Style, StyleSegment, build_benchmark, extract_prosody, plan_gestures
from sdt_core.synthetic.calibration import calibrate
from sdt_core.synthetic.gestures import REST_SPECS, rest_value
from sdt_core.synthetic.kinematics import ViaTrack, minimum_jerk
from tests.conftest import FIXTURES

READER = FIXTURES / "speech" / "librispeech" / "librispeech_test-other" / "1998"
HELD_OUT = ("533", "3080", "2609", "3005")  # the readers the default model's card is measured on


@pytest.fixture(scope="module")
def speech():
    """Six real utterances with 1.2 s pauses between them (about 60 s)."""
    parts = []
    for f in sorted(READER.glob("*.flac"))[:6]:
        parts += [load_audio(f), np.zeros(int(1.2 * SAMPLE_RATE), np.float32)]
    return np.concatenate(parts)


def test_minimum_jerk_tracks_stop_at_their_via_points():
    """A track passes through its via-points with zero velocity there and holds between equal values."""
    track = ViaTrack(np.zeros(1))
    track.move(1.0, 1.5, np.array([2.0]))
    track.move(2.0, 2.4, np.array([-1.0]))
    t = np.array([0.0, 1.0, 1.25, 1.5, 1.75, 2.0, 2.4, 3.0])
    assert track.sample(t)[:, 0] == pytest.approx([0, 0, 1.0, 2, 2, 2, -1, -1])
    eps = 1e-4
    for at in (1.0, 1.5, 2.0, 2.4):
        assert abs(track.sample(np.array([at + eps]))[0, 0] - track.sample(np.array([at - eps]))[0, 0]) < 1e-6
    assert minimum_jerk(np.array([0.5]))[0] == pytest.approx(0.5)


def test_gesture_units_follow_kendons_phases(speech):
    """Units start before their first stroke (preparation) and end after the last (retraction); strokes fall on
    syllable nuclei in speech; the hands hold still while speech goes on; between units, in the long pauses, the
    hands are back at rest; more than one form, two-handed strokes and rest changes occur."""
    prosody = extract_prosody(speech)
    n = prosody.num_frames
    segments = [StyleSegment(0, n // 2, Style("right", 1.0, "low", 0.0, 0.6, "present", 1.0)),
                StyleSegment(n // 2, n, Style("both", 1.2, "clasped", 3.0, 0.6, "frame", 1.2))]
    plan = plan_gestures(prosody, segments, np.random.default_rng(0))
    assert len(plan.units) >= 4 and len(plan.strokes) >= 15
    nuclei = set(np.round(prosody.nuclei_s, 6))
    for stroke in plan.strokes:
        assert round(stroke.time, 6) in nuclei and not prosody.pause[int(stroke.time * 15)]
    for unit in plan.units:
        inside = [s.time for s in plan.strokes if unit.start <= s.time <= unit.end]
        assert inside and unit.start < min(inside) - 0.1 and unit.end > max(inside) + 0.3
    forms = collections.Counter(s.form for s in plan.strokes)
    assert len(forms) >= 3 and set(forms) <= set(FORMS)
    assert any(len(s.hands) == 2 and s.symmetric for s in plan.strokes)
    # Rest: in the middle of the gaps between units both hands sit at a rest position.
    t = (np.arange(n) + 0.5) / 15
    rests = np.array([[rest_value(r, h, seg.style)[:2] for r in REST_SPECS for seg in segments] for h in (0, 1)])
    for a, b in zip(plan.units[:-1], plan.units[1:], strict=True):
        if b.start - a.end > 0.4:
            mid = np.array([(a.end + b.start) / 2])
            for h in (0, 1):
                uv = plan.tracks[h].sample(mid)[0, :2]
                assert np.min(np.linalg.norm(rests[h] - uv, axis=-1)) < 1e-6
    # Holds: the lead hand keeps still for at least 0.3 s somewhere inside a unit while speech goes on.
    uv = plan.tracks[0].sample(t)[:, :2]
    still = np.linalg.norm(np.diff(uv, axis=0), axis=-1) < 1e-9
    speaking = ~prosody.pause[1:]
    in_unit = np.zeros(n - 1, bool)
    for unit in plan.units:
        in_unit |= (t[1:] > unit.start) & (t[1:] < unit.end)
    run = longest = 0
    for ok in still & speaking & in_unit:
        run = run + 1 if ok else 0
        longest = max(longest, run)
    assert longest >= 5


@pytest.mark.slow
def test_calibrated_statistics_for_a_fixed_seed(tmp_path):
    """The held-out readers built with seed 1 meet every calibration check: within-4 s wrist std 6-10 %, wrist
    speed 2-3.5 %/frame, under 0.1 of the velocity power above 4 Hz, constant limb lengths, whole-recording wrist
    std inside the nine real speakers' range, body keypoint means and stds near theirs."""
    build = build_benchmark(tmp_path / "raw", seed=1, speakers=HELD_OUT, fixtures_root=FIXTURES)
    seqs = []
    for video in build.videos:
        with np.load(tmp_path / "raw" / f"{video.video_id}.npz") as d:
            seqs.append(from_openpose137(d["pose"].transpose(0, 2, 1)).astype(np.float64))
    report = calibrate(seqs)
    assert report.ok, report.markdown()
    assert 0.06 <= report.stats.window_std <= 0.10 and 0.02 <= report.stats.speed <= 0.035
    assert report.stats.high_share < 0.1 and max(report.stats.limb_spread.values()) < 1e-5
