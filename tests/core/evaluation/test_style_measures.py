"""The style browser's measures and names, on the default model's real probe motion, and the cached table."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sdt_core import keypoints as kp
from sdt_core.cli.styles import build_styles
from sdt_core.data import DEFAULT_MODEL
from sdt_core.errors import CheckpointError
from sdt_core.evaluation.style_measures import measure_motion, name_styles
from sdt_core.formats.checkpoint import load_model
from sdt_core.formats.style_table import read_table, style_folder, thumbnail_path
from sdt_core.inference.style_probe import PROBE_FRAMES, probe_batches

ROWS = (0, 1024, 3526, 3584)  # beyond the old cap of 1023, and the table's last row (3,585 rows)


@pytest.fixture(scope="module")
def probe():
    rows, motion = next(probe_batches(load_model(DEFAULT_MODEL), ROWS))
    return rows, motion


def test_probe_is_the_rows_motion(probe):
    rows, motion = probe
    assert rows.tolist() == list(ROWS)
    assert motion.shape == (len(ROWS), PROBE_FRAMES, kp.NUM_POINTS, 2)
    assert np.ptp(motion[:, :, kp.R_WRIST], axis=1).max() > 0.5  # the wrists move (pixels) ...
    assert np.abs(motion[0] - motion[2]).max() > 1.0  # ... and two rows move differently


def test_handedness_follows_the_moving_wrist(probe):
    motion = probe[1][:1].copy()  # (1, T, 121, 2)
    right_only, left_only = motion.copy(), motion.copy()
    right_only[:, :, kp.L_WRIST] = motion[:, :, kp.L_WRIST].mean(axis=1, keepdims=True)  # the left wrist held
    left_only[:, :, kp.R_WRIST] = motion[:, :, kp.R_WRIST].mean(axis=1, keepdims=True)
    assert measure_motion(right_only)[1][0] == pytest.approx(1.0)
    assert measure_motion(left_only)[1][0] == pytest.approx(-1.0)


def test_height_and_size_in_shoulder_widths(probe):
    motion = probe[1]
    height, _, size = measure_motion(motion)
    raised = motion.copy()
    width = np.linalg.norm(motion[:, :, kp.R_SHOULDER] - motion[:, :, kp.L_SHOULDER], axis=-1).mean(axis=1)
    raised[:, :, [kp.R_WRIST, kp.L_WRIST], 1] -= width[:, None, None] * 0.5  # both wrists half a width higher
    assert measure_motion(raised)[0] == pytest.approx(height + 0.5)
    doubled = motion.copy()
    centre = motion[:, :, [kp.R_WRIST, kp.L_WRIST]].mean(axis=1, keepdims=True)
    doubled[:, :, [kp.R_WRIST, kp.L_WRIST]] = centre + 2 * (motion[:, :, [kp.R_WRIST, kp.L_WRIST]] - centre)
    assert measure_motion(doubled)[2] == pytest.approx(2 * size)
    big = motion * 3.0  # the same speaker three times larger in pixels: the same measures
    assert np.allclose(measure_motion(big)[0], height) and np.allclose(measure_motion(big)[2], size)


def test_names_by_thirds():
    rows = np.arange(6)
    named = name_styles(rows, np.array([-0.7, -0.6, -0.5, -0.72, -0.61, -0.4]),
                        np.array([0.3, -0.3, 0.0, 0.1, -0.1, 0.09]), np.array([0.01, 0.02, 0.03, 0.04, 0.05, 0.06]))
    assert [m.name for m in named] == ["low hands, right, small", "mid hands, left, small",
                                       "high hands, both, medium", "low hands, right, medium",
                                       "mid hands, left, broad", "high hands, both, broad"]


@pytest.mark.slow
def test_table_is_built_once_and_grows(tmp_path, monkeypatch):
    monkeypatch.setenv("SDT_CACHE_DIR", str(tmp_path))
    folder = build_styles(DEFAULT_MODEL, [3526, 1024])
    assert folder == style_folder(DEFAULT_MODEL) and folder.parent == tmp_path / "styles"
    table = read_table(folder)
    assert table.num_templates == load_model(DEFAULT_MODEL).num_templates
    assert [m.row for m in table.rows] == [1024, 3526]
    assert thumbnail_path(folder, 3526).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    build_styles(DEFAULT_MODEL, [0])  # a later run adds rows to the same table
    grown = read_table(folder)
    assert [m.row for m in grown.rows] == [0, 1024, 3526]
    assert grown.by_row()[3526].height == pytest.approx(table.by_row()[3526].height)
    assert all(m.name.endswith(("small", "medium", "broad")) for m in grown.rows)
    data = json.loads((folder / "styles.json").read_text())
    data["version"] = 99
    (folder / "styles.json").write_text(json.dumps(data))
    with pytest.raises(CheckpointError, match=r"styles\.json: unreadable style table"):
        read_table(folder)
