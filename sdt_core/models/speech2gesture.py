"""Speech2Gesture (Ginosar et al., CVPR 2019) as the SDT paper compares it: a fully convolutional mel regressor
trained with L1 plus an adversarial motion discriminator (LSGAN, weight 0.1).

The regressor is SDT's generator without a template, with batch norm instead of instance norm, predicting
global (not hierarchical) neck-relative poses, and its output widened to the 121 points: exactly the reference's
``voice2pose_s2g`` configuration (``shared/notes/sdt_reference.md`` §1.2, §3.9). The discriminator rides in the
model file so that training resumes exactly; generation never uses it.
"""

from __future__ import annotations

from ..errors import ConfigError
from .baseline_configs import Speech2GestureConfig
from .config import ModelConfig
from .motion_discriminator import MotionDiscriminator
from .sdt import SDTModel


class Speech2Gesture(SDTModel):
    """SDT's model interface (mel front-end, ``generator``, speaker mapping, no templates) plus the discriminator.

    ``generator(mel, None)`` maps a mel ``(B, 80, T_mel)`` to normalised *global* keypoints ``(B, T, 2, 121)``;
    ``discriminator(poses)`` scores their motion patch by patch, ``(B, P)``.
    """

    def __init__(self, config: ModelConfig) -> None:
        if config.generator is None or config.generator.template_dim:
            raise ConfigError("Speech2Gesture needs a generator config without template input (template_dim 0)")
        super().__init__(config)
        family = config.family_config or Speech2GestureConfig()
        self.discriminator = MotionDiscriminator(config.generator.num_points, family.discriminator)


__all__ = ["Speech2Gesture", "Speech2GestureConfig"]
