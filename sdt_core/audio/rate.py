"""The model's input sample rate, defined once (standard library only, so that any module may import it).

Every decoded signal comes out at this rate (``decode``), the model config's default is this rate
(``models.config.AudioConfig``), and the dataset formats (``dataset.layout``, ``video.extract``,
``synthetic.prosody``) store speech at it. Where a model is at hand, its own ``config.audio.sample_rate`` and
``config.audio.fps`` are what count.
"""

from __future__ import annotations

from typing import Final

SAMPLE_RATE: Final = 16000
"""Hz: 16 kHz mono, what the reference's models were trained on."""
