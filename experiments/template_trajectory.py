"""Probe: a take whose template follows a real recording's own path through template space (round 11).

    python experiments/template_trajectory.py OUT_DIR WORK [--model FILE]

The default model's table holds one template-VAE code per training clip, and consecutive clips of one training
video start 10 frames apart, so the rows of one video, read in order, are how that speaker's look moved over the
recording. This probe feeds the generator such a path as a frame-wise template track (the generator's Table 1
input): each row 10 frames after the one before, linear in between, starting at a row drawn from the seed, the whole
short take as one window. Measured on ``experiments/drift_hold.py``'s validation speech against one template and
the default drift, ten seeds. WORK is ``experiments/motion_training.py``'s folder (its clip index gives each row's
video and start).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parents[1])]

from drift_hold import REPO, SEEDS, validation_speech  # noqa: E402

import sdt_core.evaluation.unseen as unseen  # noqa: E402
import sdt_core.inference.generate_file as generate_file  # noqa: E402
from sdt_core.audio.decode import load_audio  # noqa: E402
from sdt_core.inference.template_choice import ResolvedTemplate, TemplateChoice  # noqa: E402

FPS = 15
_CURRENT: dict[str, object] = {}


class _Track(ResolvedTemplate):
    """A resolved template whose generation plan is a frame-wise track (the take keeps its first frame's code)."""

    def __init__(self, vector: np.ndarray, description: dict, *, track: np.ndarray) -> None:
        super().__init__(vector, description)
        object.__setattr__(self, "_track", track)

    @property
    def plan(self) -> np.ndarray:  # type: ignore[override]
        return self._track


def clip_index(work: Path) -> list[tuple[str, int]]:
    """``(video, start frame)`` of every training clip, in table order."""
    with open(work / "data" / "benchmark" / "processed_137.csv") as f:
        return [(r["video_fn"], int(r["start"])) for r in csv.DictReader(f) if r["dataset"] == "train"]


def trajectory(table: np.ndarray, clips: list[tuple[str, int]], seed: int, frames: int) -> np.ndarray:
    """``(C, frames)``: rows of one video in order from the seed's row (the next video's where one ends)."""
    rng = np.random.default_rng(seed)
    row = int(rng.integers(len(clips)))
    centres, codes, offset = [], [], 0.0
    t0 = clips[row][1]
    while not centres or centres[-1] < frames:
        video, start = clips[row]
        centres.append(offset + start - t0)  # the first row's clip centre sits at the take's frame 0
        codes.append(table[row])
        nxt = row + 1
        if nxt >= len(clips) or clips[nxt][0] != video:  # the video ends: go on with another's first row
            nxt = int(rng.integers(len(clips)))
            offset, t0 = centres[-1] + 10, clips[nxt][1]
        row = nxt
    grid = np.arange(frames)
    codes_arr = np.asarray(codes)
    return np.stack([np.interp(grid, centres, codes_arr[:, c]) for c in range(codes_arr.shape[1])]).astype(
        np.float32)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("work", type=Path)
    ap.add_argument("--model", type=Path, default=REPO / "sdt_core" / "data" / "default_model.safetensors")
    args = ap.parse_args()
    from sdt_core.formats.checkpoint import load_model

    files = validation_speech(args.out / "speech")
    model = load_model(args.model)
    table = model.template_table().detach().numpy()
    clips = clip_index(args.work)
    if len(clips) != len(table):
        raise SystemExit(f"{len(clips)} training clips but {len(table)} table rows")
    real_take, real_resolve = unseen.generate_take, generate_file.resolve_template

    def take(model, path, **kw):
        _CURRENT["frames"] = len(load_audio(path)) * FPS // 16000 + 1
        _CURRENT["seed"] = kw.get("seed", 0)
        return real_take(model, path, **kw)

    def resolve(choice, table_, dim, seed):
        if choice.kind != "normal":
            return real_resolve(choice, table_, dim, seed)
        track = trajectory(table, clips, seed, int(_CURRENT["frames"]))
        return _Track(track[:, 0].copy(), {"spec": "trajectory", "seed": seed}, track=track)

    unseen.generate_take = take
    generate_file.resolve_template = resolve
    rows = {}
    for name, spec in (("one template", TemplateChoice("random")), ("drift 4 s", TemplateChoice()),
                       ("trajectory", TemplateChoice("normal"))):
        f = unseen.measure_unseen(model, files, SEEDS, template=spec).as_dict()
        rows[name] = f
        print(name, json.dumps({k: round(v, 4) for k, v in f.items() if k not in ("files", "seeds")}), flush=True)
    (args.out / "template_trajectory.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
