"""The shared motion discriminator: patch scores, what it looks at, its LSGAN losses and its config errors."""

import pytest
import torch

from sdt_core.errors import ConfigError
from sdt_core.models.motion_discriminator import (
    MotionDiscriminator,
    MotionDiscriminatorConfig,
    lsgan_discriminator_loss,
    lsgan_generator_loss,
)


def test_patch_scores_have_the_reference_shape():
    """A 64-frame clip gives 63 frame differences and 15 patch scores per clip; poses themselves give 16."""
    torch.manual_seed(0)
    poses = torch.randn(3, 64, 2, 121)
    assert MotionDiscriminator(121)(poses).shape == (3, 15)  # the reference's sizes, (256, 512, 1024)
    small = MotionDiscriminatorConfig(channels=(8, 8, 8), motion=False)
    assert MotionDiscriminator(121, small)(poses).shape == (3, 16)


def test_it_sees_motion_not_position():
    """With motion=True, shifting every frame by the same offset leaves the scores unchanged."""
    torch.manual_seed(0)
    disc = MotionDiscriminator(121, MotionDiscriminatorConfig(channels=(8, 8, 8))).eval()
    poses = torch.randn(2, 64, 2, 121)
    torch.testing.assert_close(disc(poses), disc(poses + torch.randn(1, 1, 2, 121)))


def test_lsgan_losses_and_a_discriminator_step():
    """LSGAN: zero for perfect scores; a few Adam steps teach a small discriminator still from jittery motion."""
    assert lsgan_generator_loss(torch.ones(2, 15)) == 0
    assert lsgan_discriminator_loss(torch.ones(2, 15), torch.zeros(2, 15)) == 0
    torch.manual_seed(0)
    disc = MotionDiscriminator(121, MotionDiscriminatorConfig(channels=(8, 8, 8)))
    opt = torch.optim.Adam(disc.parameters(), lr=1e-2)
    still = torch.linspace(0, 1, 64)[None, :, None, None].expand(4, 64, 2, 121)
    jitter = still + 0.5 * torch.randn(4, 64, 2, 121)
    losses = []
    for _ in range(15):
        loss = lsgan_discriminator_loss(disc(still), disc(jitter))
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0]


@pytest.mark.parametrize(("values", "message"), [({"channels": (8, 8)}, "three positive widths"),
                                                 ({"channels": (8, 0, 8)}, "three positive widths"),
                                                 ({"norm": "group"}, "norm must be")])
def test_bad_config_is_refused(values, message):
    with pytest.raises(ConfigError, match=message):
        MotionDiscriminatorConfig(**values)
