"""The training loop: one command for every variant, on one CPU process or many processes/GPUs (DDP).

Run with ``sdt train CONFIG [--set key=value ...]``; under ``torchrun`` the same command trains with
``torch.distributed`` (gloo on CPUs, NCCL on GPUs). Process 0 logs, validates and writes checkpoints.

Determinism: the data order comes from (seed, epoch), VAE noise from (seed, step), the templates start at zero,
so a resumed run continues bit-identically and 1 and N processes see the same global batches.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader

from ..errors import CheckpointError, ConfigError, DataError
from ..evaluation.metrics import l2_distance, lip_sync_error
from ..formats.atomic import atomic_write
from ..formats.checkpoint import load_model, save_model
from ..models.motion_discriminator import MotionDiscriminator, lsgan_discriminator_loss
from ..models.registry import generator_kwargs
from ..models.sdt import SDTModel
from .baseline_modules import baseline_training_module, build_baseline, pose_dropout_mask
from .config import BASELINES, TrainConfig, config_from_dict
from .modules import CLIP_FRAMES, build_model, training_module
from .sampler import GlobalBatchSampler, epoch_seed

if TYPE_CHECKING:
    from ..dataset.torch_data import ClipDataset

log = logging.getLogger(__name__)
STATE_VERSION = 1


@dataclass(frozen=True)
class Runtime:
    rank: int
    world_size: int
    device: torch.device

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def setup_runtime() -> Runtime:
    """Join the process group when launched by torchrun (WORLD_SIZE > 1); pick the GPU of this process if any."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if torch.cuda.is_available() else "gloo"
        dist.init_process_group(backend)
    rank = dist.get_rank() if dist.is_initialized() else 0
    if torch.cuda.is_available():
        local = int(os.environ.get("LOCAL_RANK", "0"))
        torch.cuda.set_device(local)
        device = torch.device("cuda", local)
    else:
        device = torch.device("cpu")
    return Runtime(rank, world, device)


def _datasets(cfg: TrainConfig) -> tuple[ClipDataset, ClipDataset]:
    from ..dataset.torch_data import ClipDataset

    hierarchical = cfg.variant != "s2g"  # Speech2Gesture learns global poses, as the reference trains it
    train = ClipDataset(cfg.data.root, cfg.data.speaker, "train", hierarchical=hierarchical)
    dev = ClipDataset(cfg.data.root, cfg.data.speaker, "dev", stats=train.stats, hierarchical=hierarchical)
    if len(train) < cfg.batch_size:
        raise DataError(f"{cfg.data.root}/{cfg.data.speaker}: {len(train)} usable training clips, fewer than one "
                        f"batch of {cfg.batch_size}")
    return train, dev


def _vae_table(cfg: TrainConfig, num_templates: int) -> torch.Tensor | None:
    if cfg.variant != "sdt-vae":
        return None
    vae = load_model(cfg.vae_checkpoint)
    if vae.templates is None or vae.config.template_kind != "vae":
        raise CheckpointError(f"{cfg.vae_checkpoint} holds no pose-VAE code table")
    if vae.num_templates != num_templates:
        raise CheckpointError(f"{cfg.vae_checkpoint} has {vae.num_templates} codes but the training split has "
                              f"{num_templates} usable clips: the VAE must be trained on the same split")
    return vae.template_table()


def init_weights(model: SDTModel, path: str | Path, keep: tuple[str, ...] = ()) -> list[str]:
    """Start ``model`` from the weights of the model file ``path`` (fine-tuning): every tensor of the same name is
    copied, except those named in ``keep`` (an sdt-vae run keeps its VAE code table); the speaker statistics stay
    those of the new data. Returns the names copied; a tensor of the same name but another shape (another width,
    another table size) is an error."""
    source = {k: v for k, v in load_model(path).state_dict().items() if k not in keep}
    target = model.state_dict()
    misfits = sorted(k for k, v in source.items() if k in target and target[k].shape != v.shape)
    if misfits:
        raise CheckpointError(f"{path}: its weights do not fit this model (another width or table size?): "
                              f"{misfits[:4]}")
    copied = [k for k in source if k in target]
    with torch.no_grad():
        for key in copied:
            target[key].copy_(source[key])
    skipped = sorted(set(target) - set(copied))
    if skipped:
        log.warning("init_from %s: %d tensors kept their own values (fresh, or kept on purpose): %s", path,
                    len(skipped), skipped[:8])
    return copied


@torch.no_grad()
def audio_features(model: SDTModel, train_set: ClipDataset, cfg: TrainConfig, device: torch.device) -> torch.Tensor:
    """The (frozen) audio encoder's output for every training clip, ``(N, C, 64)``; read from and written to
    ``cfg.feature_cache`` when set (its fingerprint is the encoder's weights and the clips' files with their sizes
    and times, so a cache of another encoder or other data is recomputed, never reused)."""
    import hashlib

    encoder = model.require_generator().audio_encoder
    digest = hashlib.sha256()
    for name, tensor in sorted(encoder.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.detach().cpu().numpy().tobytes())
    for record in train_set.records:
        stat = record.path.stat()
        digest.update(f"{record.pose_fn}:{stat.st_size}:{stat.st_mtime_ns}".encode())
    fingerprint = digest.hexdigest()
    cache = Path(cfg.feature_cache) if cfg.feature_cache else None
    if cache is not None and cache.is_file():
        stored = torch.load(cache, map_location="cpu", weights_only=True)
        if stored.get("fingerprint") == fingerprint:
            return stored["features"].to(device)
        log.warning("%s holds features of another encoder or other clips: recomputing them", cache)
    encoder.eval()
    loader = DataLoader(train_set, batch_size=cfg.batch_size, shuffle=False)
    parts = [encoder(model.mel(batch["audio"].to(device)), CLIP_FRAMES) for batch in loader]
    features = torch.cat(parts)  # (N, C, 64), in clip-index order
    if cache is not None:
        atomic_write(cache, lambda f: torch.save({"fingerprint": fingerprint, "features": features.cpu()}, f))
    return features


def _optimiser(model: SDTModel,
               cfg: TrainConfig) -> tuple[torch.optim.Adam, torch.optim.lr_scheduler.MultiStepLR]:
    table = [model.templates.table] if model.templates is not None and model.templates.table.requires_grad else []
    others = [p for p in model.parameters() if p.requires_grad and all(p is not t for t in table)]
    groups = [{"params": others, "lr": cfg.optim.lr}]
    if table:
        groups.append({"params": table, "lr": cfg.optim.lr * cfg.optim.template_lr_scale})
    opt = torch.optim.Adam(groups, lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)
    sched = torch.optim.lr_scheduler.MultiStepLR(opt, milestones=list(cfg.optim.milestones), gamma=cfg.optim.gamma)
    return opt, sched


@dataclass
class Adversary:
    """The motion discriminator of a template variant's GAN run (``loss.motion_gan`` > 0) with its own optimiser
    and schedule; it steps after the generator, as the reference's does, and its state goes into the checkpoints
    (it is never part of the model file)."""

    disc: MotionDiscriminator
    opt: torch.optim.Optimizer
    sched: torch.optim.lr_scheduler.LRScheduler

    @classmethod
    def build(cls, cfg: TrainConfig, num_points: int, device: torch.device) -> Adversary | None:
        if not cfg.loss.motion_gan or cfg.variant in ("vae", *BASELINES):
            return None
        disc = MotionDiscriminator(num_points, cfg.discriminator).to(device).train()
        opt = torch.optim.Adam(disc.parameters(), lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)
        sched = torch.optim.lr_scheduler.MultiStepLR(opt, milestones=list(cfg.optim.milestones),
                                                     gamma=cfg.optim.gamma)
        return cls(disc, opt, sched)

    def step(self, real: torch.Tensor, fake: torch.Tensor, weight: float) -> float:
        """One discriminator update on a real and a (detached) generated batch; returns its loss."""
        self.opt.zero_grad(set_to_none=True)
        loss: torch.Tensor = weight * lsgan_discriminator_loss(self.disc(real), self.disc(fake.detach()))
        torch.autograd.backward(loss)
        if dist.is_initialized() and dist.get_world_size() > 1:
            for p in self.disc.parameters():
                if p.grad is not None:
                    dist.all_reduce(p.grad)
                    p.grad /= dist.get_world_size()
        self.opt.step()
        return float(loss.item())

    def state_dict(self) -> dict:
        return {"discriminator": self.disc.state_dict(), "disc_optimizer": self.opt.state_dict(),
                "disc_scheduler": self.sched.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        if "discriminator" not in state:
            raise CheckpointError("the checkpoint has no discriminator state, but the run trains with "
                                  "loss.motion_gan > 0")
        self.disc.load_state_dict(state["discriminator"])
        self.opt.load_state_dict(state["disc_optimizer"])
        self.sched.load_state_dict(state["disc_scheduler"])


def _state_path(run: Path, epoch: int, batch: int) -> Path:
    return run / "checkpoints" / f"epoch{epoch:03d}-batch{batch:05d}"


def save_state(run: Path, model: SDTModel, opt: torch.optim.Optimizer, sched: torch.optim.lr_scheduler.LRScheduler,
               cfg: TrainConfig, epoch: int, batch: int, step: int, adversary: Adversary | None = None) -> Path:
    """Model file (our format) + optimiser/schedule (and discriminator) state; ``last.json`` names the newest."""
    base = _state_path(run, epoch, batch)
    save_model(model, base.with_suffix(".safetensors"))
    state = {"version": STATE_VERSION, "epoch": epoch, "batch": batch, "step": step,
             "optimizer": opt.state_dict(), "scheduler": sched.state_dict(), "config": json.dumps(cfg.to_dict())}
    if adversary is not None:
        state.update(adversary.state_dict())
    atomic_write(base.with_suffix(".state.pt"), lambda f: torch.save(state, f))
    atomic_write(run / "checkpoints" / "last.json",
                 lambda f: f.write(json.dumps({"checkpoint": base.name, "epoch": epoch, "batch": batch,
                                               "step": step}).encode()))
    return base


def load_state(run: Path) -> tuple[SDTModel, dict[str, Any]]:
    """The newest checkpoint of a run: (model, state dict), read without executing code from the files."""
    try:
        last = json.loads((run / "checkpoints" / "last.json").read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"{run} has no checkpoint to resume from: {exc}") from exc
    base = run / "checkpoints" / last["checkpoint"]
    state = torch.load(base.with_suffix(".state.pt"), map_location="cpu", weights_only=True)
    if state.get("version") != STATE_VERSION:
        raise CheckpointError(f"{base}.state.pt has training-state version {state.get('version')}")
    model = load_model(base.with_suffix(".safetensors"))
    model.train()
    return model, state


@torch.no_grad()
def validate(model: SDTModel, dev: ClipDataset, cfg: TrainConfig, device: torch.device,
             seed: int) -> dict[str, float]:
    """Dev split: L1 (normalised), L2 and E_lip (final pixels); templates drawn at random from the table."""
    if model.generator is None or len(dev) == 0:
        return {}
    model.eval()
    loader = DataLoader(dev, batch_size=cfg.batch_size, shuffle=False)
    g = torch.Generator().manual_seed(seed)
    preds, gts, l1s = [], [], []
    for batch in loader:
        audio, poses = batch["audio"].to(device), batch["poses"].to(device)
        template = None
        if model.templates is not None:
            rows = torch.randint(model.num_templates, (audio.shape[0],), generator=g)
            template = model.templates.table[rows.to(device)]
        pred = model.generator(model.mel(audio), template, num_frames=CLIP_FRAMES,
                               **generator_kwargs(model, generator=g))  # MoGlow: noise from the same seed
        l1s.append(float((pred - poses).abs().mean()) * audio.shape[0])
        preds.append(model.to_pixels(pred))
        gts.append(model.to_pixels(poses))
    model.train()
    pred_px, gt_px = np.concatenate(preds), np.concatenate(gts)
    return {"val_l1": sum(l1s) / len(dev), "val_L2": l2_distance(pred_px, gt_px),
            "val_E_lip": lip_sync_error(pred_px, gt_px)}


@torch.no_grad()
def refresh_code_table(model: SDTModel, train_set: ClipDataset, batch_size: int, device: torch.device) -> None:
    """Re-encode every training clip with the final encoder (eval mode) into the VAE's code table.

    The reference keeps, for each clip, the train-mode μ of the last step that saw it, so rows come from different
    points of training and clips left out by ``drop_last`` may never be written. Re-encoding at the end fills
    every row from one encoder; these are the templates of template-VAE.
    """
    model.eval()
    loader = DataLoader(train_set, batch_size=batch_size, shuffle=False)
    table = model.require_templates().table
    for batch in loader:
        mu, _ = model.vae_encode(batch["poses"].to(device))
        table[batch["clip_index"].to(device)] = mu
    model.train()


def _log_line(run: Path, record: dict[str, Any]) -> None:
    with (run / "metrics.jsonl").open("a") as f:
        f.write(json.dumps(record) + "\n")


# Keys a resumed run may change: how long it goes on and how often it reports, never what it learns.
RESUMABLE_KEYS = ("epochs", "max_steps", "log_every", "validate_every", "checkpoint_every")


def train(cfg: TrainConfig | None, *, resume: Path | None = None, overrides: dict[str, Any] | None = None,
          progress: bool = True) -> Path:
    """Train ``cfg`` (or continue the run in ``resume``, with ``overrides`` of :data:`RESUMABLE_KEYS`);
    returns the path of the final model file."""
    rt = setup_runtime()
    model: SDTModel | None = None
    state: dict[str, Any] | None = None
    if resume:
        run = Path(resume)
        model, state = load_state(run)
        saved = json.loads(state["config"])
        bad = sorted(set(overrides or {}) - set(RESUMABLE_KEYS))
        if bad:
            raise ConfigError(f"a resumed run can only change {', '.join(RESUMABLE_KEYS)}; not {bad}")
        cfg = config_from_dict({**saved, **(overrides or {})})
    elif cfg is None:
        raise ConfigError("train() needs a config or a run to resume")
    else:
        run = Path(cfg.out_dir)
    train_set, dev_set = _datasets(cfg)
    torch.manual_seed(cfg.seed)
    if model is None:  # a fresh run
        model = build_baseline(cfg, train_set.stats) if cfg.variant in BASELINES else \
            build_model(cfg, len(train_set), train_set.stats, _vae_table(cfg, len(train_set)))
        if cfg.init_from:  # an sdt-vae run's templates are the VAE's codes, whatever the start model's table
            init_weights(model, cfg.init_from, keep=("templates.table",) if cfg.variant == "sdt-vae" else ())
        if rt.is_main:
            run.mkdir(parents=True, exist_ok=True)
            atomic_write(run / "config.json", lambda f: f.write(json.dumps(cfg.to_dict(), indent=2).encode()))
    elif model.num_templates and model.num_templates != len(train_set):
        raise CheckpointError(f"{run}: the checkpoint has {model.num_templates} templates but the training split "
                              f"now has {len(train_set)} usable clips; the data changed since the run started")
    model.to(rt.device).train()
    gen_cfg = model.config.generator
    adversary = Adversary.build(cfg, gen_cfg.num_points if gen_cfg is not None and model.generator else 121,
                                rt.device)
    features = None
    if cfg.freeze_audio:
        model.require_generator().audio_encoder.requires_grad_(False)
        features = audio_features(model, train_set, cfg, rt.device)
    module = baseline_training_module(model, cfg) if cfg.variant in BASELINES else \
        training_module(model, cfg, adversary.disc if adversary else None, features)
    opt, sched = _optimiser(model, cfg)
    epoch, skip, step = 0, 0, 0
    if state is not None:
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        if adversary is not None:
            adversary.load_state_dict(state)
        epoch, skip, step = state["epoch"], state["batch"], state["step"]
    wrapped: nn.Module = module
    if rt.world_size > 1:
        wrapped = nn.parallel.DistributedDataParallel(
            module, device_ids=[rt.device.index] if rt.device.type == "cuda" else None)
    sampler = GlobalBatchSampler(len(train_set), cfg.batch_size, seed=cfg.seed, rank=rt.rank,
                                 world_size=rt.world_size)
    loader = DataLoader(train_set, batch_sampler=sampler, num_workers=cfg.data.num_workers)
    steps_per_epoch = len(train_set) // cfg.batch_size
    total_steps = min(cfg.max_steps or math.inf, steps_per_epoch * cfg.epochs)
    bar = None
    if rt.is_main and progress:
        from tqdm import tqdm

        bar = tqdm(total=int(total_steps), initial=step, unit="step", desc=f"train {cfg.run_name}")
    share = cfg.batch_size // rt.world_size
    # The weights optim.grad_clip clips (clip_grad_norm_ skips those without a gradient in a step).
    clipped = [p for group in opt.param_groups for p in group["params"]]
    while epoch < cfg.epochs and step < total_steps:
        sampler.set_epoch(epoch, skip)
        batch_no = skip
        for batch in loader:
            t0 = time.perf_counter()
            extra = {}
            if cfg.variant == "vae":  # noise for the whole global batch, sliced: the same on 1 or N processes
                g = torch.Generator().manual_seed(epoch_seed(cfg.seed, 10_000_000 + step))
                eps = torch.randn(cfg.batch_size, cfg.template_dim, generator=g)
                extra["eps"] = eps[rt.rank * share : (rt.rank + 1) * share].to(rt.device)
            elif cfg.variant == "moglow":  # the same for MoGlow's data dropout
                g = torch.Generator().manual_seed(epoch_seed(cfg.seed, 20_000_000 + step))
                keep = pose_dropout_mask(cfg, g)
                if keep is not None:
                    extra["keep"] = keep[rt.rank * share : (rt.rank + 1) * share].to(rt.device)
            losses = wrapped(batch["audio"].to(rt.device), batch["poses"].to(rt.device),
                             batch["clip_index"].to(rt.device), **extra)
            opt.zero_grad(set_to_none=True)
            losses.total.backward()
            if cfg.optim.grad_clip:  # after DDP's all-reduce: every process clips the same gradient
                extra_norm = {"grad_norm": float(torch.nn.utils.clip_grad_norm_(clipped, cfg.optim.grad_clip))}
            else:
                extra_norm = {}
            opt.step()
            if adversary is not None:  # the discriminator steps after the generator, as the reference's does
                d_loss = adversary.step(batch["poses"].to(rt.device), losses.pred, cfg.loss.motion_gan)
            step += 1
            batch_no += 1
            if rt.is_main:
                rate = cfg.batch_size / (time.perf_counter() - t0)
                if bar is not None:
                    bar.set_postfix(loss=f"{losses.total.item():.4f}", clips_s=f"{rate:.1f}", epoch=epoch)
                    bar.update(1)
                if step % cfg.log_every == 0 or step == 1:
                    extra_log = {"disc": d_loss} if adversary is not None else {}
                    _log_line(run, {"step": step, "epoch": epoch, **losses.items(), **extra_log, **extra_norm,
                                    "clips_per_s": rate, "lr": opt.param_groups[0]["lr"]})
            if step >= total_steps:
                break
        finished_epoch = batch_no >= steps_per_epoch
        if finished_epoch:
            sched.step()
            if adversary is not None:
                adversary.sched.step()
            epoch, skip = epoch + 1, 0
        else:
            skip = batch_no
        if rt.is_main:
            if finished_epoch and (epoch % cfg.validate_every == 0 or epoch == cfg.epochs):
                record = validate(model, dev_set, cfg, rt.device, cfg.seed)
                if record:
                    _log_line(run, {"step": step, "epoch": epoch, **record})
                    log.info("epoch %d: %s", epoch, record)
            if not finished_epoch or epoch % cfg.checkpoint_every == 0 or epoch == cfg.epochs or \
                    step >= total_steps:
                save_state(run, model, opt, sched, cfg, epoch, skip, step, adversary)
        if dist.is_initialized():
            dist.barrier()
    if bar is not None:
        bar.close()
    if cfg.variant == "vae":
        refresh_code_table(model, train_set, cfg.batch_size, rt.device)
    final = run / f"{cfg.run_name}.safetensors"
    if rt.is_main:
        save_model(model, final)
    if dist.is_initialized():
        dist.barrier()
    return final
