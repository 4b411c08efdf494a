"""``sdt evaluate``: the paper's table (L2, E_lip, FTD) for several checkpoints side by side, and Figure 4.

Every model generates each dev clip of the dataset with a template drawn at random from its own table (seeded),
as the reference's test does. L2 and E_lip are measured in final pixels (global, neck-relative, at the common
~316 px shoulder width); FTD compares pose-VAE means of generated and real clips, with a VAE trained on the same
dataset's train split. The template-space PCA (Figure 4) is written as a PNG.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from ..errors import CheckpointError
from ..formats.atomic import atomic_write
from ..formats.checkpoint import load_model
from ..keypoints import SpeakerStats, coords_to_points, points_to_coords
from ..models.registry import generator_kwargs
from ..models.sdt import SDTModel
from .metrics import frechet_template_distance, l2_distance, lip_sync_error

if TYPE_CHECKING:
    from ..dataset.torch_data import ClipDataset

CLIP_FRAMES = 64


@dataclass
class EvalRow:
    name: str
    variant: str
    clips: int
    l2: float
    e_lip: float
    ftd: float

    def as_dict(self) -> dict[str, object]:
        return {"model": self.name, "variant": self.variant, "clips": self.clips, "L2": self.l2,
                "E_lip": self.e_lip, "FTD": self.ftd}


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


@torch.no_grad()
def evaluate_model(model: SDTModel, dev: ClipDataset | JoinedClips, vae: SDTModel, *, seed: int = 0,
                   batch_size: int = 32, name: str = "") -> EvalRow:
    """One row of the table for ``model`` on the dev split ``dev`` (a ``ClipDataset``)."""
    if model.generator is None:
        raise CheckpointError(f"{name or model.config.name}: a pose VAE cannot be evaluated as a generator")
    model.eval()
    g = torch.Generator().manual_seed(seed)
    preds, gts, mu_pred, mu_gt = [], [], [], []
    for start in range(0, len(dev), batch_size):
        items = [dev[i] for i in range(start, min(start + batch_size, len(dev)))]
        audio = torch.stack([it["audio"] for it in items])
        poses = torch.stack([it["poses"] for it in items])  # (B, 64, 2, 121), the dataset's normalised space
        template = None
        if model.templates is not None:
            rows = torch.randint(model.num_templates, (audio.shape[0],), generator=g)
            template = model.template_table()[rows]
        pred = model.generator(model.mel(audio), template, num_frames=CLIP_FRAMES,
                               **generator_kwargs(model, generator=g))  # MoGlow's noise: from the seed too
        px, pred_ds = _to_dataset_space(model, pred, dev.stats)
        preds.append(px)
        gts.append(dev.stats.denormalise(coords_to_points(poses.numpy())))
        mu_pred.append(vae.vae_encode(pred_ds)[0].numpy())
        mu_gt.append(vae.vae_encode(poses)[0].numpy())
    pred_px, gt_px = np.concatenate(preds), np.concatenate(gts)
    return EvalRow(name or model.config.name, _variant(model), len(pred_px), l2_distance(pred_px, gt_px),
                   lip_sync_error(pred_px, gt_px),
                   frechet_template_distance(np.concatenate(mu_pred), np.concatenate(mu_gt)))


def format_table(rows: list[EvalRow]) -> str:
    """A fixed-width text table, one model per line."""
    head = f"{'model':<28} {'variant':<9} {'clips':>6} {'L2':>9} {'E_lip':>8} {'FTD':>9}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r.name:<28} {r.variant:<9} {r.clips:>6} {r.l2:>9.3f} {r.e_lip:>8.4f} {r.ftd:>9.4f}")
    return "\n".join(lines)


def format_markdown(rows: list[EvalRow]) -> str:
    lines = ["| model | variant | clips | L2 ↓ | E_lip ↓ | FTD ↓ |", "|---|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r.name} | {r.variant} | {r.clips} | {r.l2:.3f} | {r.e_lip:.4f} | {r.ftd:.4f} |")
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
                   out_dir: str | Path | None = None, seed: int = 0) -> list[EvalRow]:
    """Evaluate every checkpoint; print the table; write ``results.csv``, ``results.md``, ``template_pca.png``."""
    from ..dataset.torch_data import ClipDataset

    train = ClipDataset(data_root, speaker, "train")
    dev = ClipDataset(data_root, speaker, "dev", stats=train.stats)
    vae = load_model(vae_path)
    if vae.pose_encoder is None:
        raise CheckpointError(f"{vae_path} has no pose encoder: FTD needs a pose VAE trained on this dataset")
    models = {Path(p).stem: load_model(p) for p in checkpoints}
    rows = [evaluate_model(m, dev, vae, seed=seed, name=n) for n, m in models.items() if m.generator is not None]
    print(format_table(rows))
    if out_dir is not None:
        out = Path(out_dir)
        atomic_write(out / "results.csv", lambda f: f.write(_csv(rows).encode()))
        atomic_write(out / "results.md", lambda f: f.write(format_markdown(rows).encode()))
        atomic_write(out / "results.json", lambda f: f.write(json.dumps([r.as_dict() for r in rows],
                                                                         indent=2).encode()))
        if any(m.templates is not None for m in models.values()):
            plot_template_pca(models, out / "template_pca.png")
    return rows
