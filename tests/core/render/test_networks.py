"""The renderer's networks at a tiny size: the documented shapes, a soft segmentation that partitions, the file."""

from __future__ import annotations

import pytest
import torch

from sdt_core.errors import CheckpointError
from sdt_core.render.networks import Discriminator, NetworkConfig, ResUNet, WarpGenerator
from sdt_core.render.pose_inputs import COARSE_SPREAD
from sdt_core.render.renderer_file import RendererInfo, load_renderer, save_renderer

TINY = NetworkConfig(ngf=4, max_channels=8, levels=5, blocks=1, ndf=2)


def _inputs(b: int, h: int, w: int) -> tuple[torch.Tensor, ...]:
    torch.manual_seed(0)
    transforms = torch.tensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]).expand(b, 8, 2, 3).clone()
    transforms[:, 3, 0, 2] = 2.5  # one limb shifted
    return (torch.rand(b, 3, h, w) * 2 - 1, torch.rand(b, 13, h, w), torch.rand(b, 13, h, w),
            torch.log_softmax(torch.randn(b, 9, h, w), dim=1), transforms)


def test_generator_forward_has_the_documented_shapes():
    """B=2 at 64 x 32: image, foreground and background (B, 3, H, W), mask (B, 1), segmentation (B, 9) summing to
    1 at every pixel, warped layers (B, 8, 3); the output is the mask's blend of foreground and background."""
    g = WarpGenerator(TINY)
    out = g(*_inputs(2, 64, 32))
    assert out.image.shape == out.foreground.shape == out.background.shape == (2, 3, 64, 32)
    assert out.mask.shape == (2, 1, 64, 32) and out.segmentation.shape == (2, 9, 64, 32)
    assert out.warped.shape == (2, 8, 3, 64, 32)
    torch.testing.assert_close(out.segmentation.sum(dim=1), torch.ones(2, 64, 32))
    torch.testing.assert_close(out.image, out.foreground * out.mask + out.background * (1 - out.mask))
    assert out.image.abs().max() <= 1


def test_unet_and_discriminator_shapes():
    """The U-Net keeps the size and maps channels; the critic gives one score per image (>= 128 px)."""
    assert ResUNet(5, 7, TINY)(torch.zeros(1, 5, 64, 96)).shape == (1, 7, 64, 96)
    assert Discriminator(TINY)(torch.zeros(3, 3, 128, 160)).shape == (3,)


def test_renderer_file_round_trip(tmp_path):
    """Saved and loaded, the generator gives the same images (float32 exactly, float16 closely); a wrong file
    fails with its name."""
    g = WarpGenerator(TINY).eval()
    info = RendererInfo(network=TINY, size=(64, 32), coarse_spread=COARSE_SPREAD, training={"steps": 0})
    x = _inputs(1, 64, 32)
    with torch.no_grad():
        want = g(*x).image
        full, read = load_renderer(save_renderer(g, info, tmp_path / "r32.safetensors", half=False))
        half, _ = load_renderer(save_renderer(g, info, tmp_path / "r16.safetensors"))
        assert read == info
        torch.testing.assert_close(full(*x).image, want, atol=0, rtol=0)
        assert (half(*x).image - want).abs().mean() < 5e-3
    (tmp_path / "bad.safetensors").write_bytes(b"nonsense")
    with pytest.raises(CheckpointError, match=r"bad\.safetensors"):
        load_renderer(tmp_path / "bad.safetensors")
    with pytest.raises(CheckpointError, match="not found"):
        load_renderer(tmp_path / "none.safetensors")
