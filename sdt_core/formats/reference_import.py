"""Reading checkpoints saved by the reference implementation (ShenhanQian/SpeechDrivesTemplates).

Both of its files load here without executing code (``torch.load(weights_only=True)``, tensors mapped to the
CPU): a Voice2Pose checkpoint (SDT-BP, SDT-VAE or the S2G baseline) gives the generator, its template table and
the pose encoder embedded in it; a Pose2Pose checkpoint gives the pose VAE and its ``clip_code_mu`` table.

    >>> m = load_reference("sdt_bp.pth", vae_ckpt="pose2pose.pth")   # doctest: +SKIP
    >>> poses = m.generator(mel, template)                            # (B, T, 2, 121), normalised
    >>> mu, logvar = m.vae_encode(poses)                              # each (B, 32)
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Literal

import torch

from ..audio.mel import mel_filterbank
from ..errors import CheckpointError, ConfigError
from ..keypoints import SpeakerStats
from ..models.config import GeneratorConfig, ModelConfig, TemplateKind, VAEConfig
from ..models.sdt import SDTModel
from .weights_fit import check_finite, check_fit

# (reference key pattern, our key); the suffix after the block name (conv.weight, norm.running_mean, ...) is kept.
_GENERATOR_KEYS = [
    (r"netG\.audio_encoder\.specgram_encoder_2d\.(\d)\.(\d)\.(.+)",
     lambda m: f"generator.audio_encoder.layers.{2 * int(m[1]) + int(m[2])}.{m[3]}"),
    (r"netG\.unet\.e(\d)\.(.+)", lambda m: f"generator.unet.down.{m[1]}.{m[2]}"),
    (r"netG\.unet\.d(\d)\.(.+)", lambda m: f"generator.unet.up.{5 - int(m[1])}.{m[2]}"),
    (r"netG\.decoder\.([0-3])\.(.+)", lambda m: f"generator.head.layers.{m[1]}.{m[2]}"),
    (r"netG\.decoder\.4\.(weight|bias)", lambda m: f"generator.head.out.{m[1]}"),
    (r"pose_encoder\.blocks\.(\d)\.(.+)", lambda m: f"pose_encoder.layers.{m[1]}.{m[2]}"),
    (r"clips_code", lambda _m: "templates.table"),
]
_VAE_KEYS = [
    (r"ae\.encoder\.blocks\.(\d)\.(.+)", lambda m: f"pose_encoder.layers.{m[1]}.{m[2]}"),
    (r"ae\.decoder\.d(\d)\.(.+)", lambda m: f"pose_decoder.up.{5 - int(m[1])}.{m[2]}"),
    (r"ae\.decoder\.blocks\.([0-3])\.(.+)", lambda m: f"pose_decoder.head.layers.{m[1]}.{m[2]}"),
    (r"ae\.decoder\.blocks\.4\.(weight|bias)", lambda m: f"pose_decoder.head.out.{m[1]}"),
    (r"clip_code_mu", lambda _m: "templates.table"),
]
_MEL_KEYS = ("mel_transfm.spectrogram.window", "mel_transfm.mel_scale.fb")
_IGNORED_KEYS = ("clip_code_logvar",)  # the VAE's per-clip posterior spreads: not used by generation


def read_reference_state(path: str | Path) -> dict[str, torch.Tensor]:
    """The ``model_state_dict`` of a reference checkpoint, ``module.`` prefixes removed, tensors on the CPU."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"reference checkpoint not found: {path}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # the unpickler reports many kinds of errors; all mean "not a usable checkpoint"
        raise CheckpointError(f"cannot read {path} as a reference checkpoint (torch.load, weights_only): "
                              f"{exc}") from exc
    if not isinstance(ckpt, dict) or "model_state_dict" not in ckpt:
        keys = sorted(map(str, ckpt))[:8] if isinstance(ckpt, dict) else type(ckpt).__name__
        raise CheckpointError(f"{path} is not a reference checkpoint: no 'model_state_dict' (found {keys})")
    state = ckpt["model_state_dict"]
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: its model_state_dict is of type {type(state).__name__}, not a mapping of "
                              "tensors")
    for key, value in state.items():
        if not isinstance(key, str):
            raise CheckpointError(f"{path}: its model_state_dict has a key {_short(key)} of type "
                                  f"{type(key).__name__}; tensor names are strings")
        if not isinstance(value, torch.Tensor):
            raise CheckpointError(f"{path}: {_short(key)} in its model_state_dict is of type "
                                  f"{type(value).__name__}, not a tensor")
    return {k.removeprefix("module."): v for k, v in state.items()}


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _weight(state: dict[str, torch.Tensor], key: str, ndim: int, source: Path, what: str) -> torch.Tensor:
    """``state[key]``, which must exist and be a convolution weight of ``ndim`` dimensions."""
    if key not in state:
        raise CheckpointError(f"{source} has no {what} weights ({key} missing): is it a {_KIND[what]} checkpoint?")
    value = state[key]
    if value.ndim != ndim:
        raise CheckpointError(f"{source}: {key} is {tuple(value.shape)}; a convolution weight has {ndim} "
                              "dimensions")
    return value


def _rename(state: dict[str, torch.Tensor], rules: list, source: Path) -> dict[str, torch.Tensor]:
    out: dict[str, torch.Tensor] = {}
    unknown = []
    for key, value in state.items():
        if key in _MEL_KEYS or key in _IGNORED_KEYS:
            continue
        for pattern, target in rules:
            m = re.fullmatch(pattern, key)
            if m:
                out[target(m)] = value
                break
        else:
            unknown.append(key)
    if unknown:
        more = " ..." if len(unknown) > 8 else ""
        raise CheckpointError(f"{source}: keys this loader does not know: {unknown[:8]}{more}")
    return out


def _check_mel_buffers(state: dict[str, torch.Tensor], source: Path) -> None:
    fb = state.get("mel_transfm.mel_scale.fb")
    if fb is not None and (fb.shape != (257, 80) or not torch.allclose(fb.float(), mel_filterbank(ModelConfig().audio),
                                                                       atol=1e-5)):
        raise CheckpointError(f"{source}: its mel filterbank differs from the standard SDT front-end "
                              "(n_fft 512, 80 HTK mels, 55-7500 Hz); this loader cannot reproduce it")


_KIND = {"generator": "Voice2Pose", "pose VAE": "Pose2Pose"}


def _generator_config(state: dict[str, torch.Tensor], source: Path) -> GeneratorConfig:
    e0 = _weight(state, "netG.unet.e0.conv.weight", 3, source, "generator")
    out = _weight(state, "netG.decoder.4.weight", 3, source, "generator")
    channels = e0.shape[0]
    norm: Literal["in", "bn"] = "bn" if "netG.unet.e0.norm.running_mean" in state else "in"
    try:
        return GeneratorConfig(template_dim=e0.shape[1] - channels, channels=channels,
                               num_points=out.shape[0] // 2, norm=norm)
    except ConfigError as exc:
        raise CheckpointError(f"{source}: its generator weights describe no usable generator: {exc}") from exc


def _vae_config(state: dict[str, torch.Tensor], prefix: str, source: Path) -> VAEConfig:
    first = _weight(state, f"{prefix}.0.conv.weight", 3, source, "pose VAE")
    last = _weight(state, f"{prefix}.6.conv.weight", 3, source, "pose VAE")
    try:
        return VAEConfig(code_dim=last.shape[0] // 2, channels=first.shape[0], num_points=first.shape[1] // 2)
    except ConfigError as exc:
        raise CheckpointError(f"{source}: its pose VAE weights describe no usable VAE: {exc}") from exc


def load_reference(generator_ckpt: str | Path, vae_ckpt: str | Path | None = None, *,
                   speaker: SpeakerStats | None = None, name: str | None = None) -> SDTModel:
    """Build our model from reference checkpoints.

    Args:
        generator_ckpt: a Voice2Pose checkpoint (``voice2pose_sdt_bp``, ``_sdt_vae`` or ``_s2g``).
        vae_ckpt: a Pose2Pose checkpoint. When given, its encoder replaces the one embedded in the generator
            checkpoint (as the reference's ``AE_CHECKPOINT`` does), its decoder comes along, and for SDT-VAE
            its ``clip_code_mu`` table becomes the template bank.
        speaker: statistics that map normalised output to pixels (the reference keeps them in code, not in
            the checkpoint); see :func:`sdt_core.keypoints.load_reference_speaker_stats`.

    Returns:
        An :class:`SDTModel` in eval mode.
    """
    generator_ckpt = Path(generator_ckpt)
    gen_state = read_reference_state(generator_ckpt)
    _check_mel_buffers(gen_state, generator_ckpt)
    gen_cfg = _generator_config(gen_state, generator_ckpt)
    weights = _rename(gen_state, _GENERATOR_KEYS, generator_ckpt)
    has_encoder = "pose_encoder.blocks.0.conv.weight" in gen_state
    vae_cfg = _vae_config(gen_state, "pose_encoder.blocks", generator_ckpt) if has_encoder else None
    kind: TemplateKind = "bp" if "templates.table" in weights else "none"
    vae_decoder = False

    if vae_ckpt is not None:
        vae_ckpt = Path(vae_ckpt)
        vae_state = read_reference_state(vae_ckpt)
        if "ae.encoder.blocks.0.conv.weight" not in vae_state:
            raise CheckpointError(f"{vae_ckpt} has no pose VAE weights: is it a Pose2Pose checkpoint?")
        vae_weights = _rename(vae_state, _VAE_KEYS, vae_ckpt)
        vae_cfg = _vae_config(vae_state, "ae.encoder.blocks", vae_ckpt)
        vae_decoder = True
        table = vae_weights.pop("templates.table", None)
        weights = {k: v for k, v in weights.items() if not k.startswith("pose_encoder.")}
        weights.update(vae_weights)
        if kind == "none" and gen_cfg.template_dim and table is not None:
            weights["templates.table"], kind = table, "vae"

    if gen_cfg.template_dim and kind == "none":
        raise CheckpointError(f"{generator_ckpt} is an SDT-VAE generator: its templates live in the Pose2Pose "
                              "checkpoint, pass it as vae_ckpt (the reference's AE_CHECKPOINT)")
    table = weights.get("templates.table")
    if table is not None and (table.ndim != 2 or table.shape[1] != gen_cfg.template_dim):
        raise CheckpointError(f"{generator_ckpt}: its template table is {tuple(table.shape)} but the generator takes "
                              f"{gen_cfg.template_dim}-d templates")
    config = _config(generator_ckpt, name=name or generator_ckpt.stem, template_kind=kind,
        num_templates=int(table.shape[0]) if table is not None else 0,
        generator=gen_cfg, vae=vae_cfg, vae_decoder=vae_decoder,
        speaker=speaker.to_flat() if speaker is not None else None,
        notes=f"imported from reference checkpoint {generator_ckpt.name}"
              + (f" + {vae_ckpt.name}" if vae_ckpt is not None else ""))
    # shapes and kinds are checked on a model without memory before the real one is built
    source = generator_ckpt if vae_ckpt is None else f"{generator_ckpt} + {vae_ckpt}"
    check_fit(config, {k: (tuple(v.shape), v.is_floating_point()) for k, v in weights.items()}, source)
    check_finite(weights, source)
    model = SDTModel(config)
    own = model.state_dict()
    model.load_state_dict({k: v.to(own[k].dtype) for k, v in weights.items()}, strict=True)
    return model.eval()


def _config(source: Path, **fields: Any) -> ModelConfig:
    try:
        return ModelConfig(**fields)
    except ConfigError as exc:
        raise CheckpointError(f"{source}: its weights describe no usable model: {exc}") from exc
