"""The generator in numpy: 2-D audio encoder, template concatenation, 1-D UNet, head (``sdt_core.models``).

Layer tables: ``shared/notes/sdt_reference.md`` §3.2-3.3. The weights come from a model file
(:class:`~.model_file.ModelFile`) under the torch model's own names, and every shape is checked against the
stored config, as the torch loader's strict ``load_state_dict`` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CheckpointError, TemplateError
from ..models.config import GeneratorConfig
from .model_file import ModelFile
from .ops import ConvWeight, batch_norm, channel_norm1d, conv, instance_norm2d, leaky_relu, resize_linear
from .products import Products, default_products

MIN_FRAMES = 32  # five halvings must leave at least one time step


@dataclass(frozen=True)
class ConvBlock:
    """Conv (no bias) -> norm -> LeakyReLU, as ``sdt_core.models.layers.ConvNormAct`` in eval mode."""

    weight: ConvWeight
    two_d: bool
    slope: float | None
    bn: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None  # weight, bias, mean, var

    def __call__(self, x: np.ndarray, products: Products) -> np.ndarray:
        y = conv(x, self.weight, products)
        if self.bn is not None:
            batch_norm(y, *self.bn)
        elif self.two_d:
            instance_norm2d(y)
        else:
            channel_norm1d(y)
        return leaky_relu(y, self.slope)


class _Weights:
    """Reads the generator's tensors from a model file and checks each shape."""

    def __init__(self, model: ModelFile, cfg: GeneratorConfig) -> None:
        self.model, self.cfg = model, cfg

    def tensor(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        full = f"generator.{name}"
        entry = self.model.tensors.get(full)
        if entry is None:
            raise CheckpointError(f"{self.model.path}: weights do not fit its config; missing {full}")
        if entry.shape != shape:
            raise CheckpointError(f"{self.model.path}: {full} is {entry.shape}, config expects {shape}")
        return self.model.read(full)

    def block(self, name: str, shape: tuple[int, ...], stride: int, padding: int) -> ConvBlock:
        bn = None
        if self.cfg.norm == "bn":
            out = (shape[0],)
            bn = tuple(self.tensor(f"{name}.norm.{part}", out)
                       for part in ("weight", "bias", "running_mean", "running_var"))
        weight = ConvWeight.from_torch(self.tensor(f"{name}.conv.weight", shape), stride, padding)
        return ConvBlock(weight, len(shape) == 4, self.cfg.leaky_slope, bn)


def _audio_encoder(w: _Weights, c: int) -> list[ConvBlock]:
    """Eight 2-D blocks: 80 mel rows down to 5; the last collapses 10 rows with a (6, 3) kernel."""
    q, h = c // 4, c // 2
    spec = [(1, q, False), (q, q, True), (q, h, False), (h, h, True), (h, c, False), (c, c, True), (c, c, False)]
    blocks = [w.block(f"audio_encoder.layers.{i}", (o, i_ch, 4, 4) if down else (o, i_ch, 3, 3), 2 if down else 1, 1)
              for i, (i_ch, o, down) in enumerate(spec)]
    blocks.append(w.block("audio_encoder.layers.7", (c, c, 6, 3), 1, 0))
    return blocks


class NumpyGenerator:
    """Mel spectrogram + template -> the head's raw output ``(T, 2·K)`` in normalised hierarchical space.

    ``products`` runs the convolutions' matrix products (default: the faster way on this numpy).
    """

    def __init__(self, model: ModelFile, cfg: GeneratorConfig, products: Products | None = None) -> None:
        self.cfg = cfg
        self.products = products or default_products()
        w = _Weights(model, cfg)
        c, k = cfg.channels, cfg.num_points
        self.audio_encoder = _audio_encoder(w, c)
        in_ch = c + cfg.template_dim
        self.down = [w.block("unet.down.0", (c, in_ch, 3), 1, 1), w.block("unet.down.1", (c, c, 3), 1, 1)]
        self.down += [w.block(f"unet.down.{i}", (c, c, 4), 2, 1) for i in range(2, 7)]
        self.up = [w.block(f"unet.up.{i}", (c, c, 3), 1, 1) for i in range(5)]
        self.head = [w.block(f"head.layers.{i}", (c, c, 3), 1, 1) for i in range(4)]
        self.out = ConvWeight.from_torch(w.tensor("head.out.weight", (2 * k, c, 1)), 1, 0,
                                             w.tensor("head.out.bias", (2 * k,)))

    def encode_audio(self, mel: np.ndarray, num_frames: int) -> np.ndarray:
        """Mel ``(80, T_mel)`` -> audio features ``(T, C)``: the 2-D blocks, then the bilinear resize to (1, T)."""
        x = np.asarray(mel, np.float32)[:, :, None]  # (80, T_mel, 1): mel rows, time, channels
        for block in self.audio_encoder:
            x = block(x, self.products)  # ends as (5, T', C)
        x = resize_linear(x, 1, axis=0)  # (1, T', C): the middle row (align_corners False)
        return resize_linear(x[0], num_frames, axis=0)  # (T, C)

    def template_track(self, template: np.ndarray | None, num_frames: int) -> np.ndarray:
        """Template ``(D,)`` repeated over time, or a frame-wise ``(D, T')`` resampled to T -> ``(T, D)``."""
        dim = self.cfg.template_dim
        if template is None:
            raise TemplateError(f"this generator needs a ({dim},) template")
        template = np.asarray(template, np.float32)
        if template.shape == (dim,):
            return np.repeat(template[None], num_frames, axis=0)
        if template.ndim == 2 and template.shape[0] == dim:  # frame-wise templates (Table 1 ablation)
            return resize_linear(template.T, num_frames, axis=0)
        raise TemplateError(f"template must be ({dim},) or ({dim}, frames), got {template.shape}")

    def forward_raw(self, mel: np.ndarray, num_frames: int, template: np.ndarray | None = None) -> np.ndarray:
        """Mel ``(80, T_mel)`` and a template -> raw ``(T, 2·K)``: channels 0..K-1 are x, K..2K-1 are y."""
        if num_frames < MIN_FRAMES:
            raise ValueError(f"the generator needs at least {MIN_FRAMES} frames per window, got {num_frames}")
        x = self.encode_audio(mel, num_frames)  # (T, C)
        if self.cfg.template_dim:
            x = np.concatenate([x, self.template_track(template, num_frames)], axis=1)  # (T, C + D)
        skips = []
        for block in self.down:  # lengths T, T, T/2, T/4, T/8, T/16, T/32
            x = block(x, self.products)
            skips.append(x)
        x = skips.pop()
        for block in self.up:  # d5 .. d1: upsample to the skip's length, add it, convolve
            skip = skips.pop()
            x = block(resize_linear(x, skip.shape[0], axis=0) + skip, self.products)
        for block in self.head:
            x = block(x, self.products)
        return conv(x, self.out, self.products)  # (T, 2K)
