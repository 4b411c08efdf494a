"""Choose the default model from a finished ``experiments/paper_claims.py`` run and ship it inside the package.

    python tools/ship_default.py WORK_DIR

Candidates are template-BP and template-VAE. The one with the lower FTD on the held-out readers wins, provided its
E_lip is within 10 % of the other's (the paper's trade-off: templates buy realism, lips must not pay for it).
Writes ``sdt_core/data/default_model.safetensors``, the benchmark pose VAE used for FTD
(``sdt_core/data/benchmark_vae.safetensors``), and ``sdt_core/data/default_model.json`` with the held-out metrics
that ``tests/core/data/test_default_model.py`` checks and ``docs/MODEL_CARD.md`` reports. The card names no path
of the machine that trained the model: paths in the training config are written relative to ``WORK``.
"""

from __future__ import annotations

import json
import platform
import shutil
import sys
from datetime import UTC, datetime
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "sdt_core" / "data"


def _run_seconds(run: Path, name: str) -> float:
    return (run / f"{name}.safetensors").stat().st_mtime - (run / "config.json").stat().st_mtime


def portable_paths(config: dict, work: Path) -> dict:
    """The training config with its paths (``out_dir``, ``data.root``, ``vae_checkpoint``) made ``WORK/...``
    (relative to the work folder, as the card's command names it); a path outside it keeps only its file name."""

    def portable(value: str) -> str:
        if not value:
            return value
        path = Path(value).resolve()
        if path.is_relative_to(work.resolve()):
            return (Path("WORK") / path.relative_to(work.resolve())).as_posix()
        return path.name

    data = {**config["data"], "root": portable(config["data"]["root"])}
    return {**config, "out_dir": portable(config["out_dir"]), "vae_checkpoint": portable(config["vae_checkpoint"]),
            "data": data}


def main() -> None:
    work = Path(sys.argv[1])
    stride = int(sys.argv[2]) if len(sys.argv) > 2 else 10  # the --stride of paper_claims.py
    report = json.loads((work / "report.json").read_text())
    held = {row["variant"]: row for row in report["heldout"]}
    bp, vae = held["bp"], held["sdt-vae"]
    lips_ok = {name: row["E_lip"] <= 1.1 * min(bp["E_lip"], vae["E_lip"]) for name, row in (("bp", bp),
                                                                                          ("sdt-vae", vae))}
    choice = min((name for name in lips_ok if lips_ok[name]), key=lambda n: held[n]["FTD"])
    run = work / "runs" / choice
    shutil.copyfile(run / f"{choice}.safetensors", DATA / "default_model.safetensors")
    shutil.copyfile(work / "runs" / "vae" / "vae.safetensors", DATA / "benchmark_vae.safetensors")
    config = portable_paths(json.loads((run / "config.json").read_text()), work)
    other = "sdt-vae" if choice == "bp" else "bp"
    if lips_ok[other]:
        because = (f"both keep E_lip within 10 % of the better one; {choice} has the lower held-out FTD "
                   f"({held[choice]['FTD']:.3f} vs {held[other]['FTD']:.3f})")
    else:
        because = (f"{other} has the lower held-out FTD ({held[other]['FTD']:.3f} vs {held[choice]['FTD']:.3f}) "
                   f"but its lips are {held[other]['E_lip'] / held[choice]['E_lip'] - 1:.0%} worse (E_lip "
                   f"{held[other]['E_lip']:.4f} vs {held[choice]['E_lip']:.4f}), beyond the 10 % allowed")
    card = {
        "model": choice, "chosen_because": because,
        "heldout_readers": ["533", "3080", "2609", "3005"],
        "heldout": {name: held[name] for name in ("none", "bp", "sdt-vae", "bp-frame") if name in held},
        "dev": {row["variant"]: row for row in report["dev"]},
        "train_clips": report["train_clips"], "heldout_clips": report["heldout_clips"],
        "training": {"config": config, "prepare_stride": stride,
                     "seconds": {v: round(_run_seconds(work / "runs" / v, v)) for v in ("vae", choice, "none")}},
        "command": "python experiments/paper_claims.py WORK --epochs 6 && python tools/ship_default.py WORK",
        "hardware": f"{platform.processor() or platform.machine()}, {torch.get_num_threads()} threads, CPU only",
        "torch": torch.__version__, "date": datetime.now(UTC).strftime("%Y-%m-%d"),
    }
    (DATA / "default_model.json").write_text(json.dumps(card, indent=2) + "\n")
    print(json.dumps({k: card[k] for k in ("model", "chosen_because", "heldout")}, indent=2))


if __name__ == "__main__":
    main()
