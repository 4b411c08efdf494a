"""Training that keeps the motion (issue 12): variants side by side on benchmark speaker v2, the same data and budget.

    python experiments/motion_training.py WORK --fixtures ../shared/fixtures [--stage all|data|train|report]
                                          [--only NAME ...] [--slot 0|1 --slots 2]

Steps, each skipped when its output exists, so a stopped run continues where it stopped (an interrupted training
resumes from its last checkpoint with ``sdt train --resume``, bit-identically):

1. build the benchmark from every LibriSpeech fixture with speaker v2, the four readers of ``paper_claims.py``
   held out entirely (seed 1 for them, seed 0 for the rest), and prepare both (clips every 10 frames);
2. train the pose VAE (the FTD features, shipped as ``benchmark_vae.safetensors``);
3. train every variant of :data:`VARIANTS` (template-BP, Adam 3e-4 held constant, batch 32) for its number of
   optimiser steps, the width-64 ones fine-tuning the version-1 default model (``WORK/init_v1_default.safetensors``,
   a copy of the model this experiment replaces), the frozen ones on the cached output of that model's audio
   encoder (``freeze_audio``, one cache shared by them); a variant that continues another (``from_run``) copies
   that run's folder at its end and resumes it to more steps, so "longer" is exactly the same run trained on;
4. evaluate each on the held-out readers (both splits; the dev split too with ``--with-dev``) with every measure
   of ``sdt evaluate``; write ``WORK/motion_report.json`` and ``WORK/motion_runs.md`` (the table of
   ``docs/motion_training.md``) and apply the selection rule of ``docs/training.md``.

Training wall times are measured around each ``sdt train`` call (summed over resumes) and stored in
``runs/NAME/timing.json``; the machine is shared, so they are indicative, while the step counts are exact. Each
training process uses one thread (``OMP_NUM_THREADS=1``: on an oversubscribed machine two threads per process ran
2x slower per step); ``--slot K --slots N`` trains every N-th variant, so N processes can share the work.
Long runs: start it under ``nice -n 10`` in the background with its output in a log file.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

HELD_OUT = ("533", "3080", "2609", "3005")  # the held-out readers of experiments/paper_claims.py
STRIDE = 10
STEPS = 200  # the common budget of optimiser steps (batch 32: 1.5 epochs of the 4,146 training clips)
# Width-64 variants start from the version-1 default model (the same architecture and 4,146-row template table:
# the same clips of the same speech, the speaker changed), so that the short budget goes into the new motion.
INIT = "init_v1_default.safetensors"
EPOCHS = 40  # far beyond STEPS, so that the learning rate stays constant and a run can be continued exactly
BASE = ("--set=variant=bp", "--set=optim.lr=0.0003", f"--set=optim.milestones={EPOCHS}", "--set=log_every=10",
        "--set=batch_size=32", f"--set=epochs={EPOCHS}", "--set=validate_every=1000")


@dataclass(frozen=True)
class Variant:
    """A training recipe: width, optimiser steps, loss overrides (``--set`` pairs), whether the audio encoder stays
    frozen (trained on cached features), and optionally the run it continues (same recipe, more steps)."""

    name: str
    channels: int
    steps: int
    sets: tuple[str, ...] = ()
    note: str = ""
    from_run: str = ""
    frozen: bool = False
    vae: bool = False  # template-VAE (sdt-vae): the templates are the pose VAE's codes of the clips (runs/vae)
    init_run: str = ""  # start from this finished run's model instead of the version-1 default (fine-tuning it)


VEL = ("loss.velocity=1.0", "loss.acceleration=1.0")
SPEED = ("loss.motion_std=1.0", "loss.motion_speed=1.0", "loss.motion_accel=1.0")
FROZEN_STEPS = 300  # the budget of the frozen-encoder variants (2.3 epochs; a step costs about 1/15 of a full one)
LONG_STEPS = 4 * FROZEN_STEPS  # the third round's budget
FEATURES = "features_v1_encoder.pt"  # the v1 default's audio-encoder output per training clip, shared by them
# The variants run in this session (the machine's one free core allowed three; see docs/motion_training.md).
VARIANTS: tuple[Variant, ...] = (
    Variant("l1-frozen", 64, FROZEN_STEPS, note="L1 + template KL (the old default's losses)", frozen=True),
    Variant("vel-frozen", 64, FROZEN_STEPS, VEL, "+ velocity and acceleration L1", frozen=True),
    Variant("std-vel-frozen", 64, FROZEN_STEPS, (*VEL, "loss.motion_std=1.0"),
            "+ velocity, acceleration and per-clip motion-std matching", frozen=True),
    # Second round (the first left the speed at half the real one): match how fast and how sharply each clip
    # moves (mean |velocity|, mean |acceleration| per coordinate) beside its std, with and without the velocity
    # and acceleration L1 that damp a take whose timing is uncertain.
    Variant("std-speed-frozen", 64, FROZEN_STEPS, SPEED, "+ per-clip motion std, speed and acceleration matching",
            frozen=True),
    Variant("std-speed-vel-frozen", 64, FROZEN_STEPS, (*VEL, *SPEED),
            "+ velocity and acceleration L1, and per-clip motion std, speed and acceleration matching", frozen=True),
    # Third round: std-speed-frozen reached the speed but its templates barely differ (each table row is seen about
    # twice in 300 steps): 4x the steps, the template table at 10x or 30x the learning rate (the reference's
    # LR_SCALING idea), and a heavier std term in the second.
    Variant("std-speed-tpl10-long", 64, LONG_STEPS, (*SPEED, "optim.template_lr_scale=10"),
            "std-speed-frozen's losses, 4x the steps, template table at 10x the learning rate", frozen=True),
    Variant("std2-speed-tpl30-long", 64, LONG_STEPS,
            ("loss.motion_std=2.0", "loss.motion_speed=1.0", "loss.motion_accel=1.0", "optim.template_lr_scale=30"),
            "motion std at weight 2, speed and acceleration matching, 4x the steps, template table at 30x",
            frozen=True),
    # Fourth round: the third's templates still barely mattered, since a table row is seen about 9 times in 1,200
    # steps and Adam moves it about the learning rate per visit: a 300x table learning rate, or the paper's
    # template-VAE, whose templates are the pose VAE's codes of each clip and so carry its look from the start.
    Variant("std-speed-tpl300-long", 64, LONG_STEPS, (*SPEED, "optim.template_lr_scale=300"),
            "std-speed-frozen's losses, 4x the steps, template table at 300x the learning rate", frozen=True),
    Variant("vae-std-speed-long", 64, LONG_STEPS, SPEED,
            "template-VAE (the pose VAE's codes), std-speed-frozen's losses, 4x the steps", frozen=True, vae=True),
    Variant("vae-std-speed-lr1e3", 64, LONG_STEPS, (*SPEED, "optim.lr=0.001"),
            "vae-std-speed-long at 3.3x the learning rate (1e-3), so that the start's template pathway moves",
            frozen=True, vae=True),
    # Fifth round (a quieter machine): Speech2Gesture's adversarial motion discriminator (LSGAN on frame
    # differences, weight 0.1) beside the motion matching terms, on the template-VAE run's recipe.
    # Its step costs about 8x a plain frozen step (the discriminator's own forward and backward), so it ran for
    # three epochs (390 steps): compare it with vae-std-speed-long's checkpoint at the same step.
    Variant("vae-std-speed-gan", 64, 390, (*SPEED, "loss.motion_gan=0.1"),
            "vae-std-speed-long's recipe + Speech2Gesture's motion discriminator (LSGAN, weight 0.1), 390 steps",
            frozen=True, vae=True),
    # vae-std-speed-long reached the speed on espeak-ng speech but not on the held-out readers (0.84 of their
    # ground truth): the matching terms at 3x their weight, or the L1 that pulls towards the mean at half.
    Variant("vae-std3-speed3-long", 64, LONG_STEPS,
            ("loss.motion_std=3.0", "loss.motion_speed=3.0", "loss.motion_accel=1.0"),
            "template-VAE, motion std and speed matching at weight 3, acceleration 1, 4x the steps",
            frozen=True, vae=True),
    Variant("vae-std-speed-l1half-long", 64, LONG_STEPS, (*SPEED, "loss.l1=0.5"),
            "vae-std-speed-long with the L1 at half its weight", frozen=True, vae=True),
    # Sixth round. A 64-frame clip generated on its own starts with a swing of its wrists (the first 3 frames move
    # 10-15x the clip's mean speed): the motion terms were met largely by it, so a whole take, generated in long
    # windows, moved 0.6x the ground truth although the clip evaluation said 0.93x. The terms on the clip's
    # interior only (8 frames off each end):
    Variant("vae-std-speed-m8-long", 64, LONG_STEPS, (*SPEED, "loss.motion_margin=8"),
            "vae-std-speed-long with the motion terms on each clip's interior (8 frames off each end)",
            frozen=True, vae=True),
    Variant("vae-std-speed-m8-lr1e3", 64, LONG_STEPS, (*SPEED, "loss.motion_margin=8", "optim.lr=0.001"),
            "vae-std-speed-lr1e3 with the motion terms on each clip's interior", frozen=True, vae=True),
    Variant("vae-std3-speed3-m8-long", 64, LONG_STEPS,
            ("loss.motion_std=3.0", "loss.motion_speed=3.0", "loss.motion_accel=1.0", "loss.motion_margin=8"),
            "vae-std3-speed3-long with the motion terms on each clip's interior", frozen=True, vae=True),
    Variant("vae-std5-speed5-m8-long", 64, LONG_STEPS,
            ("loss.motion_std=5.0", "loss.motion_speed=5.0", "loss.motion_accel=1.0", "loss.motion_margin=8"),
            "template-VAE, interior motion std and speed matching at weight 5, acceleration 1", frozen=True,
            vae=True),
    # Seventh round. vae-std-speed-m8-long moved, but its limbs did not keep their length: its 2-D forearms
    # ranged 0.37-0.69 shoulder widths (p10-p98) where the speaker's are a constant 0.45, and the lift read the
    # short ones as forearms pointing at the camera (low hands 30-45 cm in front on the A-pose rig). The same run
    # with the limb-length term at two weights:
    Variant("vae-std-speed-m8-limb5", 64, LONG_STEPS, (*SPEED, "loss.motion_margin=8", "loss.limb_length=5.0"),
            "vae-std-speed-m8-long + the limb lengths held to the real clip's (L1, weight 5)", frozen=True,
            vae=True),
    Variant("vae-std-speed-m8-limb20", 64, LONG_STEPS, (*SPEED, "loss.motion_margin=8", "loss.limb_length=20.0"),
            "vae-std-speed-m8-long + the limb lengths held to the real clip's (L1, weight 20)", frozen=True,
            vae=True),
    # Eighth round, from the shipped vae-std-speed-m8-limb5 (its std ratio 0.83 and template gap 5-6 % short of
    # the targets): twice the steps (the same run continued), and the learning rate at 1e-3 (which doubled the
    # gap of the m8 recipe).
    Variant("vae-std-speed-m8-limb5-x2", 64, 2 * LONG_STEPS, (*SPEED, "loss.motion_margin=8", "loss.limb_length=5.0"),
            "vae-std-speed-m8-limb5 continued to twice the steps", frozen=True, vae=True,
            from_run="vae-std-speed-m8-limb5"),
    Variant("vae-std-speed-m8-limb5-lr1e3", 64, LONG_STEPS,
            (*SPEED, "loss.motion_margin=8", "loss.limb_length=5.0", "optim.lr=0.001"),
            "vae-std-speed-m8-limb5 at 3.3x the learning rate (1e-3)", frozen=True, vae=True),
    # Ninth round: the shipped -x2 continued to twice its steps again (the "longer" point at 4,800 steps).
    Variant("vae-std-speed-m8-limb5-x4", 64, 4 * LONG_STEPS, (*SPEED, "loss.motion_margin=8", "loss.limb_length=5.0"),
            "vae-std-speed-m8-limb5-x2 continued to twice its steps", frozen=True, vae=True,
            from_run="vae-std-speed-m8-limb5-x2"),
    # The motion terms per coordinate gave the body's 9 points 7 % of their weight (the face 58 %), and the
    # shipped -x2 kept 0.65 of the wrists' std on its own training clips (the face 0.82): the same recipe with
    # the terms averaged by part, from -x2, 1,200 steps; and with the std and speed terms at weight 2.
    Variant("vae-std-speed-m8-limb5-x2-parts", 64, LONG_STEPS,
            (*SPEED, "loss.motion_margin=8", "loss.limb_length=5.0", "loss.motion_by_part=true"),
            "vae-std-speed-m8-limb5-x2 fine-tuned with the motion terms averaged by part, 1,200 steps", frozen=True,
            vae=True, init_run="vae-std-speed-m8-limb5-x2"),
    Variant("vae-std2-speed2-m8-limb5-x2-parts", 64, LONG_STEPS,
            ("loss.motion_std=2.0", "loss.motion_speed=2.0", "loss.motion_accel=1.0", "loss.motion_margin=8",
             "loss.limb_length=5.0", "loss.motion_by_part=true"),
            "-x2-parts with the std and speed terms at weight 2", frozen=True, vae=True,
            init_run="vae-std-speed-m8-limb5-x2"),
    Variant("vae-std2-speed2-m8-limb5-x2-parts-long", 64, 2 * LONG_STEPS,
            ("loss.motion_std=2.0", "loss.motion_speed=2.0", "loss.motion_accel=1.0", "loss.motion_margin=8",
             "loss.limb_length=5.0", "loss.motion_by_part=true"),
            "vae-std2-speed2-m8-limb5-x2-parts continued to twice its steps", frozen=True, vae=True,
            from_run="vae-std2-speed2-m8-limb5-x2-parts"),
    Variant("vae-std3-speed3-m8-limb5-x2-parts", 64, LONG_STEPS,
            ("loss.motion_std=3.0", "loss.motion_speed=3.0", "loss.motion_accel=1.0", "loss.motion_margin=8",
             "loss.limb_length=5.0", "loss.motion_by_part=true"),
            "-x2-parts with the std and speed terms at weight 3", frozen=True, vae=True,
            init_run="vae-std-speed-m8-limb5-x2"),
    # The shipped -x2 with every weight trained (its audio encoder is version 1's, frozen), 400 steps.
    Variant("vae-std-speed-m8-limb5-x2-unfrozen", 64, 400,
            (*SPEED, "loss.motion_margin=8", "loss.limb_length=5.0"),
            "vae-std-speed-m8-limb5-x2 fine-tuned with the audio encoder trained too, 400 steps", vae=True,
            init_run="vae-std-speed-m8-limb5-x2"),
    # Every weight trained: the v1 encoder learned the version-1 speaker's timing, which moved little.
    Variant("vae-std-speed-unfrozen", 64, 600, SPEED,
            "template-VAE, std-speed-frozen's losses, the audio encoder trained too, 600 steps", vae=True),
)
# The full comparison the issue asks for (every encoder weight trained); too slow for a shared 2-core machine
# (about 5 s of CPU per step), kept for a machine that has the time: --only NAME runs any of them.
FULL_VARIANTS: tuple[Variant, ...] = (
    Variant("l1-w64", 64, STEPS, note="L1 + template KL (the old default's losses)"),
    Variant("vel-w64", 64, STEPS, VEL, "+ velocity and acceleration L1"),
    Variant("gan-w64", 64, STEPS, ("loss.motion_gan=0.1",), "+ Speech2Gesture's motion discriminator (LSGAN, 0.1)"),
    Variant("std-vel-gan-w64", 64, STEPS, (*VEL, "loss.motion_std=1.0", "loss.motion_gan=0.1"),
            "+ velocity, acceleration, per-clip motion-std matching and the discriminator"),
    Variant("l1-w128", 128, STEPS, note="wider: width 128, the same steps (about 3x the time), from scratch"),
    Variant("l1-w64-long", 64, 3 * STEPS, note="longer: l1-w64 continued to 3x the steps (about w128's time)",
            from_run="l1-w64"),
)
ALL_VARIANTS = VARIANTS + FULL_VARIANTS


def sdt(*args: str) -> None:
    print("+ sdt", " ".join(args), flush=True)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-m", "sdt_core", *args], check=True, env=env)


def training_readers(speech: Path) -> list[str]:
    """The LibriSpeech readers of the fixtures under ``speech`` that are not held out, in id order."""
    from sdt_core.synthetic.build import default_speech_files

    readers = sorted({Path(f).name.split("-")[0] for f in default_speech_files(speech)})
    return [r for r in readers if r not in HELD_OUT]


def build(work: Path, speech: Path) -> None:
    from sdt_core.synthetic.build import build_benchmark

    main = training_readers(speech)
    if not (work / "raw_main" / "styles.json").is_file():
        build_benchmark(work / "raw_main", seed=0, speakers=main, fixtures_root=speech, progress=True)
    if not (work / "raw_heldout" / "styles.json").is_file():
        build_benchmark(work / "raw_heldout", seed=1, speakers=list(HELD_OUT), fixtures_root=speech, progress=True)
    for raw, speaker in (("raw_main", "benchmark"), ("raw_heldout", "heldout")):
        if not (work / "data" / speaker / "stats.json").is_file():
            sdt("prepare", str(work / raw), "--root", str(work / "data"), "--speaker", speaker, "--stride",
                str(STRIDE), "--idle-clips", str(-(-65 // STRIDE)), "-q")


def _timed(run: Path, *args: str) -> None:
    start = time.perf_counter()
    sdt(*args)
    timing = run / "timing.json"
    done = json.loads(timing.read_text())["seconds"] if timing.is_file() else 0.0
    timing.write_text(json.dumps({"seconds": done + time.perf_counter() - start}))


def train_one(work: Path, name: str, sets: list[str], steps: int = 0, writes: str = "") -> Path:
    """Train (or resume) ``runs/NAME`` to its end (``steps`` optimiser steps when given); returns the model file.

    ``writes`` is the model file name the run's own config produces, when it is not NAME (a continued copy)."""
    run = work / "runs" / name
    final = run / f"{name}.safetensors"
    if final.is_file() and (not steps or _steps(run) >= steps):
        return final
    final.unlink(missing_ok=True)
    if (run / "checkpoints" / "last.json").is_file():
        more = [f"--set=max_steps={steps}"] if steps else []
        _timed(run, "train", "-q", "--resume", str(run), *more)
    else:
        run.mkdir(parents=True, exist_ok=True)
        more = [f"--set=max_steps={steps}"] if steps else []
        _timed(run, "train", "-q", f"--set=name={name}", f"--set=out_dir={run}", *sets, *more)
    if writes:
        (run / f"{writes}.safetensors").replace(final)
    return final


def train_vae(work: Path) -> Path:
    return train_one(work, "vae", ["--set=variant=vae", f"--set=data.root={work / 'data'}",
                                   "--set=data.speaker=benchmark", "--set=epochs=2", "--set=channels=64",
                                   "--set=optim.lr=0.0003", "--set=optim.milestones=1", "--set=log_every=10",
                                   "--set=validate_every=1000"])


def train_variant(work: Path, v: Variant) -> Path:
    run = work / "runs" / v.name
    if v.from_run and not run.exists():
        base = work / "runs" / v.from_run
        if not (base / f"{v.from_run}.safetensors").is_file():
            raise SystemExit(f"{v.name} continues {v.from_run}, which has not finished yet")
        shutil.copytree(base, run)  # the same run, continued in a folder of its own
        (run / f"{v.from_run}.safetensors").unlink()
    sets = [*BASE, f"--set=data.root={work / 'data'}", "--set=data.speaker=benchmark",
            f"--set=channels={v.channels}", *[f"--set={s}" for s in v.sets]]
    if v.init_run:
        start = work / "runs" / v.init_run / f"{v.init_run}.safetensors"
        if not start.is_file():
            raise SystemExit(f"{v.name} starts from {v.init_run}, which has not finished yet")
        sets.append(f"--set=init_from={start}")
    elif v.channels == 64:
        sets.append(f"--set=init_from={work / INIT}")
    if v.frozen:
        sets += ["--set=freeze_audio=true", f"--set=feature_cache={work / FEATURES}"]
    if v.vae:
        sets += ["--set=variant=sdt-vae", f"--set=vae_checkpoint={work / 'runs' / 'vae' / 'vae.safetensors'}"]
    # A continued run keeps the name of the run it started as (a continuation of a continuation too).
    writes = json.loads((run / "config.json").read_text())["name"] if v.from_run else ""
    return train_one(work, v.name, sets, v.steps, writes=writes)


def _seconds(run: Path) -> float:
    """Training wall time: timing.json, or (a run trained outside this script's timer) from config to model file."""
    timing = run / "timing.json"
    if timing.is_file():
        return json.loads(timing.read_text())["seconds"]
    models = sorted(run.glob("*.safetensors"))
    return models[0].stat().st_mtime - (run / "config.json").stat().st_mtime if models else math.nan


def _steps(run: Path) -> int:
    last = json.loads((run / "checkpoints" / "last.json").read_text())
    return int(last["step"])


def _evaluated(run: Path, model_file: Path, split: str, evaluate: Callable[[], dict]) -> dict:
    """The row of ``model_file`` on ``split``: kept in ``run/eval_SPLIT.json`` (reused while newer than the model
    file), so that separate processes can evaluate separate variants (``--stage report --only NAME``)."""
    cache = run / f"eval_{split}.json"
    if cache.is_file() and cache.stat().st_mtime > model_file.stat().st_mtime:
        return json.loads(cache.read_text())
    row = evaluate()
    cache.write_text(json.dumps(row, indent=2))
    return row


def report(work: Path, names: list[str], with_dev: bool = False) -> dict:
    """Evaluate every finished variant and the start model (the v1 default) on the held-out readers (and the dev
    split with ``with_dev``); apply the selection rule (held-out rows) to the variants."""
    from sdt_core.dataset.torch_data import ClipDataset
    from sdt_core.evaluation.report import EvalSettings, JoinedClips, evaluate_model, real_clips, reference_rows
    from sdt_core.formats.checkpoint import load_model

    data = work / "data"
    train = ClipDataset(data, "benchmark", "train")
    dev = ClipDataset(data, "benchmark", "dev", stats=train.stats)
    held = JoinedClips([ClipDataset(data, "heldout", s, stats=train.stats) for s in ("train", "dev")], train.stats)
    vae = load_model(work / "runs" / "vae" / "vae.safetensors")
    settings = EvalSettings()
    real_held = real_clips(held)
    real_dev = real_clips(dev) if with_dev else None
    out: dict = {"train_clips": len(train), "dev_clips": len(dev), "heldout_clips": len(held), "runs": {},
                 "reference": {"heldout": [r.as_dict() for r in reference_rows(real_held, settings)]}}
    if real_dev is not None:
        out["reference"]["dev"] = [r.as_dict() for r in reference_rows(real_dev, settings)]
    start = work / INIT
    out["start"] = _evaluated(work / "runs", start, "heldout_start", lambda: evaluate_model(
        load_model(start), held, vae, settings=settings, name="v1 default (start)", real=real_held).as_dict())
    by_name = {v.name: v for v in ALL_VARIANTS}
    for name in names:
        run = work / "runs" / name
        if not (run / f"{name}.safetensors").is_file():
            continue
        model_file = run / f"{name}.safetensors"
        model = load_model(model_file)
        v = by_name[name]
        out["runs"][name] = {
            "channels": v.channels, "steps": _steps(run), "seconds": _seconds(run), "from_run": v.from_run,
            "note": v.note, "sets": list(v.sets),
            "heldout": _evaluated(run, model_file, "heldout", lambda model=model, name=name: evaluate_model(
                model, held, vae, settings=settings, name=name, real=real_held).as_dict())}
        if real_dev is not None:
            out["runs"][name]["dev"] = _evaluated(run, model_file, "dev",
                                                  lambda model=model, name=name: evaluate_model(
                model, dev, vae, settings=settings, name=name, real=real_dev).as_dict())
        print(name, json.dumps(out["runs"][name]["heldout"]), flush=True)
    out["choice"] = choose(out["runs"])
    return out


def choose(runs: dict) -> dict:
    """The selection rule of docs/training.md, on the held-out rows."""
    if not runs:
        return {}
    rows = {n: r["heldout"] for n, r in runs.items()}
    best_lip = min(r["E_lip"] for r in rows.values())
    lips_ok = {n for n, r in rows.items() if r["E_lip"] <= 1.1 * best_lip}
    band = {n for n in lips_ok if all(0.85 <= rows[n][k] <= 1.15 for k in ("std_ratio", "speed_ratio"))}
    if band:
        name = min(band, key=lambda n: rows[n]["FTD"])
        why = (f"motion ratios in 0.85-1.15 and E_lip within 10 % of the best ({best_lip:.4f}); lowest FTD "
               f"({rows[name]['FTD']:.3f}) of the {len(band)} eligible")
        return {"model": name, "eligible": sorted(band), "rule_met": True, "because": why}

    def worst(n: str) -> float:
        return max(abs(math.log(rows[n][k])) for k in ("std_ratio", "speed_ratio"))

    name = min(lips_ok, key=worst)
    why = (f"no variant has both motion ratios in 0.85-1.15; among those with E_lip within 10 % of the best, "
           f"{name} has the ratios closest to 1 (std {rows[name]['std_ratio']:.2f}, speed "
           f"{rows[name]['speed_ratio']:.2f})")
    return {"model": name, "eligible": [], "rule_met": False, "because": why}


def _cell(x: float, digits: int) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def markdown(rep: dict) -> str:
    """The runs table: one line per variant on the held-out readers, the reference rows below."""
    head = ("| variant | width | steps | train time | L2 | E_lip | FTD | wrist std % | speed % | std ratio "
            "| speed ratio | BC | diversity | L1Div |")
    lines = [head, "|---|---:|---:|---:|" + "---:|" * 10]
    rows = [(name, r["channels"], r["steps"], f"{r['seconds'] / 60:.0f} min", r["heldout"])
            for name, r in rep["runs"].items()]
    if "start" in rep:
        rows.insert(0, ("*v1 default (the start)*", 64, 774, "", rep["start"]))
    for name, width, steps, took, h in rows:
        lines.append(f"| {name} | {width} | {steps} | {took} | "
                     f"{h['L2']:.2f} | {h['E_lip']:.4f} | {h['FTD']:.2f} | {h['wrist_std']:.2f} | "
                     f"{h['wrist_speed']:.2f} | {h['std_ratio']:.2f} | {h['speed_ratio']:.2f} | {h['BC']:.3f} | "
                     f"{h['diversity']:.2f} | {h['L1Div']:.2f} |")
    for ref in rep["reference"]["heldout"]:
        lines.append(f"| *{ref['model']}* | | | | | | | {_cell(ref['wrist_std'], 2)} | {_cell(ref['wrist_speed'], 2)} "
                     f"| | | {_cell(ref['BC'], 3)} | {_cell(ref['diversity'], 2)} | {_cell(ref['L1Div'], 2)} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("work", type=Path)
    parser.add_argument("--fixtures", type=Path, required=True,
                        help="folder holding speech/librispeech/ (here: ../shared/fixtures)")
    parser.add_argument("--stage", choices=("all", "data", "train", "report"), default="all")
    parser.add_argument("--only", nargs="*", help="variant names to train/report (default: all, in order)")
    parser.add_argument("--slot", type=int, default=0, help="train the variants k with k %% slots == slot")
    parser.add_argument("--slots", type=int, default=1)
    parser.add_argument("--with-dev", action="store_true", help="evaluate on the dev split too (slow)")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    names = args.only or [v.name for v in VARIANTS]
    if args.stage in ("all", "data", "train"):
        build(args.work, args.fixtures)
    if args.stage in ("all", "train"):
        if args.slot == 0:
            train_vae(args.work)
        chosen = [v for v in ALL_VARIANTS if v.name in names]
        for k, v in enumerate(chosen):
            if k % args.slots == args.slot:
                if v.from_run:  # wait for the run it continues (another slot may be training it)
                    while not (args.work / "runs" / v.from_run / f"{v.from_run}.safetensors").is_file():
                        time.sleep(60)
                train_variant(args.work, v)
    if args.stage in ("all", "report"):
        rep = report(args.work, names, args.with_dev)
        (args.work / "motion_report.json").write_text(json.dumps(rep, indent=2))
        (args.work / "motion_runs.md").write_text(markdown(rep))
        print(markdown(rep))
        print(json.dumps(rep["choice"], indent=2))


if __name__ == "__main__":
    main()
