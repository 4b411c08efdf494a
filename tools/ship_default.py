"""Ship the default model chosen by a finished ``experiments/motion_training.py`` run.

    python tools/ship_default.py WORK_DIR [--model NAME [--because TEXT]] [--force]
    python tools/ship_default.py WORK_DIR --remeasure --because TEXT

``--remeasure`` ships nothing: it measures the shipped default file again (after a change to how its takes are
drawn, such as ``sdt draw-rows``) and rewrites the card's unseen-speech figures and its ``draw_rows`` entry.

The choice is the report's (``WORK_DIR/motion_report.json``, the selection rule of ``docs/training.md``, or a later
round's report in the same format, which then also names the command that made it) unless ``--model`` names
another run. Before shipping, the model is measured on unseen speech with
:func:`sdt_core.evaluation.unseen.measure_unseen`: the held-out readers' whole recordings (``WORK_DIR/raw_heldout``)
and sentences spoken by espeak-ng (which the project never trains on), ten template seeds each, with the default take
(``sdt generate``'s: a style drifting between templates) and with one template per take. It ships only if the default
take meets the product targets (:data:`TARGETS`) on both, unless ``--force``.

Writes ``sdt_core/data/default_model.safetensors``, the benchmark pose VAE used for FTD
(``sdt_core/data/benchmark_vae.safetensors``), and ``sdt_core/data/default_model.json`` with the held-out metrics
that ``tests/core/data/test_default_model.py`` checks and ``docs/MODEL_CARD.md`` reports. The card names no path
of the machine that trained the model: paths in the training config are written relative to ``WORK``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import shutil
import sys
import tempfile
from datetime import UTC, datetime
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "sdt_core" / "data"
HELD_OUT = ["533", "3080", "2609", "3005"]
PREPARE_STRIDE = 10
SEEDS = tuple(range(10))  # three seeds' figures vary by ±1 point of wrist std on the four espeak-ng sentences
# Product targets on unseen speech (issue 12): (field of UnseenFigures, comparison, value).
TARGETS = (("window_std_pct", ">=", 6.0), ("speed_pct", ">=", 2.0), ("high_share", "<=", 0.1),
           ("lip_energy_r", ">=", 0.6), ("wrist_gap_pct", ">=", 10.0))


def check_targets(figures: dict) -> list[str]:
    """The targets ``figures`` miss, as readable lines (empty when all are met)."""
    missed = []
    for key, op, value in TARGETS:
        got = figures[key]
        ok = got >= value if op == ">=" else got <= value
        if not ok:
            missed.append(f"{key} = {got:.4g}, needs {op} {value}")
    return missed


def ship_model(source: Path, target: Path, name: str, draw_rows: list[int] | None) -> None:
    """Write the run's model file to ``target``, named ``name`` inside (a run continued from another
    (``from_run``) kept the name it started with, and the add-on shows the file's own name), with the rows its
    seeded takes draw from (``sdt draw-rows``'s livelier third)."""
    from sdt_core.formats.checkpoint import read_header, save_with_config

    config = dataclasses.replace(read_header(source).config, name=name, draw_rows=draw_rows)
    save_with_config(source, config, target)


def portable_paths(config: dict, work: Path) -> dict:
    """The training config with its paths (``out_dir``, ``data.root``, ``vae_checkpoint``, ``init_from``,
    ``feature_cache``) made ``WORK/...`` (relative to the work folder, as the card's command names it); a path
    outside it keeps only its file name."""

    def portable(value: str) -> str:
        if not value:
            return value
        path = Path(value).resolve()
        if path.is_relative_to(work.resolve()):
            return (Path("WORK") / path.relative_to(work.resolve())).as_posix()
        return path.name

    data = {**config["data"], "root": portable(config["data"]["root"])}
    paths = {key: portable(config[key]) for key in ("out_dir", "vae_checkpoint", "init_from", "feature_cache")
             if key in config}
    return {**config, **paths, "data": data}


def measure_card(model, held_files: list[Path]) -> dict:
    """The card's unseen-speech figures of ``model``: espeak-ng and the held-out recordings, the default take and
    one template, ten seeds each."""
    from sdt_core.evaluation.unseen import espeak_sentences, measure_unseen
    from sdt_core.inference.template_choice import TemplateChoice
    from sdt_core.inference.template_drift import DEFAULT_EASE_S, DEFAULT_HOLD_S

    one = TemplateChoice("random")
    with tempfile.TemporaryDirectory(prefix="sdt_ship_") as tmp:
        speech = espeak_sentences(tmp)
        espeak = measure_unseen(model, speech, SEEDS).as_dict()
        espeak_one = measure_unseen(model, speech, SEEDS, template=one).as_dict()
    held = measure_unseen(model, held_files, SEEDS).as_dict()
    held_one = measure_unseen(model, held_files, SEEDS, template=one).as_dict()
    missed = [f"espeak-ng: {m}" for m in check_targets(espeak)] + [f"held-out: {m}" for m in check_targets(held)]
    return {"take": str(TemplateChoice()), "hold_s": DEFAULT_HOLD_S, "ease_s": DEFAULT_EASE_S,
            "espeak": espeak, "heldout_readers": held,
            "one_template": {"espeak": espeak_one, "heldout_readers": held_one},
            "targets": [list(t) for t in TARGETS], "missed": missed}


def draw_rows_entry(model, because: str) -> dict:
    """The card's record of the rows ``model``'s seeded takes draw from (all of them when it names none)."""
    rows = model.config.draw_rows
    return {"rows": len(rows) if rows is not None else model.num_templates, "of": model.num_templates,
            "because": because, "date": datetime.now(UTC).strftime("%Y-%m-%d")}


def remeasure(work: Path, because: str) -> int:
    """Measure the shipped default file again and rewrite the card's ``unseen`` and ``draw_rows`` entries."""
    from sdt_core.formats.checkpoint import load_model

    model = load_model(DATA / "default_model.safetensors")
    unseen = measure_card(model, sorted((work / "raw_heldout").glob("*.wav")))
    print(json.dumps(unseen, indent=2))
    card_path = DATA / "default_model.json"
    card = json.loads(card_path.read_text())
    card["unseen"] = unseen
    card["draw_rows"] = draw_rows_entry(model, because)
    card_path.write_text(json.dumps(card, indent=2) + "\n")
    print(f"measured the shipped default again -> {card_path}")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("work", type=Path)
    parser.add_argument("--model", help="ship this run instead of the report's choice")
    parser.add_argument("--because", default="", help="with --model: why that run and not the report's choice "
                        "(written to the card)")
    parser.add_argument("--force", action="store_true", help="ship even if a product target is missed")
    parser.add_argument("--remeasure", action="store_true", help="measure the shipped default file again and "
                        "rewrite the card's unseen figures (needs --because)")
    args = parser.parse_args()
    if args.remeasure:
        if not args.because:
            parser.error("--remeasure needs --because: what changed in the shipped file")
        return remeasure(args.work, args.because)

    from sdt_core.evaluation.draw_rows import livelier_rows
    from sdt_core.formats.checkpoint import load_model

    report = json.loads((args.work / "motion_report.json").read_text())
    choice = args.model or report["choice"]["model"]
    run = args.work / "runs" / choice
    model = load_model(run / f"{choice}.safetensors")
    model.config = dataclasses.replace(model.config, draw_rows=livelier_rows(model))  # measured as it ships
    held_files = sorted((args.work / "raw_heldout").glob("*.wav"))
    unseen = measure_card(model, held_files)
    missed = unseen["missed"]
    print(json.dumps({"model": choice, **unseen}, indent=2))
    if missed and not args.force:
        print("not shipped: the product targets are missed (--force ships anyway)", file=sys.stderr)
        return 1

    ship_model(run / f"{choice}.safetensors", DATA / "default_model.safetensors", choice, model.config.draw_rows)
    shutil.copyfile(args.work / "runs" / "vae" / "vae.safetensors", DATA / "benchmark_vae.safetensors")
    config = portable_paths(json.loads((run / "config.json").read_text()), args.work)
    entry = report["runs"][choice]
    card = {
        "model": choice, "chosen_because": report["choice"]["because"] if not args.model else (
            f"named by --model: {args.because}" if args.because else "named by --model"),
        "report_choice": report["choice"]["model"],
        "rule_met": report["choice"].get("rule_met", False), "eligible": report["choice"].get("eligible", []),
        "heldout_readers": HELD_OUT, "prepare_stride": PREPARE_STRIDE,
        "heldout": {name: r["heldout"] for name, r in report["runs"].items()},
        "dev": {name: r["dev"] for name, r in report["runs"].items() if "dev" in r},
        "reference": report["reference"],
        "unseen": unseen,
        "draw_rows": draw_rows_entry(model, "the highest third by probe gesture size (sdt draw-rows; round 17)"),
        "train_clips": report["train_clips"], "heldout_clips": report["heldout_clips"],
        "start": report.get("start"),  # the model the fine-tuning started from, on the same held-out clips
        "training": {"config": config, "prepare_stride": PREPARE_STRIDE, "steps": entry["steps"],
                     "seconds": round(entry["seconds"]), "note": entry["note"]},
        "command": report.get("command", "python experiments/motion_training.py WORK --fixtures ../shared/fixtures "
                                         "&& python tools/ship_default.py WORK"),
        "hardware": f"{platform.processor() or platform.machine()}, CPU only, one thread per training process",
        "torch": torch.__version__, "date": datetime.now(UTC).strftime("%Y-%m-%d"),
    }
    (DATA / "default_model.json").write_text(json.dumps(card, indent=2) + "\n")
    print(f"shipped {choice} -> {DATA / 'default_model.safetensors'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
