"""The drift's hold chosen on validation speech that neither target set contains (docs/motion_training.md, round 11).

    python experiments/drift_hold.py OUT_DIR [--model FILE] [--holds 2 2.5 3 3.5 4] [--split-only]

The model card's targets are measured on espeak-ng sentences and on the held-out readers' recordings
(``tools/ship_default.py``); choosing the drift's hold on either would tune on the test. This script measures each
candidate hold on other speech: short utterances cut from the unseen LibriVox reading of the rhubarb fixtures
(``threelittlekittens_01_rountreesmith.ogg``, 357 s, one reader the project never trains on), cut at its pauses by
:func:`split_at_pauses` and spaced evenly through the reading, plus the fixtures' other short unseen recordings
(CMU ARCTIC ``arctic_a0007``, rhubarb's ``en_male_watchingtv`` and the Czech ``cs_female_o_a``). Each hold is
measured with :func:`sdt_core.evaluation.unseen.measure_unseen` (ten template seeds, ``sdt generate``'s path), with
one template as the reference row, and the rule of round 11 picks the hold:

    among the holds whose takes keep the wrist gap between seeds >= 10 %, the share of velocity power above 4 Hz
    <= 0.1 and the lip r >= 0.6, the one with the highest within-4 s wrist std; within 0.1 point, the longer hold.

``--split-only`` writes the utterances and prints their durations, without a model.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import soundfile as sf

from sdt_core.audio.decode import load_audio
from sdt_core.inference.template_choice import TemplateChoice

REPO = Path(__file__).resolve().parents[1]
SPEECH = REPO.parent / "shared" / "fixtures" / "speech"
READING = SPEECH / "rhubarb" / "threelittlekittens_01_rountreesmith.ogg"
OTHERS = (SPEECH / "arctic" / "arctic_a0007.wav", SPEECH / "rhubarb" / "en_male_watchingtv.ogg",
          SPEECH / "rhubarb" / "cs_female_o_a.ogg")
SEEDS = tuple(range(10))
# the default take of rounds 11-18, which their reports measured (round 19 made a 2 s hold the default): pinned, so
# that those rounds measure the same take when they are run again
ROUNDS_11_18_TAKE = TemplateChoice.parse("drift:4")
UTTERANCES = 24
SR = 16000


def split_at_pauses(audio: np.ndarray, *, min_pause_s: float = 0.5, min_s: float = 3.0, max_s: float = 12.0,
                    frame_s: float = 1 / 15, floor_db: float = -35.0) -> list[tuple[int, int]]:
    """Sample spans ``(start, stop)`` of the utterances of a reading: frames quieter than ``floor_db`` below the
    95th-percentile frame level are pause, a pause of at least ``min_pause_s`` ends an utterance, and utterances
    are merged forward until they last ``min_s``; longer than ``max_s`` they are left out. Each span keeps 0.2 s of
    its pauses on both sides."""
    hop = round(frame_s * SR)
    n = len(audio) // hop
    rms = np.sqrt(np.mean(audio[: n * hop].reshape(n, hop).astype(np.float64) ** 2, axis=1) + 1e-12)
    db = 20 * np.log10(rms)
    voiced = db > np.percentile(db, 95) + floor_db
    min_gap = int(np.ceil(min_pause_s / frame_s))
    runs, start, gap = [], None, 0
    for i, v in enumerate(voiced):
        if v:
            start = i if start is None else start
            gap = 0
        elif start is not None:
            gap += 1
            if gap >= min_gap:
                runs.append((start, i - gap + 1))
                start, gap = None, 0
    if start is not None:
        runs.append((start, n))
    spans, cur = [], None
    for a, b in runs:
        cur = (a, b) if cur is None else (cur[0], b)
        if (cur[1] - cur[0]) * frame_s >= min_s:
            spans.append(cur)
            cur = None
    pad = round(0.2 * SR)
    out = []
    for a, b in spans:
        if (b - a) * frame_s <= max_s:
            out.append((max(0, a * hop - pad), min(len(audio), b * hop + pad)))
    return out


def validation_speech(out_dir: Path, count: int = UTTERANCES) -> list[Path]:
    """Write ``count`` utterances of the reading, spaced evenly through it, to ``out_dir``; returns them and the
    other short recordings."""
    audio = load_audio(READING)
    spans = split_at_pauses(audio)
    if len(spans) < count:
        raise SystemExit(f"the reading gave {len(spans)} utterances of 3-12 s, fewer than {count}")
    pick = np.linspace(0, len(spans) - 1, count).round().astype(int)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, i in enumerate(pick):
        a, b = spans[i]
        path = out_dir / f"kittens_{k:02d}.wav"
        sf.write(path, audio[a:b], SR)
        paths.append(path)
    return paths + list(OTHERS)


def choose(rows: dict[str, dict]) -> str:
    """The round-11 rule over ``{hold: figures}`` (figures of :class:`UnseenFigures`); see the module docstring."""
    ok = {h: f for h, f in rows.items() if f["wrist_gap_pct"] >= 10 and f["high_share"] <= 0.1
          and f["lip_energy_r"] >= 0.6}
    if not ok:
        raise SystemExit("no hold keeps the gap, the smoothness and the lips")
    best = max(f["window_std_pct"] for f in ok.values())
    return max((h for h, f in ok.items() if f["window_std_pct"] >= best - 0.1), key=float)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--model", type=Path, default=REPO / "sdt_core" / "data" / "default_model.safetensors")
    ap.add_argument("--holds", type=float, nargs="+", default=[2.0, 2.5, 3.0, 3.5, 4.0])
    ap.add_argument("--split-only", action="store_true")
    args = ap.parse_args()
    files = validation_speech(args.out / "speech")
    seconds = [len(load_audio(f)) / SR for f in files]
    print(f"{len(files)} files, {sum(seconds):.1f} s: " + " ".join(f"{s:.1f}" for s in seconds), flush=True)
    if args.split_only:
        return 0
    from sdt_core.evaluation.unseen import measure_unseen
    from sdt_core.formats.checkpoint import load_model

    model = load_model(args.model)
    rows: dict[str, dict] = {}
    one = measure_unseen(model, files, SEEDS, template=TemplateChoice("random")).as_dict()
    print("one template", json.dumps({k: v for k, v in one.items() if k not in ("files", "seeds")}), flush=True)
    for hold in args.holds:
        f = measure_unseen(model, files, SEEDS, template=TemplateChoice.parse(f"drift:{hold:g}")).as_dict()
        rows[f"{hold:g}"] = f
        print(f"drift {hold:g} s", json.dumps({k: v for k, v in f.items() if k not in ("files", "seeds")}), flush=True)
    pick = choose(rows)
    print(f"rule picks a hold of {pick} s", flush=True)
    (args.out / "drift_hold.json").write_text(json.dumps({"one_template": one, "drift": rows, "pick": pick},
                                                         indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
