"""Limb lengths and natural pose of candidate models, and of the speaker's ground truth (docs/motion_training.md,
rounds 7-8).

    python experiments/limb_lengths.py MODEL.safetensors [MODEL ...] [--unseen WORK]
    python experiments/limb_lengths.py --ground-truth WORK/data [--clips 40]

For each model, on the 12 s demo speech (template row 0, seed 1, ``sdt generate``'s path): the right forearm's
2-D length in shoulder widths (p10 / p50 / p98) and issue 13's natural-pose figures
(:func:`sdt_core.lifting.pose_figures.pose_figures`, each rig sized so that its arm is an adult's 56 cm) on the
default character, CesiumMan (A-pose) and RobotExpressive (T-pose), the rigs of ``tests/core/lifting``.
``--unseen WORK`` adds :func:`sdt_core.evaluation.unseen.measure_unseen` on espeak-ng sentences and on
``WORK/raw_heldout/*.wav`` (three template seeds each), as ``tools/ship_default.py`` measures them.

``--ground-truth DATA`` lifts the benchmark speaker's own training clips (every 64th start frame, the first
``--clips``) the same way and gives the natural-pose figures with each rig sized two ways: by its shoulders
(35 cm between the shoulder joints) and by its arm (56 cm), the two sizings the figure has used.

Prints one line per model and rig, then every figure as JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
from pathlib import Path

import numpy as np

from sdt_core.data import DEMO_SPEECH
from sdt_core.formats.checkpoint import load_model
from sdt_core.inference.generate_file import generate_take
from sdt_core.inference.template_choice import TemplateChoice
from sdt_core.keypoints import R_ELBOW, R_WRIST, from_openpose137, shoulder_width
from sdt_core.lifting import lift_take
from sdt_core.lifting.pose_figures import human_scale, low_hand_frames, pose_figures
from tests.core.lifting.test_rig_fit import default_rig
from tests.core.lifting.test_take import a_pose_rig, t_pose_rig

RIGS = {"default": default_rig, "CesiumMan": a_pose_rig, "RobotExpressive": t_pose_rig}
SHOULDERS_M = 0.35  # the shoulder sizing: a person with 35 cm between the shoulder joints
UNSEEN_KEYS = ("window_std_pct", "speed_pct", "high_share", "lip_energy_r", "wrist_gap_pct")


def forearm_spread(kp: np.ndarray) -> tuple[float, float, float]:
    """p10, p50, p98 of the right forearm's 2-D length, in the take's median shoulder widths."""
    sw = np.median(shoulder_width(kp))
    fore = np.linalg.norm(kp[:, R_WRIST] - kp[:, R_ELBOW], axis=-1) / sw
    p10, p50, p98 = np.percentile(fore, [10, 50, 98])
    return float(p10), float(p50), float(p98)


def natural_pose(kp: np.ndarray, fps: float, sizing: str = "arm") -> dict[str, dict[str, object]]:
    low = low_hand_frames(kp)
    out: dict[str, dict[str, object]] = {}
    for name, make in RIGS.items():
        rig = make()
        lifted = lift_take(kp, fps, rig)
        scale = human_scale(rig.upper_arms, rig.forearms) if sizing == "arm" else SHOULDERS_M / rig.shoulder_width
        fig = pose_figures(low, lifted.shoulder, lifted.elbow, lifted.wrist, scale)
        out[name] = {"describe": fig.describe(), "natural": fig.natural}
    return out


def model_figures(path: Path, unseen_work: Path | None) -> dict[str, object]:
    model = load_model(path)
    take = generate_take(model, DEMO_SPEECH, template=TemplateChoice.parse("row:0"), seed=1)
    kp = take.keypoints.astype(np.float64)
    row: dict[str, object] = {"model": path.stem, "forearm_p10_p50_p98": forearm_spread(kp),
                              "natural_pose": natural_pose(kp, float(take.fps))}
    if unseen_work is not None:
        from sdt_core.evaluation.unseen import espeak_sentences, measure_unseen

        with tempfile.TemporaryDirectory() as tmp:
            espeak = measure_unseen(model, espeak_sentences(tmp), (0, 1, 2)).as_dict()
        held = measure_unseen(model, sorted((unseen_work / "raw_heldout").glob("*.wav")), (0, 1, 2)).as_dict()
        row["unseen"] = {"espeak": {k: espeak[k] for k in UNSEEN_KEYS},
                         "heldout_readers": {k: held[k] for k in UNSEEN_KEYS}}
    return row


def ground_truth(data: Path, clips: int) -> dict[str, object]:
    files = sorted((data / "benchmark" / "clips" / "npz").glob("*.npz"))
    start = re.compile(r"-(\d+)-\d+\.npz$")
    chosen = [p for p in files if (m := start.search(p.name)) and int(m.group(1)) % 64 == 0][:clips]
    if not chosen:
        raise SystemExit(f"no clips under {data / 'benchmark' / 'clips' / 'npz'}")
    kp = np.concatenate([from_openpose137(np.load(p)["pose"].transpose(0, 2, 1)) for p in chosen]).astype(np.float64)
    return {"clips": len(chosen), "forearm_p10_p50_p98": forearm_spread(kp),
            "by_shoulders": natural_pose(kp, 15.0, "shoulders"), "by_arm": natural_pose(kp, 15.0, "arm")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("models", nargs="*", type=Path)
    parser.add_argument("--unseen", type=Path, metavar="WORK", help="also measure unseen speech (WORK/raw_heldout)")
    parser.add_argument("--ground-truth", type=Path, metavar="DATA", help="the prepared data root (WORK/data)")
    parser.add_argument("--clips", type=int, default=40)
    args = parser.parse_args()
    if not args.models and not args.ground_truth:
        parser.error("give model files or --ground-truth DATA")
    rows: list[dict[str, object]] = []
    if args.ground_truth:
        gt = ground_truth(args.ground_truth, args.clips)
        for sizing in ("by_shoulders", "by_arm"):
            for rig, fig in gt[sizing].items():  # type: ignore[union-attr]
                print(f"ground truth, {sizing.replace('_', ' ')}, {rig}: {fig['describe']}")
        rows.append({"ground_truth": gt})
    for path in args.models:
        row = model_figures(path, args.unseen)
        p10, p50, p98 = row["forearm_p10_p50_p98"]  # type: ignore[misc]
        print(f"{row['model']}: forearm p10/p50/p98 {p10:.3f} / {p50:.3f} / {p98:.3f}")
        for rig, fig in row["natural_pose"].items():  # type: ignore[union-attr]
            print(f"  {rig}: {fig['describe']}")
        if "unseen" in row:
            print(f"  unseen: {json.dumps(row['unseen'])}")
        rows.append(row)
    print(json.dumps(rows, indent=2, default=float))


if __name__ == "__main__":
    main()
