"""Round 17: the default take draws its rows from the livelier part of the template table (docs/motion_training.md).

    python experiments/default_rows.py OUT_DIR [--model FILE] [--card HELDOUT_DIR]

``--card`` (after the rule's run) measures the picked set's card: the espeak-ng sentences and the held-out
readers' recordings (``HELDOUT_DIR/*.wav``, the work folder's ``raw_heldout``), ten seeds, with the whole table
alongside as the reference, and writes ``OUT_DIR/default_rows_card.json``.

The default take (``drift``) draws each row uniformly from the whole table. The table holds one code per training
clip, and many of the shipped model's clips are the start or end of an utterance, where the speaker rests: a take
that draws such a row is a calm one. This round measures, on the validation speech of round 11
(``drift_hold.validation_speech``: 27 files that neither card set contains, ten template seeds, the default drift
of the time, every ~4 s),
the default take drawing from three sets of rows, ordered by the style browser's gesture size (``sdt styles``'
probe: each row's wrist spread on the first 4.3 s of the demo speech, ``evaluation.style_measures``):

* ``all``: every row (as shipped);
* ``upper2``: the rows above the lowest third of sizes (the browser's "medium" and "broad");
* ``upper1``: the rows of the highest third ("broad").

**The rule, written before the runs:** among the sets whose takes keep the wrist gap between seeds >= 10 %, the
share of velocity power above 4 Hz <= 0.1 and the lip r >= 0.6, the one with the highest within-4 s wrist std;
within 0.1 point of it, the set with more rows. If that is not ``all``, the card is measured with it
(``tools/ship_default.py``'s measures: espeak-ng and the held-out readers' recordings, ten seeds) and it becomes the
default draw if it meets every product target the shipped default meets now; its figures are reported whatever
they are.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "experiments"))

from drift_hold import ROUNDS_11_18_TAKE, SEEDS, validation_speech  # noqa: E402

from sdt_core.evaluation.draw_rows import row_sizes, upper_share  # noqa: E402
from sdt_core.evaluation.unseen import espeak_sentences, measure_unseen  # noqa: E402
from sdt_core.formats.checkpoint import load_model  # noqa: E402
from sdt_core.models.sdt import SDTModel  # noqa: E402

SHARES = {"all": 1.0, "upper2": 2 / 3, "upper1": 1 / 3}  # name -> the share of rows kept, by size


def restricted(model: SDTModel, rows: np.ndarray) -> SDTModel:
    """``model`` with its seeded takes drawing from ``rows`` only (``draw_rows``, as a shipped file names them)."""
    other = copy.copy(model)
    other.config = dataclasses.replace(model.config, draw_rows=[int(r) for r in rows])
    return other


def choose(figures: dict[str, dict], counts: dict[str, int]) -> str:
    ok = {k: f for k, f in figures.items() if f["wrist_gap_pct"] >= 10 and f["high_share"] <= 0.1
          and f["lip_energy_r"] >= 0.6}
    if not ok:
        raise SystemExit("no set keeps the gap, the smoothness and the lips")
    best = max(f["window_std_pct"] for f in ok.values())
    return max((k for k, f in ok.items() if f["window_std_pct"] >= best - 0.1), key=lambda k: counts[k])


def set_rows(sizes: np.ndarray, name: str) -> np.ndarray:
    return np.asarray(upper_share(sizes, SHARES[name]))


def card(out: Path, model: SDTModel, sizes: np.ndarray, heldout: list[Path]) -> int:
    """The card's figures of the rule's pick and of the whole table, side by side."""
    pick = json.loads((out / "default_rows.json").read_text())["pick"]
    if not heldout:
        raise SystemExit("no held-out recordings (*.wav) in the --card folder")
    result: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="sdt_rows_") as tmp:
        speech = espeak_sentences(tmp)
        for name in dict.fromkeys(("all", pick)):
            m = restricted(model, set_rows(sizes, name))
            result[name] = {}
            for label, files in (("espeak", speech), ("heldout_readers", heldout)):
                f = measure_unseen(m, files, SEEDS, template=ROUNDS_11_18_TAKE).as_dict()
                result[name][label] = {k: v for k, v in f.items() if k not in ("files", "seeds")}
                print(name, label, json.dumps(result[name][label]), flush=True)
    (out / "default_rows_card.json").write_text(json.dumps({"pick": pick, "card": result}, indent=2))
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--model", type=Path, default=REPO / "sdt_core" / "data" / "default_model.safetensors")
    ap.add_argument("--card", type=Path, help="measure the pick's card; the held-out readers' recordings folder")
    args = ap.parse_args()
    model = load_model(args.model)
    sizes = row_sizes(model)
    if args.card:
        return card(args.out, model, sizes, sorted(args.card.glob("*.wav")))
    files = validation_speech(args.out / "speech")
    figures: dict[str, dict] = {}
    counts: dict[str, int] = {}
    for name in SHARES:
        rows = set_rows(sizes, name)
        counts[name] = int(rows.size)
        f = measure_unseen(restricted(model, rows), files, SEEDS, template=ROUNDS_11_18_TAKE).as_dict()
        figures[name] = {k: v for k, v in f.items() if k not in ("files", "seeds")}
        print(name, rows.size, json.dumps(figures[name]), flush=True)
    pick = choose(figures, counts)
    print(f"rule picks {pick}", flush=True)
    (args.out / "default_rows.json").write_text(json.dumps(
        {"sizes": {"min": sizes.min(), "q33": float(np.quantile(sizes, 1 / 3)),
                   "q67": float(np.quantile(sizes, 2 / 3)), "max": sizes.max()},
         "counts": counts, "figures": figures, "pick": pick}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
