"""Where a model's motion falls short on unseen speech (docs/motion_training.md, round 9).

    python experiments/motion_probes.py MODEL.safetensors WORK [--probes NAME ...]

WORK is ``experiments/motion_training.py``'s folder (``raw_main``, ``raw_heldout``, ``data``). Each probe
changes one thing about the takes of :func:`sdt_core.evaluation.unseen.measure_unseen` (three template seeds) and
prints the within-4 s wrist std and the speed (% of the shoulder width), so that a shortfall can be put on the
model or on the speech:

* ``windows``: generation windows of 360 (the default), 96 and 64 frames (espeak-ng; two held-out readers);
* ``level``: the espeak-ng sentences as synthesised, level-matched like the training speech, at half and double;
* ``voice``: espeak-ng voices en-us, en-us+f3, en-gb, en-us+m7; ``pitch``: the first minute of two held-out
  readers shifted by -3, +3, +6 semitones (librosa);
* ``context``: 0, 1 and 2 s of silence around each espeak-ng sentence, the take cropped back to the speech;
* ``length``: the four espeak-ng sentences one by one and joined into one 24 s file (0.5 s pauses);
* ``speaker``: the benchmark speaker itself (speaker v2, three seeds) on the same espeak-ng and held-out speech,
  measured the same way, against the model; and the model on four training readers' recordings;
* ``path``: the range (p5-p95) of the right wrist's height and sideways place over each espeak-ng sentence, in %
  of the shoulder width below and beside the neck, for the model (template seed 0) and the speaker (seed 0);
* ``changes``: what a style that changes within a take would add: each espeak-ng take alternates between the takes
  of two templates (seeds s and s + 100) every 45 or 60 frames, cross-faded over 15 frames (an estimate from whole
  takes, not a model whose template changes);
* ``parts``: on 256 training clips, the ratio of generated to real per-coordinate std (interior, 8 frames off each
  end, the dataset's normalised space) for the body, face and each hand, and for the wrists and elbows, with each
  clip's own template row, a random row, and the zero template.
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf
import torch

import sdt_core.evaluation.unseen as unseen
from sdt_core.audio.decode import load_audio
from sdt_core.evaluation.motion import motion_stats, shoulder_width
from sdt_core.formats.checkpoint import load_model
from sdt_core.inference import generate_file
from sdt_core.inference.window_plan import WindowConfig
from sdt_core.keypoints import (
    FACE_OFFSET,
    L_ELBOW,
    L_WRIST,
    LEFT_HAND_OFFSET,
    NUM_POINTS,
    R_ELBOW,
    R_WRIST,
    RIGHT_HAND_OFFSET,
    from_openpose137,
)
from sdt_core.models.sdt import SDTModel

SEEDS = (0, 1, 2)


@dataclass(frozen=True)
class Speech:
    """What the probes speak: espeak-ng sentences, the held-out readers' recordings, a scratch folder, WORK."""

    espeak: list[Path]
    held: list[Path]
    tmp: Path
    work: Path


PROBES = ("windows", "level", "voice", "pitch", "context", "length", "speaker", "path", "changes", "parts")


def _line(label: str, std: float, speed: float) -> None:
    print(f"  {label:<50} wrist std {std:5.2f} %   speed {speed:4.2f} %/frame", flush=True)


def _measure(model: SDTModel, files: Sequence[Path], label: str, windows: WindowConfig | None = None) -> None:
    f = unseen.measure_unseen(model, files, SEEDS, windows=windows)
    _line(label, f.window_std_pct, f.speed_pct)


def _speaker_take(audio_path: Path, seed: int) -> np.ndarray:
    """The benchmark speaker (speaker v2) on this speech: neck-relative ``(T, 121, 2)`` points."""
    from sdt_core.synthetic.speaker import synthesize_speaker

    pose = synthesize_speaker(load_audio(audio_path), seed).pose
    return from_openpose137(pose.transpose(0, 2, 1)).astype(np.float64)


def _write(path: Path, audio: np.ndarray) -> Path:
    sf.write(path, np.asarray(audio, np.float32), 16000)
    return path


def windows(model: SDTModel, sp: Speech) -> None:
    for window, overlap in ((360, 30), (96, 24), (64, 16)):
        cfg = WindowConfig(window=window, overlap=overlap)
        _measure(model, sp.espeak, f"espeak-ng, {window}-frame windows", cfg)
        _measure(model, sp.held[:2], f"two held-out readers, {window}-frame windows", cfg)


def level(model: SDTModel, sp: Speech) -> None:
    from sdt_core.synthetic.build import _level_match

    changes: dict[str, Callable[[np.ndarray], np.ndarray]] = {
        "as synthesised": lambda x: x, "level-matched": _level_match, "half": lambda x: 0.5 * x,
        "double": lambda x: np.clip(2.0 * x, -1.0, 1.0)}
    for name, change in changes.items():
        files = [_write(sp.tmp / f"level_{name[:4]}_{i}.wav", change(load_audio(f))) for i, f in enumerate(sp.espeak)]
        _measure(model, files, f"espeak-ng, {name}")


def voice(model: SDTModel, sp: Speech) -> None:
    for v in ("en-us", "en-us+f3", "en-gb", "en-us+m7"):
        _measure(model, unseen.espeak_sentences(sp.tmp / v.replace("+", "_"), voice=v), f"espeak-ng voice {v}")


def pitch(model: SDTModel, sp: Speech) -> None:
    import librosa

    minute = [load_audio(f)[: 16000 * 60].astype(np.float32) for f in sp.held[:2]]
    for steps in (0, -3, 3, 6):
        files = [_write(sp.tmp / f"pitch{steps}_{i}.wav",
                        a if steps == 0 else librosa.effects.pitch_shift(a, sr=16000, n_steps=steps))
                 for i, a in enumerate(minute)]
        _measure(model, files, f"two held-out readers' first minute, {steps:+d} semitones")


def context(model: SDTModel, sp: Speech) -> None:
    for pad in (0.0, 1.0, 2.0):
        takes = []
        for f in sp.espeak:
            audio = load_audio(f)
            n, first, frames = int(pad * 16000), round(pad * 15), len(audio) * 15 // 16000
            padded = _write(sp.tmp / f"pad{pad}_{f.name}", np.concatenate([np.zeros(n), audio, np.zeros(n)]))
            takes += [generate_file.generate_take(model, padded, seed=s).keypoints.astype(np.float64)
                      [first:first + frames] for s in SEEDS]
        stats = motion_stats(takes)
        _line(f"espeak-ng, {pad:g} s of silence around", 100 * stats.window_std, 100 * stats.speed)


def length(model: SDTModel, sp: Speech) -> None:
    _measure(model, sp.espeak, "espeak-ng, one take per sentence")
    joined = np.concatenate([np.concatenate([load_audio(f), np.zeros(8000)]) for f in sp.espeak])
    _measure(model, [_write(sp.tmp / "joined.wav", joined)], "espeak-ng, the four sentences as one take")


def speaker(model: SDTModel, sp: Speech) -> None:
    for name, files in (("espeak-ng", sp.espeak), ("held-out readers", sp.held)):
        takes = [_speaker_take(f, s) for f in files for s in SEEDS]
        stats = motion_stats(takes)
        _line(f"{name}: the benchmark speaker", 100 * stats.window_std, 100 * stats.speed)
        _measure(model, files, f"{name}: the model")
    _measure(model, sorted((sp.work / "raw_main").glob("*.wav"))[:4], "four training readers: the model")


def path(model: SDTModel, sp: Speech) -> None:
    for k, f in enumerate(sp.espeak):
        model_take = generate_file.generate_take(model, f, seed=0).keypoints.astype(np.float64)
        real = _speaker_take(f, 0)
        parts = []
        for name, take in (("model", model_take), ("speaker", real)):
            wrist = 100 * take[:, R_WRIST] / shoulder_width([take])
            (x5, y5), (x95, y95) = np.percentile(wrist, 5, axis=0), np.percentile(wrist, 95, axis=0)
            parts.append(f"{name} height {y5:.0f}-{y95:.0f}, side {x5:.0f}-{x95:.0f}")
        print(f"  sentence {k}: " + "; ".join(parts), flush=True)


def changes(model: SDTModel, sp: Speech) -> None:
    from scipy.ndimage import uniform_filter1d

    pairs = []  # each file and seed: the takes of templates s and s + 100, generated once for every interval
    for f in sp.espeak:
        for s in SEEDS:
            a, b = (generate_file.generate_take(model, f, seed=t).keypoints.astype(np.float64) for t in (s, s + 100))
            n = min(len(a), len(b))
            pairs.append((a[:n], b[:n]))
    for every in (0, 60, 45):
        takes = []
        for a, b in pairs:
            if not every:
                takes.append(a)
                continue
            w = uniform_filter1d(((np.arange(len(a)) // every) % 2).astype(np.float64), 15, mode="nearest")
            takes.append((1 - w)[:, None, None] * a + w[:, None, None] * b)
        stats = motion_stats(takes)
        label = f"espeak-ng, the template changing every {every} frames" if every else "espeak-ng, one template"
        _line(label, 100 * stats.window_std, 100 * stats.speed)


@torch.no_grad()
def parts(model: SDTModel, sp: Speech, clips: int = 256) -> None:
    from sdt_core.dataset.torch_data import ClipDataset
    from sdt_core.evaluation.report import CLIP_FRAMES

    train = ClipDataset(sp.work / "data", "benchmark", "train")
    rows = list(range(0, len(train), max(1, len(train) // clips)))[:clips]
    table = model.template_table()
    g = torch.Generator().manual_seed(0)
    groups = {"body": range(0, FACE_OFFSET), "face": range(FACE_OFFSET, LEFT_HAND_OFFSET),
              "left hand": range(LEFT_HAND_OFFSET, RIGHT_HAND_OFFSET),
              "right hand": range(RIGHT_HAND_OFFSET, NUM_POINTS), "wrists": (R_WRIST, L_WRIST),
              "elbows": (R_ELBOW, L_ELBOW)}
    for mode in ("own row", "random row", "zero"):
        pred, real = [], []
        for start in range(0, len(rows), 32):
            idx = rows[start:start + 32]
            items = [train[i] for i in idx]
            if mode == "own row":
                template = table[idx]
            elif mode == "random row":
                template = table[torch.randint(len(table), (len(idx),), generator=g)]
            else:
                template = torch.zeros(len(idx), table.shape[1])
            audio = torch.stack([it["audio"] for it in items])
            pred.append(model.require_generator()(model.mel(audio), template, num_frames=CLIP_FRAMES))
            real.append(torch.stack([it["poses"] for it in items]))
        p_std, r_std = torch.cat(pred)[:, 8:-8].std(dim=1), torch.cat(real)[:, 8:-8].std(dim=1)  # (N, 2, 121)
        ratios = "  ".join(f"{name} {float(p_std[..., list(ix)].mean() / r_std[..., list(ix)].mean()):.2f}"
                           for name, ix in groups.items())
        print(f"  training clips, {mode:<10}: std ratio {ratios}", flush=True)


PROBE_FUNCTIONS: dict[str, Callable[[SDTModel, Speech], None]] = {
    "windows": windows, "level": level, "voice": voice, "pitch": pitch, "context": context, "length": length,
    "speaker": speaker, "path": path, "changes": changes, "parts": parts}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("model", type=Path)
    parser.add_argument("work", type=Path)
    parser.add_argument("--probes", nargs="+", choices=PROBES, default=list(PROBES))
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = load_model(args.model)
    model.eval()
    held = sorted((args.work / "raw_heldout").glob("*.wav"))
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        sp = Speech(unseen.espeak_sentences(tmp / "espeak"), held, tmp, args.work)
        for name in args.probes:
            print(f"{name}:", flush=True)
            PROBE_FUNCTIONS[name](model, sp)


if __name__ == "__main__":
    main()
