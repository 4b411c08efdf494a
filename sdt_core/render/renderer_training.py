"""Training a per-person warp renderer on one prepared video, and measuring it on the video's held-out end.

The first ``train_fraction`` of the frames (in time order) train; the rest are the test frames. A training pair is
a random source frame and another random target frame of the training part; the generator learns to turn the
source into the target from the target's pose. Losses, after Pose2Img: ``10 * L1 + ssim_weight * (1 - SSIM)`` and
the hinge adversarial term ``0.5 * mean(relu(1 - D(fake)))`` for the generator; ``(relu(1 - D(real)) +
relu(1 + D(fake))) / 2`` for the discriminator. The reference's VGG-19 perceptual and style losses are left out:
they need ImageNet weights that no installed package carries and nothing may download (``docs/preview.md`` §5).

The test measures three things against the true frames, all from the first frame as the source: the copy of the
source (the baseline a renderer has to beat), the coarse warp alone, and warp + refinement (the generator).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from ..errors import ConfigError
from .coarse_warp import coarse_warp, inpaint_background
from .networks import Discriminator, NetworkConfig, WarpGenerator
from .person_frames import PersonFrames
from .pose_inputs import COARSE_SPREAD, PoseInputs, PoseMaps, pair_inputs, pose_maps, to_tensor
from .quality import l1, psnr, ssim, unit_range

log = logging.getLogger(__name__)

METHODS = ("copy source", "coarse warp", "warp + refinement")


@dataclass(frozen=True)
class RendererTrainConfig:
    """How to train. The reference trains 20 epochs at lr 1e-5 (D 5e-6) on two GPUs; a per-person run on two CPU
    cores has a few thousand steps, so the rates are higher (the same 2 : 1 ratio, Adam betas (0.5, 0.999))."""

    size: tuple[int, int] = (256, 192)
    steps: int = 1500
    batch: int = 2
    lr_g: float = 2e-4
    lr_d: float = 1e-4
    l1_weight: float = 10.0
    ssim_weight: float = 3.0
    adv_weight: float = 0.5
    train_fraction: float = 0.8
    seed: int = 0
    coarse_spread: tuple[float, ...] = COARSE_SPREAD
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self) -> None:
        h, w = self.size
        step = 2**self.network.levels
        if h % step or w % step or min(h, w) < 128:
            raise ConfigError(f"renderer size {h}x{w}: both sides must be multiples of {step} and at least 128")
        if not 0 < self.train_fraction < 1:
            raise ConfigError(f"train_fraction must be within (0, 1), got {self.train_fraction}")
        if self.steps < 0 or self.batch < 1:
            raise ConfigError(f"steps must be >= 0 and batch >= 1, got {self.steps} and {self.batch}")

    def to_dict(self) -> dict[str, object]:
        d = asdict(self)
        d["size"] = list(self.size)
        return d


@dataclass
class FrameTensors:
    """The person's frames as the renderer's inputs, computed once."""

    images: torch.Tensor  # (N, 3, H, W) in [-1, 1]
    maps: PoseMaps  # every frame's heatmaps, log prior and hard masks
    size: tuple[int, int]

    @classmethod
    def of(cls, person: PersonFrames, coarse_spread: float | Sequence[float]) -> FrameTensors:
        images = torch.cat([to_tensor(im) for im in person.images])
        size = (int(person.images.shape[1]), int(person.images.shape[2]))
        maps = pose_maps(torch.from_numpy(person.points), torch.from_numpy(person.valid), size, person.scale,
                         coarse_spread)
        return cls(images, maps, size)

    def pairs(self, source: list[int], target: list[int]) -> PoseInputs:
        t = self.maps.select(target)
        return pair_inputs(self.maps.select(source), t.points, t.valid, t.heatmaps)


def split(count: int, train_fraction: float) -> tuple[list[int], list[int]]:
    """Frame indices of the training part (the first ``train_fraction``) and the test part (the rest)."""
    cut = min(max(round(count * train_fraction), 2), count - 1)
    return list(range(cut)), list(range(cut, count))


def generate(generator: WarpGenerator, frames: FrameTensors, inputs: PoseInputs, source: list[int]) -> torch.Tensor:
    """The generator's images ``(B, 3, H, W)`` for prepared inputs."""
    return generator(frames.images[source], inputs.source_maps, inputs.target_maps, inputs.log_prior,
                     inputs.transforms).image


def coarse(frames: FrameTensors, inputs: PoseInputs, source: list[int],
           backgrounds: dict[int, torch.Tensor]) -> torch.Tensor:
    """The coarse warp's images; ``backgrounds`` caches each source's inpainted background."""
    for b, s in enumerate(source):
        if s not in backgrounds:
            image = ((frames.images[s].permute(1, 2, 0).flip(-1) + 1) * 127.5).round().byte().numpy()
            backgrounds[s] = to_tensor(inpaint_background(image, inputs.hard[b, 1:].sum(0).numpy() > 0))[0]
    bg = torch.stack([backgrounds[s] for s in source])
    return coarse_warp(frames.images[source], inputs.hard, inputs.transforms, inputs.usable, bg)


def _generator_loss(fake: torch.Tensor, real: torch.Tensor, critic: Discriminator,
                    config: RendererTrainConfig) -> tuple[torch.Tensor, dict[str, float]]:
    rec = (fake - real).abs().mean()
    structure = (1.0 - ssim(unit_range(fake), unit_range(real))).mean()
    adversarial = torch.relu(1.0 - critic(fake)).mean()
    total = config.l1_weight * rec + config.ssim_weight * structure + config.adv_weight * adversarial
    return total, {"l1": rec.item(), "ssim_loss": structure.item(), "adv": adversarial.item()}


def _critic_loss(critic: Discriminator, fake: torch.Tensor, real: torch.Tensor) -> torch.Tensor:
    return 0.5 * (torch.relu(1.0 - critic(real)).mean() + torch.relu(1.0 + critic(fake.detach())).mean())


def train_renderer(person: PersonFrames, config: RendererTrainConfig | None = None,
                   progress: Callable[[int, int, dict[str, float]], None] | None = None,
                   ) -> tuple[WarpGenerator, dict[str, object]]:
    """Train a generator on ``person``'s training frames; returns it (eval mode) and what the run did."""
    config = config or RendererTrainConfig()
    if tuple(person.images.shape[1:3]) != tuple(config.size):
        raise ConfigError(f"the frames are {person.images.shape[1:3]}, the config's size is {config.size}")
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    frames = FrameTensors.of(person, config.coarse_spread)
    train, test = split(len(person), config.train_fraction)
    generator, critic = WarpGenerator(config.network), Discriminator(config.network)
    opt_g = torch.optim.Adam(generator.parameters(), lr=config.lr_g, betas=(0.5, 0.999))
    opt_d = torch.optim.Adam(critic.parameters(), lr=config.lr_d, betas=(0.5, 0.999))
    start = time.perf_counter()
    generator.train()
    critic.train()
    losses: dict[str, float] = {}
    for step in range(1, config.steps + 1):
        source = rng.choice(train, config.batch).tolist()
        target = [int(rng.choice([t for t in train if t != s])) for s in source]
        with torch.no_grad():
            inputs = frames.pairs(source, target)
        real = frames.images[target]
        fake = generate(generator, frames, inputs, source)
        opt_d.zero_grad(set_to_none=True)
        torch.autograd.backward(_critic_loss(critic, fake, real))
        opt_d.step()
        opt_g.zero_grad(set_to_none=True)
        loss, losses = _generator_loss(fake, real, critic, config)
        torch.autograd.backward(loss)
        opt_g.step()
        if progress:
            progress(step, config.steps, losses)
    seconds = time.perf_counter() - start
    generator.eval()
    run = {"steps": config.steps, "seconds": round(seconds, 1), "train_frames": len(train), "test_frames": len(test),
           "final_losses": {k: round(v, 4) for k, v in losses.items()}, "config": config.to_dict()}
    return generator, run


@torch.no_grad()
def evaluate(person: PersonFrames, generator: WarpGenerator | None, train_fraction: float = 0.8,
             coarse_spread: float | Sequence[float] = COARSE_SPREAD,
             ) -> tuple[dict[str, dict[str, float]], dict[str, torch.Tensor]]:
    """L1, SSIM and PSNR (images in [0, 1]) on the test frames, the first frame as the source, per method.

    Returns the mean figures per method and the images ``(T, 3, H, W)`` per method plus ``"truth"``.
    """
    frames = FrameTensors.of(person, coarse_spread)
    _, test = split(len(person), train_fraction)
    source = [0] * len(test)
    inputs = frames.pairs(source, test)
    truth = frames.images[test]
    images = {"copy source": frames.images[source], "coarse warp": coarse(frames, inputs, source, {})}
    if generator is not None:
        images["warp + refinement"] = torch.cat([generate(generator, frames, frames.pairs([0], [t]), [0])
                                                 for t in test])
    figures = {}
    for name, pred in images.items():
        a, b = unit_range(pred), unit_range(truth)
        figures[name] = {"l1": round(l1(a, b).mean().item(), 4), "ssim": round(ssim(a, b).mean().item(), 4),
                         "psnr": round(psnr(a, b).mean().item(), 2)}
    images["truth"] = truth
    return figures, images
