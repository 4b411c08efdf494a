"""``sdt train-renderer``: a per-person warp renderer from one prepared video, with its test figures and grid.

Building the parser (:func:`add_arguments`) imports nothing heavy; torch and OpenCV are imported when it runs.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import ConfigError
from ..formats.atomic import atomic_write

if TYPE_CHECKING:
    import numpy as np
    import torch

    from .person_frames import PersonFrames

log = logging.getLogger(__name__)

GRID_ROWS = 4


def _size(text: str) -> tuple[int, int]:
    """``HxW`` -> (H, W)."""
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"size must be HEIGHTxWIDTH, e.g. 256x192, got {text!r}") from exc
    return h, w


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("prepared", help="the video's keypoints: <id>.npz written by sdt prepare-video")
    parser.add_argument("--video", help="the video itself (default: the video_path of <id>.extract.json beside it)")
    parser.add_argument("-o", "--output", required=True, help="renderer file to write (.safetensors)")
    parser.add_argument("--size", type=_size, default=(256, 192),
                        help="canvas HEIGHTxWIDTH, multiples of 32, at least 128 (default 256x192)")
    parser.add_argument("--steps", type=int, help="training steps (default 1500)")
    parser.add_argument("--batch", type=int, help="pairs per step (default 2)")
    parser.add_argument("--ngf", type=int, help="generator width (default 8; the reference's is 64)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, help="torch threads (default: torch's choice; on a busy shared "
                        "machine 1, or OMP_WAIT_POLICY=PASSIVE, avoids OpenMP spin-waiting)")
    parser.add_argument("--report", help="also write the figures and the run as JSON here")
    parser.add_argument("--grid", help="write the picture grid of the test frames here (.png)")
    parser.add_argument("--blur-faces", action="store_true", help="blur the faces in the grid (for documents)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return parser


def grid_image(person: PersonFrames, images: Mapping[str, torch.Tensor], train_fraction: float,
               blur_faces: bool) -> np.ndarray:
    """Source, target skeleton, coarse warp, refined (when trained), ground truth for up to 4 test frames."""
    import numpy as np

    from .comparison_grid import comparison_grid, draw_skeleton, face_box
    from .pose_inputs import to_bgr
    from .renderer_training import split

    _, test = split(len(person), train_fraction)
    rows = sorted({test[round(i)] for i in np.linspace(0, len(test) - 1, min(GRID_ROWS, len(test)))})
    size = (int(person.images.shape[1]), int(person.images.shape[2]))
    at = {t: i for i, t in enumerate(test)}
    columns: dict[str, list[np.ndarray]] = {
        "source": [person.images[0]] * len(rows),
        "target skeleton": [draw_skeleton(person.points[t], person.valid[t], size) for t in rows],
        "coarse warp": [to_bgr(images["coarse warp"][at[t]]) for t in rows],
    }
    if "warp + refinement" in images:
        columns["refined"] = [to_bgr(images["warp + refinement"][at[t]]) for t in rows]
    columns["ground truth"] = [person.images[t] for t in rows]
    boxes = [face_box(person.points[t], person.valid[t], size) for t in rows] if blur_faces else None
    if boxes is not None:  # the source column shows frame 0: its face box joins each row's
        b0 = face_box(person.points[0], person.valid[0], size)
        boxes = [(min(a[0], b0[0]), min(a[1], b0[1]), max(a[2], b0[2]), max(a[3], b0[3])) for a in boxes]
    return comparison_grid(columns, boxes)


def run(args: argparse.Namespace) -> int:
    import cv2
    import torch
    from tqdm import tqdm

    from .networks import NetworkConfig
    from .person_frames import load_person_frames
    from .renderer_file import RendererInfo, save_renderer
    from .renderer_training import RendererTrainConfig, evaluate, train_renderer

    if args.threads is not None:
        torch.set_num_threads(max(1, args.threads))
    given = {k: v for k, v in (("steps", args.steps), ("batch", args.batch)) if v is not None}
    network = NetworkConfig(ngf=args.ngf) if args.ngf is not None else NetworkConfig()
    config = RendererTrainConfig(size=args.size, seed=args.seed, network=network, **given)
    person = load_person_frames(args.prepared, config.size, video=args.video)
    with tqdm(total=config.steps, unit="step", desc="training", disable=args.quiet, leave=False) as bar:
        def progress(step: int, _total: int, losses: dict[str, float]) -> None:
            bar.update(step - bar.n)
            bar.set_postfix({k: f"{v:.3f}" for k, v in losses.items()}, refresh=False)

        generator, run_info = train_renderer(person, config, progress)
    start = time.perf_counter()
    figures, images = evaluate(person, generator if config.steps else None, config.train_fraction,
                               config.coarse_spread)
    run_info["evaluation_seconds"] = round(time.perf_counter() - start, 1)
    run_info.update(prepared=str(args.prepared), frames=len(person), person_scale=round(person.scale, 4),
                    figures=figures)
    info = RendererInfo(network=config.network, size=config.size, coarse_spread=config.coarse_spread,
                        training=run_info)
    out = save_renderer(generator, info, args.output)
    run_info["renderer"] = str(out)
    run_info["renderer_bytes"] = out.stat().st_size
    if args.grid:
        grid = grid_image(person, images, config.train_fraction, args.blur_faces)
        ok, png = cv2.imencode(".png", grid)
        if not ok:
            raise ConfigError(f"cannot encode the grid for {args.grid}")
        atomic_write(Path(args.grid), lambda f: f.write(png.tobytes()))
    if args.report:
        atomic_write(Path(args.report), lambda f: f.write(json.dumps(run_info, indent=2).encode()))
    print(json.dumps({k: run_info[k] for k in ("renderer", "renderer_bytes", "steps", "seconds", "train_frames",
                                               "test_frames", "figures")}))
    return 0
