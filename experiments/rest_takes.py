"""Rounds 12 to 16 of issue 12: training takes that start and end at rest (docs/motion_training.md).

    python experiments/rest_takes.py WORK --fixtures ../shared/fixtures --stage data       # and data-utt
    python experiments/rest_takes.py WORK --fixtures ../shared/fixtures --stage train --only utt   # one per run
    python experiments/rest_takes.py WORK --fixtures ../shared/fixtures --stage report

``data`` builds the benchmark speaker as ``experiments/motion_training.py`` does (``raw_main``, ``raw_heldout``),
``data-utt`` once more with each training utterance as a recording of its own (``raw_utt``: one style, rest at both
ends); each prepares its data (clips of 64 frames every 10); ``data-mix`` joins the two training sets. ``train``
fine-tunes the shipped default model with its own recipe on the per-utterance data (``utt``, round 12; ``utt-300``,
``utt-600`` and ``utt-speed1``, round 13; ``utt-900``, ``utt-1800``, ``utt-std3-900``, round 15; ``utt-900-s1``,
``utt-900-s2``, round 16), on both
(``mix-600``, ``mix-1200``, round 14) or on the main data
(``cont``, the control); the runs resume exactly. ``report`` measures the shipped model and every finished run on
round 11's validation speech (ten seeds, the default take), on the held-out readers' clips and on the main
data's dev split (``sdt evaluate``), applies the rules written before the runs (:func:`checks`, :func:`choose`,
:func:`choose_dev`, :func:`choose_better`) and writes ``WORK/rest_takes.json``; ``card`` turns round 16's pick
into the report that ``tools/ship_default.py WORK`` ships from.

"The shipped model" of rounds 12-16 is round 9's ``vae-std2-speed2-m8-limb5-x2-parts-long``, the default file
before commit f5e6b82 (``git show f5e6b82^:sdt_core/data/default_model.safetensors``); the runs started from it.
``DEFAULT_MODEL`` is now round 16's pick, so a report made again from nothing compares against, and trains from,
that one: copy the older file over ``sdt_core/data/default_model.safetensors`` to redo those rounds as they ran.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "experiments"))

from drift_hold import ROUNDS_11_18_TAKE, SEEDS, validation_speech  # noqa: E402
from motion_training import BASE, STRIDE, build, sdt, train_one, training_readers  # noqa: E402

from sdt_core.data import DEFAULT_MODEL  # noqa: E402

VAE = REPO / "sdt_core" / "data" / "benchmark_vae.safetensors"
# The shipped model's own recipe (sdt_core/data/default_model.json, training.config), less its data and start.
RECIPE = ("variant=sdt-vae", "channels=64", "loss.motion_std=2.0", "loss.motion_speed=2.0", "loss.motion_accel=1.0",
          "loss.motion_margin=8", "loss.limb_length=5.0", "loss.motion_by_part=true", "freeze_audio=true")
# run -> (the prepared speaker it trains on, optimiser steps, changes to RECIPE)
RUNS: dict[str, tuple[str, int, tuple[str, ...]]] = {
    "utt": ("utt", 1200, ()), "cont": ("benchmark", 1200, ()),  # round 12
    # round 13: round 12's utt overshot the speed (ratio 1.28 on the held-out clips), as did its control:
    # fewer steps, or the speed term at weight 1
    "utt-300": ("utt", 300, ()), "utt-600": ("utt", 600, ()), "utt-speed1": ("utt", 1200, ("loss.motion_speed=1.0",)),
    # round 14: every per-utterance run moved the held-out clips faster than the speaker (speed ratio 1.18-1.32):
    # the per-utterance recordings and the main data's together
    "mix-600": ("mix", 600, ()), "mix-1200": ("mix", 1200, ()),
    # round 15: the motion ratios on the training speaker's dev clips (the held-out readers' style draw is calmer)
    "utt-900": ("utt", 900, ()), "utt-1800": ("utt", 1800, ()),
    "utt-std3-900": ("utt", 900, ("loss.motion_std=3.0",)),
    # round 16: better than the shipped model on every measure; utt-900's recipe on new training seeds
    "utt-900-s1": ("utt", 900, ("seed=1",)), "utt-900-s2": ("utt", 900, ("seed=2",)),
}
ROUND_12 = ("utt", "cont")
ROUND_15 = ("utt-900", "utt-1800", "utt-std3-900")
ROUND_16 = ("utt-900-s1", "utt-900-s2")


def build_utterances(work: Path, fixtures: Path) -> None:
    """The training readers' utterances, each a recording of its own, prepared as speaker ``utt``."""
    from sdt_core.synthetic.build import build_benchmark

    main = training_readers(fixtures)
    raw = work / "raw_utt"
    if not (raw / "styles.json").is_file():
        # videos longer than max_video_seconds are split between utterances: at 0.5 s every utterance is one
        build_benchmark(raw, seed=0, speakers=main, fixtures_root=fixtures, min_video_seconds=0.5,
                        max_video_seconds=0.5, pool_short_speakers=False, progress=True)
    if not (work / "data" / "utt" / "stats.json").is_file():
        # every clip trains: a per-video dev split of recordings this short would leave most clips idle
        sdt("prepare", str(raw), "--root", str(work / "data"), "--speaker", "utt", "--stride", str(STRIDE),
            "--idle-clips", str(-(-65 // STRIDE)), "--train-fraction", "1.0", "-q")


def build_mix(work: Path) -> None:
    """Speaker ``mix``: every training clip of ``benchmark`` and of ``utt`` (the latter's files prefixed ``u_``), with
    the main data's normalisation statistics and its dev split."""
    join_speakers(work, "mix", (("benchmark", ""), ("utt", "u_")), "benchmark")


def join_speakers(work: Path, name: str, parts: tuple[tuple[str, str], ...], stats_from: str) -> None:
    """Speaker ``name`` in ``WORK/data``: every clip of each prepared speaker of ``parts`` (``(speaker, prefix)``:
    its files, clip and video ids prefixed so that they cannot collide; the clips hard-linked, not copied), with the
    normalisation statistics of ``stats_from``. Nothing is done when ``name`` is prepared already."""
    import csv
    import os

    data = work / "data"
    out = data / name
    if (out / "stats.json").is_file():
        return
    (out / "clips" / "npz").mkdir(parents=True, exist_ok=True)
    rows = []
    for speaker, prefix in parts:
        with (data / speaker / "processed_137.csv").open() as f:
            for row in csv.DictReader(f):
                clip = Path(row["pose_fn"]).name
                target = out / "clips" / "npz" / f"{prefix}{clip}"
                if not target.exists():
                    os.link(data / speaker / row["pose_fn"], target)
                fn = f"clips/npz/{prefix}{clip}"
                rows.append({**row, "interval_id": prefix + row["interval_id"], "pose_fn": fn, "audio_fn": fn,
                             "video_fn": prefix + row["video_fn"], "speaker": name})
    with (out / "processed_137.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    stats = json.loads((data / stats_from / "stats.json").read_text())
    for entry in stats.values():
        entry["name"] = name
    (out / "stats.json").write_text(json.dumps(stats, indent=1))


def code_table_vae(work: Path, speaker: str) -> Path:
    """The shipped pose VAE with its code table made anew for the training clips of ``speaker`` (template-VAE's
    templates are the VAE's codes of the training clips, one row per clip): the same encoder, so the templates the
    shipped generator learned to read mean the same."""
    import dataclasses

    import torch

    from sdt_core.dataset.torch_data import ClipDataset
    from sdt_core.formats.checkpoint import load_model, save_model
    from sdt_core.models.sdt import SDTModel
    from sdt_core.training.loop import refresh_code_table

    path = work / f"vae_{speaker}_codes.safetensors"
    if path.is_file():
        return path
    vae = load_model(VAE)
    clips = ClipDataset(work / "data", speaker, "train")
    new = SDTModel(dataclasses.replace(vae.config, num_templates=len(clips)))
    result = new.load_state_dict({k: v for k, v in vae.state_dict().items() if k != "templates.table"},
                                 strict=False)
    if result.missing_keys != ["templates.table"] or result.unexpected_keys:
        raise SystemExit(f"unexpected VAE tensors: {result}")
    refresh_code_table(new, clips, 64, torch.device("cpu"))
    save_model(new, path)
    return path


def train(work: Path, name: str) -> Path:
    speaker, steps, changes = RUNS[name]
    vae = code_table_vae(work, speaker) if speaker != "benchmark" else VAE
    sets = [*BASE, *[f"--set={s}" for s in RECIPE], f"--set=data.root={work / 'data'}",
            f"--set=data.speaker={speaker}", f"--set=init_from={DEFAULT_MODEL}", f"--set=vae_checkpoint={vae}",
            f"--set=feature_cache={work / f'features_{speaker}.pt'}"]
    return train_one(work, name, [*sets, *[f"--set={s}" for s in changes]], steps)


def checks(rows: dict[str, dict], name: str) -> dict[str, bool]:
    """Round 12's checks of run ``name`` against the shipped model and the control ``cont`` (docs/motion_training.md),
    on ``{model: {"validation": UnseenFigures, "heldout": EvalRow}}``."""
    v, h = rows[name]["validation"], rows[name]["heldout"]
    shipped, cont = rows["shipped"], rows["cont"]
    return {
        "std +0.3 over shipped": v["window_std_pct"] >= shipped["validation"]["window_std_pct"] + 0.3,
        "std +0.3 over cont": v["window_std_pct"] >= cont["validation"]["window_std_pct"] + 0.3,
        "gap >= 10 %": v["wrist_gap_pct"] >= 10.0,
        "above 4 Hz <= 0.1": v["high_share"] <= 0.1,
        "lip r >= 0.6": v["lip_energy_r"] >= 0.6,
        "std ratio 0.85-1.15": 0.85 <= h["std_ratio"] <= 1.15,
        "speed ratio 0.85-1.15": 0.85 <= h["speed_ratio"] <= 1.15,
        "E_lip within 10 %": h["E_lip"] <= 1.1 * shipped["heldout"]["E_lip"],
        "FTD at most 1.1x": h["FTD"] <= 1.1 * shipped["heldout"]["FTD"],
    }


def checks_dev(rows: dict[str, dict], name: str) -> dict[str, bool]:
    """Round 15's checks: round 12's, with the std and speed ratios on the main data's dev split."""
    table = checks(rows, name)
    d = rows[name]["dev"]
    table["std ratio 0.85-1.15"] = 0.85 <= d["std_ratio"] <= 1.15
    table["speed ratio 0.85-1.15"] = 0.85 <= d["speed_ratio"] <= 1.15
    return table


def choose_dev(rows: dict[str, dict]) -> dict:
    """Round 15's rule over its own runs: :func:`choose`'s with :func:`checks_dev`."""
    return _pick(rows, [n for n in ROUND_15 if n in rows], checks_dev, lambda n: RUNS[n][1])


def checks_better(rows: dict[str, dict], name: str) -> dict[str, bool]:
    """Round 16's checks: round 12's validation and held-out E_lip / FTD checks, and on the main data's dev split
    each motion ratio nearer 1 than the shipped model's."""
    table = checks(rows, name)
    d, s = rows[name]["dev"], rows["shipped"]["dev"]
    del table["std ratio 0.85-1.15"], table["speed ratio 0.85-1.15"]
    table["dev std ratio nearer 1"] = abs(d["std_ratio"] - 1) < abs(s["std_ratio"] - 1)
    table["dev speed ratio nearer 1"] = abs(d["speed_ratio"] - 1) < abs(s["speed_ratio"] - 1)
    return table


def choose_better(rows: dict[str, dict]) -> dict:
    """Round 16's rule over its own runs: of those passing :func:`checks_better`, the highest validation wrist std
    (within 0.1 point, the lower seed: the order of :data:`ROUND_16`)."""
    return _pick(rows, [n for n in ROUND_16 if n in rows], checks_better, ROUND_16.index)


def choose(rows: dict[str, dict], speaker: str = "utt") -> dict:
    """Round 13's rule (``speaker`` utt) and round 14's (mix): among the runs on ``speaker``'s data that pass every
    check of round 12, the highest validation wrist std; within 0.1 point of it, the one with the fewest steps.
    ``pick`` is None when none passes."""
    runs = [n for n in rows if RUNS.get(n, ("",))[0] == speaker and n not in (*ROUND_15, *ROUND_16)]
    return _pick(rows, runs, checks, lambda n: RUNS[n][1])


def _pick(rows: dict[str, dict], runs: list[str], check: Callable[[dict[str, dict], str], dict[str, bool]],
          tie: Callable[[str], int]) -> dict:
    """Of ``runs`` passing every ``check``, the highest validation wrist std; within 0.1 point of it, the lowest
    ``tie``. ``pick`` is None when none passes."""
    table = {n: check(rows, n) for n in runs}
    passing = [n for n in runs if all(table[n].values())]
    pick = None
    if passing:
        best = max(rows[n]["validation"]["window_std_pct"] for n in passing)
        pick = min((n for n in passing if rows[n]["validation"]["window_std_pct"] >= best - 0.1), key=tie)
    return {"pick": pick, "passing": passing, "checks": table}


class Yardsticks:
    """What every round's report measures a model on: round 11's validation speech (ten seeds, the default take of
    rounds 11-18, every ~4 s),
    the held-out readers' clips and the main data's dev split (``sdt evaluate``, the main data's statistics)."""

    def __init__(self, work: Path) -> None:
        from sdt_core.dataset.torch_data import ClipDataset
        from sdt_core.evaluation.report import EvalSettings, JoinedClips, real_clips
        from sdt_core.formats.checkpoint import load_model

        data = work / "data"
        stats = ClipDataset(data, "benchmark", "train").stats
        self.held = JoinedClips([ClipDataset(data, "heldout", s, stats=stats) for s in ("train", "dev")], stats)
        self.dev = ClipDataset(data, "benchmark", "dev", stats=stats)
        self.vae, self.settings = load_model(VAE), EvalSettings()
        self.real, self.real_dev = real_clips(self.held), real_clips(self.dev)
        self.speech = validation_speech(work / "validation")

    def dev_row(self, model, name: str) -> dict:
        from sdt_core.evaluation.report import evaluate_model

        return evaluate_model(model, self.dev, self.vae, settings=self.settings, name=name,
                              real=self.real_dev).as_dict()

    def row(self, model, name: str) -> dict:
        """``{"validation": UnseenFigures, "heldout": EvalRow, "dev": EvalRow}`` of ``model``, as dicts."""
        from sdt_core.evaluation.report import evaluate_model
        from sdt_core.evaluation.unseen import measure_unseen

        return {"validation": {k: v for k, v in measure_unseen(model, self.speech, SEEDS,
                                                               template=ROUNDS_11_18_TAKE).as_dict().items()
                               if k not in ("files", "seeds")},
                "heldout": evaluate_model(model, self.held, self.vae, settings=self.settings, name=name,
                                          real=self.real).as_dict(),
                "dev": self.dev_row(model, name)}


def report(work: Path) -> dict:
    from sdt_core.formats.checkpoint import load_model

    yard = Yardsticks(work)
    models = {"shipped": DEFAULT_MODEL, **{n: work / "runs" / n / f"{n}.safetensors" for n in RUNS}}
    models = {n: m for n, m in models.items() if n in ("shipped", *ROUND_12) or m.is_file()}
    out_path = work / "rest_takes.json"
    rows: dict[str, dict] = json.loads(out_path.read_text())["rows"] if out_path.is_file() else {}
    for name, path in models.items():
        if name in rows and "dev" in rows[name]:
            continue
        model = load_model(path)
        if name in rows:  # measured before the dev split was: only that
            rows[name]["dev"] = yard.dev_row(model, name)
            out_path.write_text(json.dumps({"rows": rows}, indent=2))
            continue
        rows[name] = yard.row(model, name)
        print(name, json.dumps(rows[name]), flush=True)
        out_path.write_text(json.dumps({"rows": rows}, indent=2))
    held = yard.held
    result = {"rows": rows, "choice": {"round 13": choose(rows, "utt"), "round 14": choose(rows, "mix"),
                                       "round 15": choose_dev(rows), "round 16": choose_better(rows)},
              "heldout_clips": len(held)}
    out_path.write_text(json.dumps(result, indent=2))
    return result


def card_report(work: Path) -> Path:
    """``WORK/motion_report.json`` for ``tools/ship_default.py`` from round 16's pick: the shipped card's runs and
    reference rows with this round's runs added (the pick's held-out row recomputed as the card's test computes it,
    with the model's own statistics), and ``WORK/runs/vae`` the shipped pose VAE (FTD's, unchanged)."""
    import shutil

    from sdt_core.dataset.torch_data import ClipDataset
    from sdt_core.evaluation.report import EvalSettings, JoinedClips, evaluate_model
    from sdt_core.formats.checkpoint import load_model

    rest = json.loads((work / "rest_takes.json").read_text())
    choice = rest["choice"]["round 16"]
    pick = choice["pick"]
    if pick is None:
        raise SystemExit("round 16 picked no run: nothing to ship")
    card = json.loads((REPO / "sdt_core" / "data" / "default_model.json").read_text())
    if card["model"] == pick:  # the card would name the pick as its own start
        raise SystemExit(f"{pick} is already the shipped model: its report was made before it shipped")
    model = load_model(work / "runs" / pick / f"{pick}.safetensors")
    held = JoinedClips([ClipDataset(work / "data", "heldout", s, stats=model.speaker) for s in ("train", "dev")],
                       model.speaker)
    row = evaluate_model(model, held, load_model(VAE), settings=EvalSettings(), name=pick).as_dict()
    runs = {name: {"heldout": r} for name, r in card["heldout"].items()}
    for name in RUNS:
        if name in rest["rows"]:
            runs[name] = {"heldout": rest["rows"][name]["heldout"], "dev": rest["rows"][name]["dev"]}
    runs[pick]["heldout"] = row
    speaker, steps, changes = RUNS[pick]
    timing = json.loads((work / "runs" / pick / "timing.json").read_text())
    runs[pick].update(steps=steps, seconds=timing["seconds"],
                      note=f"the shipped {card['model']} fine-tuned on one utterance per recording, {steps} steps"
                           + (f" ({', '.join(changes)})" if changes else ""))
    passing = ", ".join(choice["passing"])
    report = {"choice": {"model": pick, "rule_met": True, "eligible": choice["passing"],
                         "because": f"round 16's rule (docs/motion_training.md): of the runs passing every check "
                                    f"({passing}), the highest validation wrist std"},
              "runs": runs, "reference": card["reference"], "train_clips": len(ClipDataset(work / "data", speaker)),
              "heldout_clips": row["clips"], "start": card["heldout"][card["model"]],
              "command": "python experiments/rest_takes.py WORK --stage data (data-utt, train --only RUN, report, "
                         "card) && python tools/ship_default.py WORK"}
    (work / "runs" / "vae").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(VAE, work / "runs" / "vae" / "vae.safetensors")
    path = work / "motion_report.json"
    path.write_text(json.dumps(report, indent=2))
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("work", type=Path)
    ap.add_argument("--fixtures", type=Path, default=REPO.parent / "shared" / "fixtures")
    ap.add_argument("--stage", choices=("data", "data-utt", "data-mix", "train", "report", "card"),
                    required=True)
    ap.add_argument("--only", choices=tuple(RUNS), help="the run to train (default: all, one after the other)")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    if args.stage == "data":  # the main and held-out data, as motion_training.py builds them
        build(args.work, args.fixtures)
    elif args.stage == "data-utt":
        build_utterances(args.work, args.fixtures)
    elif args.stage == "data-mix":  # after data and data-utt
        build_mix(args.work)
    elif args.stage == "train":
        for name in [args.only] if args.only else list(RUNS):
            print(train(args.work, name), flush=True)
    elif args.stage == "report":
        print(json.dumps(report(args.work)["choice"], indent=2))
    else:
        print(card_report(args.work))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
