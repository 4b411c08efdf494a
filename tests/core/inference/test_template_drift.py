"""The drifting style: its schedule (rows, change times, bounds) and the generation that joins its stretches."""

import numpy as np
import pytest

from sdt_core.errors import TemplateError
from sdt_core.inference.template_choice import TemplateChoice, resolve_template
from sdt_core.inference.template_drift import DEFAULT_HOLD_S, HOLD_JITTER, TemplateDrift, drift_row_at
from sdt_core.inference.window_plan import frame_to_sample, generate_windows

TABLE = np.random.default_rng(3).standard_normal((12, 4)).astype(np.float32)
FPS = 15


def test_schedule_is_seeded_varied_and_within_its_bounds():
    """Rows and change times depend only on the seed; no row follows itself; each hold lies within ±30 % of the
    mean; the first row is the one a random take of the same seed draws."""
    a, b = TemplateDrift(TABLE, 5, hold_s=3.0), TemplateDrift(TABLE, 5, hold_s=3.0)
    a.describe(120.0)
    b.describe(30.0)
    b.describe(120.0)  # drawn in two steps: the same schedule
    assert a.rows == b.rows and a.changes_s == b.changes_s
    holds = np.diff([0.0, *a.changes_s])
    assert holds.min() >= 3.0 * (1 - HOLD_JITTER) - 1e-9 and holds.max() <= 3.0 * (1 + HOLD_JITTER) + 1e-9
    assert 2.8 < holds.mean() < 3.2
    assert all(x != y for x, y in zip(a.rows, a.rows[1:], strict=False))
    assert len(set(a.rows)) > 6  # it visits much of the table
    assert a.rows[0] == resolve_template(TemplateChoice("random"), TABLE, 4, 5).description["row"]
    other = TemplateDrift(TABLE, 6, hold_s=3.0)
    other.describe(120.0)  # another seed: other rows and other change times
    assert other.rows != a.rows and other.changes_s != a.changes_s


def test_spec_parses_prints_and_refuses_bad_bounds():
    """drift, drift:H and drift:H:E round-trip; holds outside 1..10 s and fades longer than the shortest hold are
    refused with the bound named."""
    for spec in ("drift", "drift:2.5", "drift:2.5:0.5"):
        assert str(TemplateChoice.parse(spec)) == spec
    assert TemplateChoice.parse("drift:2.5").hold_s == 2.5
    assert str(TemplateChoice.parse(f"drift:{DEFAULT_HOLD_S:g}")) == "drift"  # the default hold prints as plain drift
    assert TemplateChoice() == TemplateChoice.parse("drift")  # the default take
    with pytest.raises(TemplateError, match="1 to 10 s"):
        TemplateChoice.parse("drift:0.5")
    with pytest.raises(TemplateError, match="1 to 10 s"):
        TemplateChoice.parse("drift:30")
    with pytest.raises(TemplateError, match=r"within 0\.\.1\.4 s"):
        TemplateChoice.parse("drift:2:1.5")
    with pytest.raises(TemplateError, match="expected one of"):
        TemplateChoice.parse("drift:x")


def test_resolved_drift_records_its_rows_and_starts_at_its_first_row():
    """The resolved drift's vector is its first row; the record lists the rows and changes within the take."""
    resolved = resolve_template(TemplateChoice.parse("drift:2.5"), TABLE, 4, 9)
    assert resolved.drift is not None
    np.testing.assert_array_equal(resolved.vector, TABLE[resolved.drift.rows[0]])
    record = resolved.record(10.0)
    assert record["spec"] == "drift:2.5" and record["seed"] == 9 and record["hold_s"] == 2.5
    assert len(record["rows"]) == len(record["changes_s"]) + 1
    assert max(record["changes_s"]) <= 10.0 and 3 <= len(record["changes_s"]) <= 6
    one = resolve_template(TemplateChoice(), TABLE[:1], 4, 9)  # one row: nothing to drift to
    assert one.drift is None and one.description["row"] == 0


def _fake_infer(samples: np.ndarray, frames: int, template: np.ndarray | None) -> np.ndarray:
    """A stand-in generator: every frame is the template plus the audio level (so stretches are told apart)."""
    assert template is not None and frames >= 64
    level = np.array([samples[frame_to_sample(f): frame_to_sample(f + 1)].mean() for f in range(frames)])
    return np.repeat(template[None], frames, axis=0) + level[:, None]


@pytest.mark.parametrize("seconds", [2.0, 7.3, 61.0])
def test_generation_uses_each_row_over_its_stretch_and_fades_between(seconds):
    """Each frame away from a change is its row's output; across a change the output fades from one row to the
    next without a jump; the take is as long as the audio, whatever the block size of the stream."""
    wave = np.zeros(int(seconds * 16000), np.float32)
    drift = TemplateDrift(TABLE, 4, hold_s=3.0, ease_s=1.0)
    lengths = []

    def infer(samples, frames, template):
        lengths.append(frames)
        return _fake_infer(samples, frames, template)

    out = generate_windows(infer, [wave], fps=FPS, expected_samples=wave.size, template=drift)
    frames = int(seconds * FPS)
    assert out.shape == (frames, 4)
    assert len(set(lengths)) == 1  # one window length (the torch path plans its kernels once)
    blocks = [wave[i:i + 3001] for i in range(0, wave.size, 3001)]
    again = generate_windows(_fake_infer, blocks, fps=FPS, expected_samples=wave.size,
                             template=TemplateDrift(TABLE, 4, hold_s=3.0, ease_s=1.0))
    np.testing.assert_array_equal(out, again)
    changes = [round(c * FPS) for c in drift.changes_s if round(c * FPS) < frames]
    bounds = [0, *changes, frames]
    for k in range(len(bounds) - 1):  # the middle of each stretch is its row
        lo, hi = bounds[k] + 8, bounds[k + 1] - 8
        if lo < hi:
            np.testing.assert_allclose(out[lo:hi], np.repeat(TABLE[drift.rows[k]][None], hi - lo, 0), atol=1e-6)
    step = np.abs(np.diff(out, axis=0)).max()
    biggest = max((np.abs(TABLE[a] - TABLE[b]).max() for a, b in zip(drift.rows, drift.rows[1:], strict=False)),
                  default=0.0)
    assert step <= 0.35 * biggest + 1e-6  # a 15-frame fade: no frame-to-frame jump of a hard cut


def test_drift_take_keeps_its_rows_strength():
    """On real speech with the default model, a drift's first stretch is the seed's random take and later
    stretches differ from it."""
    from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH
    from sdt_core.formats.checkpoint import load_model
    from sdt_core.inference.generate_file import generate_take

    model = load_model(DEFAULT_MODEL)
    ours = generate_take(model, DEMO_SPEECH, template=TemplateChoice.parse("drift:2"), seed=3)
    fixed = generate_take(model, DEMO_SPEECH, template=TemplateChoice("random"), seed=3)
    assert len(ours.template_info["rows"]) >= 3 and ours.keypoints.shape == fixed.keypoints.shape
    first = round(ours.template_info["changes_s"][0] * 15) - 8  # before the first fade
    near = np.abs(ours.keypoints[:first] - fixed.keypoints[:first]).mean()
    later = np.abs(ours.keypoints[first + 30:] - fixed.keypoints[first + 30:]).mean()
    assert near < 0.25 * later, (near, later)


def test_the_row_at_a_time_follows_the_record():
    """A take's record names the row held at any time: each row until the middle of its fade, the next after it;
    a record that is not a drift's gives None."""
    record = TemplateDrift(TABLE, 3).describe(20.0)
    rows, changes = record["rows"], record["changes_s"]
    assert drift_row_at(record, 0.0) == rows[0] and drift_row_at(record, 1e9) == rows[-1]
    for k, c in enumerate(changes):
        assert drift_row_at(record, c - 1e-3) == rows[k] and drift_row_at(record, c + 1e-3) == rows[k + 1]
    assert drift_row_at({"spec": "row:3", "row": 3}, 1.0) is None
    assert drift_row_at({"rows": rows, "changes_s": changes[:-1]}, 1.0) is None


def test_a_drift_with_draw_rows_visits_only_them_and_starts_where_random_does():
    """With draw rows, every row of the drift is one of them (none twice in a row) and the first is the row a
    random take of the same seed draws from them; without, the schedule is the whole table's, as before."""
    pool = [1, 4, 6, 9, 11]
    drift = TemplateDrift(TABLE, 5, hold_s=3.0, pool=np.array(pool))
    drift.describe(120.0)
    assert set(drift.rows) <= set(pool) and len(set(drift.rows)) == len(pool)
    assert all(x != y for x, y in zip(drift.rows, drift.rows[1:], strict=False))
    assert drift.rows[0] == resolve_template(TemplateChoice("random"), TABLE, 4, 5, pool).description["row"]
    whole, everything = TemplateDrift(TABLE, 5, hold_s=3.0), TemplateDrift(TABLE, 5, hold_s=3.0,
                                                                           pool=np.arange(12))
    whole.describe(60.0)
    everything.describe(60.0)  # naming every row draws exactly what no draw rows draw
    assert whole.rows == everything.rows and whole.changes_s == everything.changes_s
    record = resolve_template(TemplateChoice(), TABLE, 4, 5, pool).record(30.0)
    assert record["drawn_from"] == "5 of 12 rows" and set(record["rows"]) <= set(pool)


@pytest.mark.parametrize(("pool", "message"), [([3, 3], "twice"), ([0, 12], r"0\.\.11"), ([], "non-empty"),
                                               ([2], "at least 2")])
def test_bad_draw_rows_are_named(pool, message):
    """Draw rows that repeat, leave the table, are empty or too few to drift between are refused by name."""
    with pytest.raises(TemplateError, match=message):
        TemplateDrift(TABLE, 0, pool=np.array(pool, dtype=int))
