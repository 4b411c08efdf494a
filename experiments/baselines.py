"""The paper's Table 2 on the benchmark speaker: SDT (template-BP, template-VAE), plain regression and the three
baselines (Speech2Gesture, Audio to Body Dynamics, MoGlow) trained and measured the same way, on this machine.

    python experiments/baselines.py WORK_DIR [--steps 120] [--channels 64] [--hidden 800] [--jobs 2] [--stage all]
                                    [--only MODEL ...]

Stages (each skips what is already done, so a stopped run continues where it was):

* ``data``: the benchmark speaker (``sdt_core.synthetic``) from every ``--reader-step``-th LibriSpeech reader of
  the fixtures, prepared into clips;
* ``train``: the pose VAE (FTD features and template-VAE's table) and every model with the same data, split,
  seed, batch and number of optimiser steps, several at once. Each run goes in chunks of ``--chunk`` steps,
  resumed exactly (``sdt train --resume``), so an interruption loses at most one chunk; wall and CPU seconds are
  summed per run;
* ``report``: ``sdt evaluate`` of all six side by side, parameter counts, training times, and the speed of
  generation: realtime factor of ``sdt generate`` on 60 s of speech, every model in this one run.

Everything lands in WORK_DIR/report.json and is printed; docs/baselines.md records a run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

FIXTURES = Path(__file__).resolve().parents[2] / "shared" / "fixtures"  # the LibriSpeech fixtures beside the repo
MODELS = ("none", "bp", "sdt-vae", "s2g", "abd", "moglow")  # the table's rows; the VAE trains first
LABELS = {"none": "plain regression", "bp": "SDT template-BP", "sdt-vae": "SDT template-VAE",
          "s2g": "Speech2Gesture", "abd": "Audio to Body Dynamics", "moglow": "MoGlow"}


def sdt(*args: str) -> float:
    """Run ``python -m sdt_core ARGS``; returns that child's CPU seconds (user + system)."""
    print("+ sdt", " ".join(args), flush=True)
    child = subprocess.Popen([sys.executable, "-m", "sdt_core", *args])
    _, status, usage = os.wait4(child.pid, 0)  # this child's own usage, even with others running beside it
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode:
        raise subprocess.CalledProcessError(child.returncode, child.args)
    return usage.ru_utime + usage.ru_stime


def build_data(work: Path, stride: int, reader_step: int) -> Path:
    """Every ``reader_step``-th LibriSpeech reader of the fixtures, in sorted order (3: 23 of the 69 videos)."""
    from sdt_core.synthetic.build import build_benchmark, default_speech_files

    raw, data = work / "raw", work / "data"
    if not (raw / "styles.json").is_file():
        readers = sorted({Path(f).name.split("-")[0] for f in default_speech_files(FIXTURES)})
        build_benchmark(raw, seed=0, fixtures_root=FIXTURES, speakers=readers[::reader_step], progress=True)
    if not (data / "benchmark" / "stats.json").is_file():
        idle = -(-65 // stride)  # enough clips left out that train and dev share no frame (> 64 frames)
        sdt("prepare", str(raw), "--root", str(data), "--speaker", "benchmark", "--stride", str(stride),
            "--idle-clips", str(idle), "-q")
    return data


def _common(work: Path, args: argparse.Namespace) -> list[str]:
    return [f"--set=data.root={work / 'data'}", "--set=data.speaker=benchmark", f"--set=channels={args.channels}",
            f"--set=optim.lr={args.lr}", f"--set=seed={args.seed}", "--set=epochs=1000", "--set=log_every=5",
            f"--set=abd.hidden={args.hidden}", f"--set=moglow.hidden={args.hidden}",
            f"--set=moglow.steps={args.flow_steps}", f"--set=discriminator.channels={args.disc_channels}"]


def train_one(work: Path, variant: str, args: argparse.Namespace, steps: int) -> Path:
    """Train ``variant`` to ``steps`` optimiser steps in resumable chunks; time.json sums wall and CPU seconds."""
    run = work / "runs" / variant
    final = run / f"{variant}.safetensors"
    timing_path = run / "time.json"
    timing = json.loads(timing_path.read_text()) if timing_path.is_file() else {"wall_s": 0.0, "cpu_s": 0.0,
                                                                                 "steps": 0}
    extra = [f"--set=vae_checkpoint={work / 'runs' / 'vae' / 'vae.safetensors'}"] if variant == "sdt-vae" else []
    if variant == "moglow" and args.moglow_grad_clip:  # the flow's recipe: clipped, as Glow-type flows are trained
        extra.append(f"--set=optim.grad_clip={args.moglow_grad_clip}")
    while timing["steps"] < steps:
        target = min(timing["steps"] + args.chunk, steps)
        t0 = time.perf_counter()
        if (run / "checkpoints" / "last.json").is_file():
            last = json.loads((run / "checkpoints" / "last.json").read_text())["step"]
            if last >= target:
                timing["steps"] = last
                continue
            cpu = sdt("train", "--resume", str(run), f"--set=max_steps={target}", "-q")
        else:
            cpu = sdt("train", f"--set=variant={variant}", f"--set=out_dir={run}", f"--set=max_steps={target}",
                      "-q", *_common(work, args), *extra)
        timing = {"wall_s": timing["wall_s"] + time.perf_counter() - t0, "cpu_s": timing["cpu_s"] + cpu,
                  "steps": target}
        timing_path.write_text(json.dumps(timing))
    return final


def train_all(work: Path, args: argparse.Namespace) -> None:
    """Every run, ``--jobs`` at a time, the longest first; template-VAE waits for the pose VAE it reads."""
    chains = [["moglow"], ["s2g", "none", "bp"], ["vae", "sdt-vae", "abd"]]
    if args.only:  # a subset (the pose VAE stays in, at its own budget: template-VAE reads it)
        chains = [[v for v in chain if v in args.only or v == "vae"] for chain in chains]

    def run_chain(chain: list[str]) -> None:
        for variant in chain:
            train_one(work, variant, args, args.vae_steps if variant == "vae" else args.steps)

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for future in [pool.submit(run_chain, chain) for chain in chains]:
            future.result()


def _speech(seconds: float, folder: Path) -> Path:
    import numpy as np
    import soundfile as sf

    from sdt_core.audio.decode import load_audio
    from sdt_core.data import DEMO_SPEECH

    demo = load_audio(DEMO_SPEECH)
    n = int(seconds * 16000)
    path = folder / f"speech_{seconds:g}s.wav"
    sf.write(path, np.tile(demo, n // demo.size + 1)[:n], 16000, subtype="PCM_16")
    return path


def generation_speed(model_files: dict[str, Path], seconds: float) -> dict[str, dict[str, float | str]]:
    """Realtime factor of the whole generation (decode, features, network, windows) on ``seconds`` of speech.

    A model whose take ``sdt generate`` refuses (keypoints far outside the speaker, ``check_generated``) is timed up
    to the refusal, which comes after the whole take is generated, and its row says why it was refused."""
    from sdt_core.errors import KeypointError
    from sdt_core.formats.checkpoint import load_model
    from sdt_core.inference.generate_file import generate_take
    from sdt_core.models.sdt import SDTModel

    def timed(model: SDTModel, speech: Path) -> tuple[float, str]:
        t = time.perf_counter()
        try:
            generate_take(model, speech, seed=0)
        except KeypointError as exc:
            return time.perf_counter() - t, str(exc)
        return time.perf_counter() - t, ""

    out: dict[str, dict[str, float | str]] = {}
    with tempfile.TemporaryDirectory(prefix="sdt-baselines-") as tmp:
        speech, warm = _speech(seconds, Path(tmp)), _speech(5, Path(tmp))
        for name, path in model_files.items():
            model = load_model(path)
            timed(model, warm)  # warm-up (and librosa's first import for abd)
            runs = [timed(model, speech) for _ in range(2)]
            best, refused = min(runs)
            out[name] = {"seconds": best, "realtime_factor": seconds / best}
            if refused:
                out[name]["refused"] = refused
            print(f"{name}: {seconds:g} s of speech in {best:.2f} s{' (refused: ' + refused + ')' if refused else ''}",
                  flush=True)
    return out


def parameter_counts(model_files: dict[str, Path]) -> dict[str, dict[str, int]]:
    """Parameters used in generation, and the training-only ones (Speech2Gesture's discriminator)."""
    from sdt_core.formats.checkpoint import load_model

    counts = {}
    for name, path in model_files.items():
        model = load_model(path)
        total = sum(p.numel() for p in model.parameters())
        disc = sum(p.numel() for p in model.discriminator.parameters()) if hasattr(model, "discriminator") else 0
        counts[name] = {"generation": total - disc, "training_only": disc}
    return counts


def _finished(work: Path, variant: str, steps: int) -> bool:
    timing = work / "runs" / variant / "time.json"
    return timing.is_file() and json.loads(timing.read_text())["steps"] >= steps


def report(work: Path, args: argparse.Namespace) -> dict:
    """The table for every model that reached the budget (the others are listed as missing)."""
    done = [v for v in MODELS if _finished(work, v, args.steps)]
    if not done or not _finished(work, "vae", args.vae_steps):
        raise SystemExit(f"nothing to report yet in {work}: no model (or no pose VAE) reached its budget")
    files = {v: work / "runs" / v / f"{v}.safetensors" for v in done}
    vae = work / "runs" / "vae" / "vae.safetensors"
    results = work / "eval" / "results.json"
    kept = results.is_file() and results.stat().st_mtime > max(f.stat().st_mtime for f in (*files.values(), vae)) \
        and {r["model"] for r in json.loads(results.read_text())} == set(done)
    if not kept:  # the evaluation of these very files is kept, so that a report can be redone without it
        sdt("evaluate", *(str(files[v]) for v in done), "--data", str(work / "data"), "--speaker", "benchmark",
            "--vae", str(vae), "--out", str(work / "eval"), "--seed", str(args.seed))
    rows = json.loads(results.read_text())
    timing = {v: json.loads((work / "runs" / v / "time.json").read_text()) for v in (*done, "vae")}
    result = {"steps": args.steps, "batch_size": 32, "channels": args.channels, "hidden": args.hidden,
              "discriminator": args.disc_channels, "vae_steps": args.vae_steps,
              "flow_steps": args.flow_steps, "lr": args.lr, "seed": args.seed,
              "threads": os.environ.get("OMP_NUM_THREADS", "default"), "cpus": os.cpu_count(),
              "load_average": os.getloadavg(), "evaluation": rows, "training": timing,
              "parameters": parameter_counts(files), "speed": generation_speed(files, args.seconds)}
    result["final_train_loss"] = {v: _last_losses(work / "runs" / v) for v in done}
    result["missing"] = [v for v in MODELS if v not in done]
    (work / "report.json").write_text(json.dumps(result, indent=2))
    print(format_table(result))
    return result


def _last_losses(run: Path) -> dict[str, float]:
    records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    steps = [r for r in records if "loss" in r]
    tail = steps[-4:]
    return {k: statistics.mean(r[k] for r in tail) for k in tail[-1] if k not in ("step", "epoch")}


def format_table(result: dict) -> str:
    rows = {r["model"]: r for r in result["evaluation"]}
    head = "| model | L2 ↓ | E_lip ↓ | FTD ↓ | parameters | training (CPU min / wall min) | realtime factor (60 s) |"
    lines = [head, "|---|---:|---:|---:|---:|---:|---:|"]
    for v in (v for v in MODELS if v in rows):
        r, p, t, s = rows[v], result["parameters"][v], result["training"][v], result["speed"][v]
        params = f"{p['generation'] / 1e6:.2f} M" + (f" (+{p['training_only'] / 1e6:.2f} M D)" if p["training_only"]
                                                     else "")
        lines.append(f"| {LABELS[v]} (`{v}`) | {r['L2']:.2f} | {r['E_lip']:.4f} | {r['FTD']:.2f} | {params} | "
                     f"{t['cpu_s'] / 60:.1f} / {t['wall_s'] / 60:.1f} | {s['realtime_factor']:.1f}"
                     f"{' (take refused)' if 'refused' in s else ''} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("work", type=Path)
    parser.add_argument("--steps", type=int, default=100, help="optimiser steps of batch 32 for every model")
    parser.add_argument("--vae-steps", type=int, default=200, help="optimiser steps of the pose VAE")
    parser.add_argument("--chunk", type=int, default=50, help="steps per resumable chunk")
    # a quarter of the paper's widths (256 channels, 256/512/1024 in the discriminator, 800 LSTM units) keeps a
    # step within seconds on a shared 2-core CPU; the depths (layers, K = 12 flow steps) stay the paper's
    parser.add_argument("--channels", type=int, default=64, help="width of the conv models (SDT, S2G)")
    parser.add_argument("--disc-channels", default="64,128,256", help="Speech2Gesture's discriminator widths")
    parser.add_argument("--hidden", type=int, default=200, help="LSTM units of ABD and MoGlow")
    parser.add_argument("--flow-steps", type=int, default=12, help="MoGlow's K")
    parser.add_argument("--moglow-grad-clip", type=float, default=1.0,
                        help="MoGlow's bound on the gradient's global norm (optim.grad_clip; 0: off). Unclipped, "
                        "its NLL diverged after ~140 steps at lr 3e-4; its first steps' norms are 0.35-1.6")
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stride", type=int, default=5, help="frames between clip starts (the reference's 5)")
    parser.add_argument("--reader-step", type=int, default=3, help="use every N-th reader of the fixtures")
    parser.add_argument("--jobs", type=int, default=3, help="trainings at once (single-threaded ones, with "
                        "OMP_NUM_THREADS=1, use a shared machine best)")
    parser.add_argument("--seconds", type=float, default=60.0, help="speech length of the speed test")
    parser.add_argument("--stage", choices=("all", "data", "train", "report"), default="all")
    parser.add_argument("--only", nargs="+", choices=MODELS, help="train only these models (the report lists the "
                        "others that have not reached --steps as missing)")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    if args.stage in ("all", "data", "train"):
        build_data(args.work, args.stride, args.reader_step)
    if args.stage in ("all", "train"):
        train_all(args.work, args)
    if args.stage in ("all", "report"):
        report(args.work, args)


if __name__ == "__main__":
    main()
