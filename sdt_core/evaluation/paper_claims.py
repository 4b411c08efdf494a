"""Checks of the paper's claims on a benchmark run: loss curves, the metric table, and style probes.

The synthetic speaker hides a per-segment style (dominant hand, rest pose, ...) that the audio does not
determine. A template space that captured it lets a simple classifier recover the style of a clip from its
learned template; :func:`style_probe` measures that with leave-one-video-out cross-validation, so that the
near-identical templates of overlapping clips of one video cannot leak the answer.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

from ..dataset.layout import ClipRecord
from ..formats.checkpoint import load_model

STYLE_FACTORS = ("dominant_hand", "rest_pose", "preferred_form")


def clip_styles(records: list[ClipRecord], styles: dict, frames: int = 64) -> list[dict[str, str]]:
    """The style segment that covers most of each clip's frames, as labels per factor."""
    out = []
    for rec in records:
        video = styles["videos"][rec.interval_id]
        start = int(rec.start)
        best = max(video["segments"], key=lambda s: min(s["end_frame"], start + frames) - max(s["start_frame"],
                                                                                                start))
        out.append({f: str(best.get(f, "")) for f in STYLE_FACTORS})  # version-1 labels have no preferred_form
    return out


def style_probe(features: np.ndarray, labels: list[str], groups: list[str]) -> dict[str, float]:
    """Nearest-centroid accuracy of ``labels`` from ``features`` (N, D), leaving one group (video) out at a time.

    Features are standardised on the training folds. Returns accuracy, chance (the majority class share) and the
    number of clips scored.
    """
    x = np.asarray(features, np.float64).reshape(len(features), -1)
    y, g = np.asarray(labels), np.asarray(groups)
    correct = scored = 0
    for video in np.unique(g):
        test, train = g == video, g != video
        classes = np.unique(y[train])
        mu, sd = x[train].mean(0), x[train].std(0) + 1e-8
        z_train, z_test = (x[train] - mu) / sd, (x[test] - mu) / sd
        centroids = np.stack([z_train[y[train] == c].mean(0) for c in classes])
        dist = ((z_test[:, None, :] - centroids[None]) ** 2).sum(-1)
        correct += int((classes[dist.argmin(1)] == y[test]).sum())
        scored += int(test.sum())
    chance = Counter(labels).most_common(1)[0][1] / len(labels)
    return {"accuracy": correct / scored, "chance": chance, "clips": scored}


def _loss_summary(run: Path) -> dict[str, float]:
    records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    train = [r for r in records if "l1" in r]
    val = [r for r in records if "val_l1" in r]
    last_epoch = max(r["epoch"] for r in train)
    return {"train_l1_last_epoch": float(np.mean([r["l1"] for r in train if r["epoch"] == last_epoch])),
            "train_l1_first_logged": train[0]["l1"], "val_l1_last": val[-1]["val_l1"] if val else float("nan"),
            "curve": [[r["step"], r["l1"]] for r in train]}


def claims_report(work: Path, generators: tuple[str, ...]) -> dict:
    """Everything docs/paper_claims.md reports, from a finished ``experiments/paper_claims.py`` run in ``work``."""
    from ..dataset.torch_data import ClipDataset
    from .report import JoinedClips, evaluate_model, plot_template_pca

    runs, data = work / "runs", work / "data"
    models = {v: load_model(runs / v / f"{v}.safetensors") for v in generators}
    vae = load_model(runs / "vae" / "vae.safetensors")
    train = ClipDataset(data, "benchmark", "train")
    dev = ClipDataset(data, "benchmark", "dev", stats=train.stats)
    held = [ClipDataset(data, "heldout", s, stats=train.stats) for s in ("train", "dev")]
    report: dict = {"train_clips": len(train), "dev_clips": len(dev), "heldout_clips": sum(map(len, held))}
    report["dev"] = [evaluate_model(m, dev, vae, name=v).as_dict() for v, m in models.items()]

    joined = JoinedClips(held, train.stats)  # both splits of the held-out readers
    report["heldout"] = [evaluate_model(m, joined, vae, name=v).as_dict() for v, m in models.items()]
    report["loss"] = {v: _loss_summary(runs / v) for v in generators}
    styles = json.loads((work / "raw_main" / "styles.json").read_text())
    labels = clip_styles(train.records, styles)
    groups = [r.interval_id for r in train.records]
    tables = {v: m.template_table().numpy() for v, m in models.items() if m.templates is not None}
    tables["vae"] = vae.template_table().numpy()
    report["style_probe"] = {
        name: {f: style_probe(t, [lab[f] for lab in labels], groups) for f in STYLE_FACTORS}
        for name, t in tables.items()
    }
    pca_models = {v: m for v, m in models.items() if m.templates is not None and not m.config.template_frames}
    plot_template_pca(pca_models, work / "template_pca.png",
                      labels={v: [lab["dominant_hand"] for lab in labels] for v in pca_models})
    return report
