"""Round 18 of issue 12: training on faster speech as well (docs/motion_training.md).

    python experiments/fast_speech.py WORK --stage data      # after rest_takes.py's data and data-utt stages
    python experiments/fast_speech.py WORK --stage train --only r18-uttfast-600
    python experiments/fast_speech.py WORK --stage report

On the four espeak-ng sentences the shipped model moves 0.64 of what the benchmark speaker itself moves on the
same speech (5.76 against 9.01 % wrist std, ten seeds), on the validation speech 0.78 (7.68 against 9.90): the
synthetic voice is what the model answers with less motion. Its audio encoder's output changes faster from frame
to frame on espeak-ng's sentences than on the readers' (mean |difference| 0.198 against 0.125-0.141), and
espeak-ng speaks faster than the LibriSpeech readers. This round adds the training readers' utterances **sped up
by 1.15x** (resampled, so the pitch rises too: the speed perturbation of speech recognition) to the per-utterance
data, each again a recording of its own with the benchmark speaker (seed 0) gesturing to the faster speech.

* ``data``: ``WORK/fixtures_fast`` (the LibriSpeech fixtures resampled by 1/1.15), ``raw_fast`` and speaker
  ``fast`` prepared as ``utt`` is, and speaker ``uttfast``: every clip of ``utt`` and ``fast`` (``utt``'s
  normalisation statistics, all clips for training).
* ``train``: two fine-tunes of the shipped default (``utt-900-s2``) with its own recipe, 600 steps, training seed
  3, side by side: **``r18-uttfast-600``** on ``uttfast`` and **``r18-utt-600``** on ``utt`` alone (the control:
  the same steps without the faster speech).
* ``report``: the shipped default and both runs, each drawing its takes from its own livelier third of rows (as
  ``tools/ship_default.py`` would ship it), on round 11's validation speech (ten seeds, the default take), on the
  held-out readers' clips and on the main data's dev split (``sdt evaluate``).

**The rule, written before the runs:** a run passes if on the validation speech its wrist std is at least 0.3
points above the shipped default's, with the seeds' gap >= 10 %, the share above 4 Hz <= 0.1 and the lip r >= 0.6;
on the main data's dev split its std and speed ratios are each nearer 1 than the shipped default's; and on the
held-out readers' clips its E_lip is within 10 % of the shipped default's and its FTD at most 1.1x it. Of the
passing runs, the highest validation wrist std. A pick has its card measured (espeak-ng and the held-out readers'
recordings, ten seeds) and ships if it meets every product target the shipped default meets; its figures are
reported whatever they are. The control is reported beside it, so that a gain of the faster speech can be told
from a gain of more steps.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "experiments"))

from motion_training import BASE, STRIDE, sdt, train_one, training_readers  # noqa: E402
from rest_takes import RECIPE, Yardsticks, code_table_vae, join_speakers  # noqa: E402

from sdt_core.data import DEFAULT_MODEL  # noqa: E402

SPEED = 1.15
RUNS = {"r18-uttfast-600": ("uttfast", 600), "r18-utt-600": ("utt", 600)}


def fast_fixtures(fixtures: Path, out: Path) -> Path:
    """``out`` as a fixtures root whose LibriSpeech FLACs are ``fixtures``' sped up by :data:`SPEED`."""
    import soundfile as sf
    from scipy.signal import resample_poly

    lib = fixtures / "speech" / "librispeech"
    for src in sorted(lib.rglob("*.flac")):
        dst = out / "speech" / "librispeech" / src.relative_to(lib)
        if dst.is_file():
            continue
        audio, rate = sf.read(src, dtype="float32")
        fast = resample_poly(audio, 20, 23)  # 1/1.15 as many samples at the same rate: 1.15x as fast
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_suffix(".tmp.flac")
        sf.write(tmp, np.clip(fast, -1, 1), rate, format="FLAC")
        tmp.replace(dst)
    return out


def build(work: Path, fixtures: Path) -> None:
    from sdt_core.synthetic.build import build_benchmark

    root = fast_fixtures(fixtures, work / "fixtures_fast")
    raw = work / "raw_fast"
    if not (raw / "styles.json").is_file():
        build_benchmark(raw, seed=0, speakers=training_readers(fixtures), fixtures_root=root, min_video_seconds=0.5,
                        max_video_seconds=0.5, pool_short_speakers=False, progress=True)
    data = work / "data"
    if not (data / "fast" / "stats.json").is_file():
        sdt("prepare", str(raw), "--root", str(data), "--speaker", "fast", "--stride", str(STRIDE),
            "--idle-clips", str(-(-65 // STRIDE)), "--train-fraction", "1.0", "-q")
    join_speakers(work, "uttfast", (("utt", ""), ("fast", "f_")), "utt")


def train(work: Path, name: str) -> Path:
    speaker, steps = RUNS[name]
    sets = [*BASE, *[f"--set={s}" for s in RECIPE], f"--set=data.root={work / 'data'}",
            f"--set=data.speaker={speaker}", f"--set=init_from={DEFAULT_MODEL}",
            f"--set=vae_checkpoint={code_table_vae(work, speaker)}",
            f"--set=feature_cache={work / f'features_{speaker}.pt'}", "--set=seed=3"]
    return train_one(work, name, sets, steps)


def checks(rows: dict[str, dict], name: str) -> dict[str, bool]:
    v, h, d = rows[name]["validation"], rows[name]["heldout"], rows[name]["dev"]
    s = rows["shipped"]
    return {
        "std +0.3 over shipped": v["window_std_pct"] >= s["validation"]["window_std_pct"] + 0.3,
        "gap >= 10 %": v["wrist_gap_pct"] >= 10.0,
        "above 4 Hz <= 0.1": v["high_share"] <= 0.1,
        "lip r >= 0.6": v["lip_energy_r"] >= 0.6,
        "dev std ratio nearer 1": abs(d["std_ratio"] - 1) < abs(s["dev"]["std_ratio"] - 1),
        "dev speed ratio nearer 1": abs(d["speed_ratio"] - 1) < abs(s["dev"]["speed_ratio"] - 1),
        "E_lip within 10 %": h["E_lip"] <= 1.1 * s["heldout"]["E_lip"],
        "FTD at most 1.1x": h["FTD"] <= 1.1 * s["heldout"]["FTD"],
    }


def choose(rows: dict[str, dict]) -> dict:
    table = {n: checks(rows, n) for n in RUNS if n in rows}
    passing = [n for n, t in table.items() if all(t.values())]
    pick = max(passing, key=lambda n: rows[n]["validation"]["window_std_pct"]) if passing else None
    return {"pick": pick, "passing": passing, "checks": table}


def report(work: Path) -> dict:
    import dataclasses

    from sdt_core.evaluation.draw_rows import livelier_rows
    from sdt_core.formats.checkpoint import load_model

    yard = Yardsticks(work)
    out_path = work / "fast_speech.json"
    rows: dict[str, dict] = json.loads(out_path.read_text())["rows"] if out_path.is_file() else {}
    models = {"shipped": DEFAULT_MODEL, **{n: work / "runs" / n / f"{n}.safetensors" for n in RUNS}}
    for name, path in models.items():
        if name in rows or not path.is_file():
            continue
        model = load_model(path)
        if model.config.draw_rows is None:  # as it would ship: drawing from its own livelier third
            model.config = dataclasses.replace(model.config, draw_rows=livelier_rows(model))
        rows[name] = yard.row(model, name)
        print(name, json.dumps(rows[name]), flush=True)
        out_path.write_text(json.dumps({"rows": rows}, indent=2))
    result = {"rows": rows, "choice": choose(rows)}
    out_path.write_text(json.dumps(result, indent=2))
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("work", type=Path)
    ap.add_argument("--fixtures", type=Path, default=REPO.parent / "shared" / "fixtures")
    ap.add_argument("--stage", choices=("data", "train", "report"), required=True)
    ap.add_argument("--only", choices=tuple(RUNS), help="the run to train (default: all, one after the other)")
    args = ap.parse_args()
    if args.stage == "data":
        build(args.work, args.fixtures)
    elif args.stage == "train":
        for name in [args.only] if args.only else list(RUNS):
            print(train(args.work, name), flush=True)
    else:
        print(json.dumps(report(args.work)["choice"], indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
