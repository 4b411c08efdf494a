"""``sdt evaluate``: the paper's table (L2, E_lip, FTD) plus motion measures, for several checkpoints side by side,
and Figure 4.

Every model generates each dev clip of the dataset with a template drawn at random from its own table (seeded),
as the reference's test does. L2 and E_lip are measured in final pixels (global, neck-relative, at the common
~316 px shoulder width); FTD compares pose-VAE means of generated and real clips, with a VAE trained on the same
dataset's train split. The motion measures (``shared/notes/gesture_metrics.md``; definitions in
:mod:`.motion`, :mod:`.beats` and :mod:`.metrics`):

* ``wrist_std`` / ``wrist_speed``: within-clip wrist std and wrist speed (% of the shoulder width, per frame),
  and ``std_ratio`` / ``speed_ratio``, generated over real: 1 keeps the motion, below 1 damps it;
* ``BC``: beat consistency of the motion with the clip's audio onsets (:class:`~.beats.BeatConfig`);
* ``diversity``: mean pairwise L1 (pixels per keypoint) between takes of the same audio with different templates;
* ``L1Div``: the mean absolute deviation from a clip's own mean pose (pixels per keypoint).

Two reference rows come with the models: the real motion (its own BC, L1Div, motion; its diversity is between
real clips of different audio) and the real motion against mismatched audio (every clip scored against another
clip's onsets: the BC floor). The template-space PCA (Figure 4) is written as a PNG.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from ..errors import CheckpointError, ConfigError
from ..formats.atomic import atomic_write
from ..formats.checkpoint import load_model
from ..keypoints import SpeakerStats, coords_to_points, points_to_coords
from ..models.registry import generator_kwargs
from ..models.sdt import SDTModel
from .beats import BeatConfig, beat_consistency, mean_joint_speed, mismatched, onset_times
from .metrics import frechet_template_distance, l1_div, l2_distance, lip_sync_error, pairwise_diversity
from .motion import CLIP_MARGIN, clip_motion, shoulder_width

if TYPE_CHECKING:
    from ..dataset.torch_data import ClipDataset

CLIP_FRAMES = 64
NAN = float("nan")


@dataclass(frozen=True)
class EvalSettings:
    """How ``sdt evaluate`` samples: the seed of the template draws, the batch size, the number of templates per
    clip for the diversity measure (1 skips it), the beat-consistency parameters, and a stochastic model's
    sampling temperature (None: the model's own; a deterministic model ignores it)."""

    seed: int = 0
    batch_size: int = 32
    diversity_samples: int = 5
    beats: BeatConfig = dataclasses.field(default_factory=BeatConfig)
    temperature: float | None = None

    def __post_init__(self) -> None:
        if self.temperature is not None and not (math.isfinite(self.temperature) and self.temperature > 0):
            raise ConfigError(f"the sampling temperature must be a positive number, got {self.temperature}")


@dataclass
class EvalRow:
    """One line of the table; ``nan`` where a measure does not apply (the reference rows)."""

    name: str
    variant: str
    clips: int
    l2: float
    e_lip: float
    ftd: float
    wrist_std: float = NAN  # % of the shoulder width
    wrist_speed: float = NAN  # % of the shoulder width per frame
    std_ratio: float = NAN
    speed_ratio: float = NAN
    bc: float = NAN
    diversity: float = NAN
    l1div: float = NAN

    def as_dict(self) -> dict[str, object]:
        """The row as JSON-ready values (``None`` where a measure does not apply)."""
        values = {"L2": self.l2, "E_lip": self.e_lip, "FTD": self.ftd, "wrist_std": self.wrist_std,
                  "wrist_speed": self.wrist_speed, "std_ratio": self.std_ratio, "speed_ratio": self.speed_ratio,
                  "BC": self.bc, "diversity": self.diversity, "L1Div": self.l1div}
        return {"model": self.name, "variant": self.variant, "clips": self.clips,
                **{k: (None if np.isnan(v) else float(v)) for k, v in values.items()}}


@dataclass(frozen=True)
class RealClips:
    """The real side of an evaluation set, computed once for every model: final-pixel clips ``(N, 64, 121, 2)``,
    each clip's audio onsets (s), the beat normaliser, the shoulder width (px) and the real motion figures."""

    points: np.ndarray
    onsets: list[np.ndarray]
    norm_speed: np.ndarray
    shoulder: float
    wrist_std: float
    wrist_speed: float


def real_clips(dev: ClipDataset | JoinedClips, batch_size: int = 32) -> RealClips:
    """Denormalise every clip of ``dev`` and find its audio onsets."""
    points, onsets = [], []
    for start in range(0, len(dev), batch_size):
        items = [dev[i] for i in range(start, min(start + batch_size, len(dev)))]
        poses = torch.stack([it["poses"] for it in items])
        points.append(dev.stats.denormalise(coords_to_points(poses.numpy())))
        onsets += [onset_times(it["audio"].numpy()) for it in items]
    pts = np.concatenate(points)
    sw = shoulder_width(list(pts))
    std, speed = clip_motion(pts, sw, CLIP_MARGIN)
    return RealClips(pts, onsets, mean_joint_speed(list(pts)), sw, std, speed)


def reference_rows(real: RealClips, settings: EvalSettings = EvalSettings()) -> list[EvalRow]:
    """The real motion's row and the real motion on mismatched audio (see the module docstring)."""
    pts = real.points
    other = np.stack(mismatched(list(pts)))
    n = len(pts)
    bc_real = beat_consistency(list(pts), real.onsets, real.norm_speed, settings.beats)
    bc_mismatched = beat_consistency(list(pts), mismatched(real.onsets), real.norm_speed, settings.beats)
    gt = EvalRow("ground truth", "real", n, 0.0, 0.0, 0.0, 100 * real.wrist_std, 100 * real.wrist_speed, 1.0, 1.0,
                 bc_real, pairwise_diversity(np.stack([pts, other])), l1_div(pts))
    shuffled = EvalRow("ground truth, mismatched audio", "real", n, NAN, NAN, NAN, bc=bc_mismatched)
    return [gt, shuffled]


class JoinedClips:
    """Several clip datasets with the same statistics, read as one (e.g. every split of held-out speakers)."""

    def __init__(self, parts: list[ClipDataset], stats: SpeakerStats) -> None:
        self.parts, self.stats = parts, stats

    def __len__(self) -> int:
        return sum(map(len, self.parts))

    def __getitem__(self, index: int) -> dict[str, Any]:
        for part in self.parts:
            if index < len(part):
                return part[index]
            index -= len(part)
        raise IndexError(index)


def _variant(model: SDTModel) -> str:
    if model.config.family != "sdt":  # a baseline: s2g, abd or moglow
        return model.config.family
    if model.generator is None:
        return "vae"
    if not model.template_dim:
        return "none"
    if model.config.template_frames:
        return "bp-frame"
    return "sdt-vae" if model.config.template_kind == "vae" else "bp"


def _to_dataset_space(model: SDTModel, pred: torch.Tensor, stats: SpeakerStats) -> tuple[np.ndarray, torch.Tensor]:
    """Model output -> (final pixels (B, T, 121, 2), the dataset's normalised space (B, T, 2, 121))."""
    px = model.to_pixels(pred)
    if model.speaker is not None and np.array_equal(model.speaker.mean, stats.mean) and \
            np.array_equal(model.speaker.std, stats.std):
        return px, pred  # trained on this dataset: already in its space
    norm = stats.normalise(px / stats.scale_factor)
    return px, torch.from_numpy(points_to_coords(norm).astype(np.float32))


def _draw_templates(model: SDTModel, count: int, g: torch.Generator) -> torch.Tensor | None:
    if model.templates is None:
        return None
    rows = torch.randint(model.num_templates, (count,), generator=g)
    return model.template_table()[rows]


@torch.no_grad()
def _generate_all(model: SDTModel, dev: ClipDataset | JoinedClips, g: torch.Generator, batch_size: int,
                  vae: SDTModel | None = None, temperature: float | None = None,
                  ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
    """Every clip of ``dev`` generated once with templates drawn from ``g``: final pixels ``(N, 64, 121, 2)`` and,
    with a ``vae``, the pose-encoder means of generated and real clips."""
    preds, mu_pred, mu_gt = [], [], []
    for start in range(0, len(dev), batch_size):
        items = [dev[i] for i in range(start, min(start + batch_size, len(dev)))]
        audio = torch.stack([it["audio"] for it in items])
        template = _draw_templates(model, audio.shape[0], g)
        pred = model.require_generator()(model.mel(audio), template, num_frames=CLIP_FRAMES,
                               **generator_kwargs(model, generator=g, temperature=temperature))  # MoGlow's noise
        px, pred_ds = _to_dataset_space(model, pred, dev.stats)
        preds.append(px)
        if vae is not None:
            poses = torch.stack([it["poses"] for it in items])  # (B, 64, 2, 121), the dataset's normalised space
            mu_pred.append(vae.vae_encode(pred_ds)[0].numpy())
            mu_gt.append(vae.vae_encode(poses)[0].numpy())
    mus = (np.concatenate(mu_pred), np.concatenate(mu_gt)) if vae is not None else None
    return np.concatenate(preds), mus


@torch.no_grad()
def evaluate_model(model: SDTModel, dev: ClipDataset | JoinedClips, vae: SDTModel, *,
                   settings: EvalSettings = EvalSettings(), name: str = "",
                   real: RealClips | None = None) -> EvalRow:
    """One row of the table for ``model`` on the dev split ``dev`` (a ``ClipDataset``).

    L2, E_lip, FTD and the motion measures come from one pass with templates drawn from the seed, as the
    reference's test does; the diversity from ``settings.diversity_samples`` passes (the first one included) whose
    further draws come from a second seeded stream. ``real`` (:func:`real_clips` of ``dev``) saves recomputing it.
    """
    if model.generator is None:
        raise CheckpointError(f"{name or model.config.name}: a pose VAE cannot be evaluated as a generator")
    model.eval()
    real = real or real_clips(dev, settings.batch_size)
    g = torch.Generator().manual_seed(settings.seed)
    pred_px, mus = _generate_all(model, dev, g, settings.batch_size, vae, settings.temperature)
    assert mus is not None  # a vae was given
    mu_pred, mu_gt = mus
    gt_px = real.points
    std, speed = clip_motion(pred_px, real.shoulder, CLIP_MARGIN)
    row = EvalRow(name or model.config.name, _variant(model), len(pred_px), l2_distance(pred_px, gt_px),
                  lip_sync_error(pred_px, gt_px), frechet_template_distance(mu_pred, mu_gt), 100 * std, 100 * speed,
                  std / real.wrist_std, speed / real.wrist_speed,
                  beat_consistency(list(pred_px), real.onsets, real.norm_speed, settings.beats),
                  l1div=l1_div(pred_px))
    if settings.diversity_samples > 1:
        g2 = torch.Generator().manual_seed(settings.seed + 1)
        samples = [pred_px] + [_generate_all(model, dev, g2, settings.batch_size,
                                             temperature=settings.temperature)[0]
                               for _ in range(settings.diversity_samples - 1)]
        row.diversity = pairwise_diversity(np.stack(samples))
    return row


_COLUMNS = (("L2", "l2", 8, 3), ("E_lip", "e_lip", 7, 4), ("FTD", "ftd", 8, 3), ("std%", "wrist_std", 6, 2),
            ("speed%", "wrist_speed", 6, 2), ("std×", "std_ratio", 5, 2), ("speed×", "speed_ratio", 6, 2),
            ("BC", "bc", 6, 3), ("div", "diversity", 7, 2), ("L1Div", "l1div", 7, 2))


def _cell(value: float, width: int, digits: int) -> str:
    return f"{'—':>{width}}" if np.isnan(value) else f"{value:>{width}.{digits}f}"


def format_table(rows: list[EvalRow]) -> str:
    """A fixed-width text table, one model (or reference) per line."""
    head = f"{'model':<30} {'variant':<8} {'clips':>5} " + " ".join(f"{c:>{w}}" for c, _, w, _ in _COLUMNS)
    lines = [head, "-" * len(head)]
    for r in rows:
        cells = " ".join(_cell(getattr(r, key), w, d) for _, key, w, d in _COLUMNS)
        lines.append(f"{r.name:<30} {r.variant:<8} {r.clips:>5} {cells}")
    return "\n".join(lines)


def format_markdown(rows: list[EvalRow]) -> str:
    heads = ("L2 ↓", "E_lip ↓", "FTD ↓", "wrist std %", "wrist speed %", "std ratio", "speed ratio", "BC",
             "diversity", "L1Div")
    lines = ["| model | variant | clips | " + " | ".join(heads) + " |", "|---|---|---:|" + "---:|" * len(heads)]
    for r in rows:
        cells = " | ".join(_cell(getattr(r, key), 0, d).strip() for _, key, _, d in _COLUMNS)
        lines.append(f"| {r.name} | {r.variant} | {r.clips} | {cells} |")
    return "\n".join(lines) + "\n"


def _csv(rows: list[EvalRow]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0].as_dict()))
    writer.writeheader()
    for r in rows:
        writer.writerow(r.as_dict())
    return buf.getvalue()


def pca_2d(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Project ``(N, C)`` templates on their first two principal axes -> ``(N, 2)``, explained variance ratios."""
    x = np.asarray(table, np.float64).reshape(len(table), -1)
    x = x - x.mean(axis=0)
    _, s, vt = np.linalg.svd(x, full_matrices=False)
    var = s**2 / max(np.sum(s**2), 1e-12)
    return x @ vt[:2].T, var[:2]


def plot_template_pca(models: dict[str, SDTModel], path: Path, labels: dict[str, list[str]] | None = None) -> Path:
    """Figure 4: one scatter per model of its template table's 2-D PCA, coloured by a label when given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with_table = {n: m for n, m in models.items() if m.templates is not None}
    if not with_table:
        raise CheckpointError("none of the models has a template table to plot")
    fig, axes = plt.subplots(1, len(with_table), figsize=(4.2 * len(with_table), 4), squeeze=False)
    for ax, (name, model) in zip(axes[0], with_table.items(), strict=True):
        xy, var = pca_2d(model.template_table().numpy())
        tags = (labels or {}).get(name)
        if tags is not None and len(tags) == len(xy):
            for tag in sorted(set(tags)):
                sel = np.array([t == tag for t in tags])
                ax.scatter(xy[sel, 0], xy[sel, 1], s=6, label=tag, alpha=0.7)
            ax.legend(fontsize=7, markerscale=2)
        else:
            ax.scatter(xy[:, 0], xy[:, 1], s=6, alpha=0.7)
        ax.set_title(f"{name}\nPC1 {var[0]:.0%}, PC2 {var[1]:.0%}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle("Template space (PCA of the learned template tables)", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write(path, lambda f: f.write(buf.getvalue()))


def run_evaluation(checkpoints: list[str | Path], data_root: str | Path, speaker: str, vae_path: str | Path, *,
                   out_dir: str | Path | None = None, settings: EvalSettings = EvalSettings()) -> list[EvalRow]:
    """Evaluate every checkpoint; print the table with the reference rows; write ``results.csv`` and ``results.md``
    (models and reference rows), ``results.json`` (the models' rows), ``reference.json`` (the reference rows and
    the settings) and ``template_pca.png``."""
    from ..dataset.torch_data import ClipDataset

    train = ClipDataset(data_root, speaker, "train")
    dev = ClipDataset(data_root, speaker, "dev", stats=train.stats)
    vae = load_model(vae_path)
    if vae.pose_encoder is None:
        raise CheckpointError(f"{vae_path} has no pose encoder: FTD needs a pose VAE trained on this dataset")
    models = {Path(p).stem: load_model(p) for p in checkpoints}
    real = real_clips(dev, settings.batch_size)
    rows = [evaluate_model(m, dev, vae, settings=settings, name=n, real=real) for n, m in models.items()
            if m.generator is not None]
    references = reference_rows(real, settings)
    print(format_table(rows + references))
    if out_dir is not None:
        out = Path(out_dir)
        atomic_write(out / "results.csv", lambda f: f.write(_csv(rows + references).encode()))
        atomic_write(out / "results.md", lambda f: f.write(format_markdown(rows + references).encode()))
        atomic_write(out / "results.json", lambda f: f.write(json.dumps([r.as_dict() for r in rows],
                                                                         indent=2).encode()))
        reference = {"rows": [r.as_dict() for r in references], "settings": dataclasses.asdict(settings)}
        atomic_write(out / "reference.json", lambda f: f.write(json.dumps(reference, indent=2).encode()))
        if any(m.templates is not None for m in models.values()):
            plot_template_pca(models, out / "template_pca.png")
    return rows
