"""`sdt train-renderer` end to end on the fixture video, a few steps of a tiny renderer: the file, figures, grid."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from sdt_core.cli.commands import main
from sdt_core.render.renderer_file import load_renderer
from tests.core.render.conftest import PREPARED, VIDEO


@pytest.mark.slow
def test_train_renderer_writes_a_renderer_its_figures_and_a_grid(tmp_path, capsys):
    """23 training and 6 test frames; L1, SSIM and PSNR for the copy baseline, the coarse warp and the refined
    output; a 5-column grid of 4 test frames; the renderer file loads with its canvas and figures."""
    out, grid, report = tmp_path / "r.safetensors", tmp_path / "grid.png", tmp_path / "run.json"
    assert main(["train-renderer", str(PREPARED), "--video", str(VIDEO), "-o", str(out), "--size", "160x128",
                 "--steps", "2", "--batch", "1", "--ngf", "4", "--grid", str(grid), "--report", str(report),
                 "--blur-faces", "-q"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["train_frames"] == 23 and summary["test_frames"] == 6 and summary["steps"] == 2
    figures = summary["figures"]
    assert set(figures) == {"copy source", "coarse warp", "warp + refinement"}
    for values in figures.values():
        assert 0 < values["l1"] < 1 and 0 < values["ssim"] <= 1 and values["psnr"] > 5
    generator, info = load_renderer(out)
    assert generator.config == info.network
    assert info.size == (160, 128) and info.training["figures"] == figures and info.network.ngf == 4
    assert json.loads(report.read_text())["figures"] == figures
    image = cv2.imread(str(grid))
    assert image.shape == (28 + 4 * 160, 5 * 128, 3)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_train_renderer_bad_inputs(tmp_path, capsys):
    """A file that is not a prepared video, or a canvas the networks cannot take: exit 2, a clear message."""
    bad = tmp_path / "x.npz"
    np.savez(bad, something=np.zeros(3))
    assert main(["train-renderer", str(bad), "--video", str(VIDEO), "-o", str(tmp_path / "r.safetensors")]) == 2
    assert "x.npz: not a prepared video" in capsys.readouterr().err
    assert main(["train-renderer", str(PREPARED), "--video", str(VIDEO), "-o", str(tmp_path / "r.safetensors"),
                 "--size", "100x64"]) == 2
    assert "multiples of 32" in capsys.readouterr().err
    assert not (tmp_path / "r.safetensors").exists()
