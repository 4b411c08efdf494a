"""The paper's experiments on the synthetic benchmark speaker, end to end, on this machine.

    python experiments/paper_claims.py WORK_DIR [--epochs 10] [--channels 64] [--stride 10]

Steps (each skipped when its output exists, so a stopped run continues): build the benchmark from every LibriSpeech
fixture, holding four readers out entirely; prepare both sets; train the pose VAE, then plain regression,
template-BP (clip-wise and frame-wise) and template-VAE with the same budget; evaluate them side by side on the
dev split and on the held-out readers; probe the template spaces for the hidden style labels. The figures are
written to WORK_DIR/report.json and summarised on stdout; docs/paper_claims.md records a run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HELD_OUT = ("533", "3080", "2609", "3005")  # two women, two men of LibriSpeech test-other
GENERATORS = ("none", "bp", "bp-frame", "sdt-vae")


def sh(*args: str) -> None:
    print("+", " ".join(args), flush=True)
    subprocess.run([sys.executable, "-m", "sdt_core", *args], check=True)


def build(work: Path, fixtures: Path) -> None:
    from sdt_core.synthetic.build import build_benchmark, default_speech_files

    files = default_speech_files(fixtures)
    readers = sorted({Path(f).name.split("-")[0] for f in files})
    main = [r for r in readers if r not in HELD_OUT]
    if not (work / "raw_main" / "styles.json").is_file():
        build_benchmark(work / "raw_main", seed=0, fixtures_root=fixtures, speakers=main, progress=True)
    if not (work / "raw_heldout" / "styles.json").is_file():
        build_benchmark(work / "raw_heldout", seed=1, fixtures_root=fixtures, speakers=list(HELD_OUT),
                        progress=True)


def prepare(work: Path, stride: int) -> None:
    for raw, speaker in (("raw_main", "benchmark"), ("raw_heldout", "heldout")):
        if not (work / "data" / speaker / "stats.json").is_file():
            idle = -(-65 // stride)  # enough clips left out that train and dev share no frame (> 64 frames)
            sh("prepare", str(work / raw), "--root", str(work / "data"), "--speaker", speaker, "--stride",
               str(stride), "--idle-clips", str(idle), "-q")


def train_all(work: Path, epochs: int, channels: int, lr: float) -> None:
    common = [f"--set=data.root={work / 'data'}", "--set=data.speaker=benchmark", f"--set=epochs={epochs}",
              f"--set=channels={channels}", f"--set=optim.lr={lr}", f"--set=optim.milestones={max(epochs - 1, 1)}",
              "--set=log_every=10"]
    runs = work / "runs"
    vae = runs / "vae" / "vae.safetensors"
    if not vae.is_file():
        sh("train", "--set=variant=vae", f"--set=out_dir={runs / 'vae'}", *common)
    for variant in GENERATORS:
        if (runs / variant / f"{variant}.safetensors").is_file():
            continue
        extra = [f"--set=vae_checkpoint={vae}"] if variant == "sdt-vae" else []
        sh("train", f"--set=variant={variant}", f"--set=out_dir={runs / variant}", *common, *extra)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("work", type=Path)
    parser.add_argument("--fixtures", type=Path, default=Path(__file__).resolve().parents[2] / "shared" / "fixtures",
                        help="the LibriSpeech fixtures (default: ../shared/fixtures beside the repository)")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--channels", type=int, default=64)
    parser.add_argument("--stride", type=int, default=10)
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--stage", choices=("all", "data", "train", "report"), default="all")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    if args.stage in ("all", "data", "train"):
        build(args.work, args.fixtures)
        prepare(args.work, args.stride)
    if args.stage in ("all", "train"):
        train_all(args.work, args.epochs, args.channels, args.lr)
    if args.stage in ("all", "report"):
        from sdt_core.evaluation.paper_claims import claims_report

        report = claims_report(args.work, GENERATORS)
        (args.work / "report.json").write_text(json.dumps(report, indent=2))
        print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
