"""Calibration figures of the procedural benchmark speaker (docs/benchmark_dataset.md §7).

    python experiments/speaker_calibration.py RAW_DIR [RAW_DIR ...]
    python experiments/speaker_calibration.py --build OUT --fixtures ../shared/fixtures

Measures every ``<video_id>.npz`` of each raw folder (``python -m sdt_core.synthetic.build`` output) with
:func:`sdt_core.synthetic.calibration.calibrate` and prints, per folder and for all folders together, the checks
against the targets and the nine real speakers as Markdown, then the headline figures as JSON. ``--build`` first
builds the benchmark as ``experiments/motion_training.py`` does (four readers held out, seeds 0 and 1) into
``OUT/raw_main`` and ``OUT/raw_heldout`` and measures those.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from sdt_core.keypoints import from_openpose137
from sdt_core.synthetic.build import read_raw_video
from sdt_core.synthetic.calibration import calibrate

HELD_OUT = ("533", "3080", "2609", "3005")


def load_folder(raw: Path) -> list[np.ndarray]:
    """Every video of a raw folder as neck-relative ``(T, 121, 2)`` points."""
    return [from_openpose137(read_raw_video(p).pose.transpose(0, 2, 1)).astype(np.float64)
            for p in sorted(raw.glob("*.npz"))]


def build(out: Path, speech: Path) -> list[Path]:
    from sdt_core.synthetic.build import build_benchmark, default_speech_files

    files = default_speech_files(speech)
    readers = sorted({Path(f).name.split("-")[0] for f in files})
    start = time.perf_counter()
    build_benchmark(out / "raw_main", seed=0, speakers=[r for r in readers if r not in HELD_OUT], fixtures_root=speech)
    build_benchmark(out / "raw_heldout", seed=1, speakers=list(HELD_OUT), fixtures_root=speech)
    print(f"built in {time.perf_counter() - start:.1f} s")
    return [out / "raw_main", out / "raw_heldout"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("raw", nargs="*", type=Path)
    parser.add_argument("--build", type=Path, help="build the benchmark into this folder first")
    parser.add_argument("--fixtures", type=Path, help="folder holding speech/librispeech/ (with --build)")
    args = parser.parse_args()
    folders = build(args.build, args.fixtures) if args.build else args.raw
    if not folders:
        parser.error("give raw folders or --build OUT --fixtures DIR")
    everything: list[np.ndarray] = []
    summary = {}
    for raw in folders:
        seqs = load_folder(raw)
        everything += seqs
        report = calibrate(seqs)
        print(f"\n### {raw} ({len(seqs)} videos, {report.stats.frames} frames)\n")
        print(report.markdown())
        summary[str(raw)] = {**report.stats.summary(), "ok": report.ok}
    if len(folders) > 1:
        report = calibrate(everything)
        print(f"\n### all ({len(everything)} videos, {report.stats.frames} frames)\n")
        print(report.markdown())
        summary["all"] = {**report.stats.summary(), "ok": report.ok}
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
