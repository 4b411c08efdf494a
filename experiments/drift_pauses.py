"""Probe: a drifting take whose rows change in the speech's pauses rather than at drawn times (round 11).

    python experiments/drift_pauses.py OUT_DIR [--model FILE] [--hold 4]

A speaker opens a new gesture unit after a pause, so a row change that falls in a pause may look more natural
and move differently from one that falls mid-phrase. Each change of the default drift may move anywhere in its
hold's own jitter range (hold · [0.7, 1.3] after the change before): it goes to the middle of the longest pause
there (frames below ``lifting.silence.SILENCE_DB``), or stays at its drawn time where that range has no pause.
Rows and seeds are the default drift's. This is an estimate from the whole file's energy, run on the validation
speech of ``experiments/drift_hold.py``, against the default drift with the same seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path[:0] = [str(Path(__file__).resolve().parent), str(Path(__file__).resolve().parents[1])]

from drift_hold import REPO, SEEDS, validation_speech  # noqa: E402

import sdt_core.evaluation.unseen as unseen  # noqa: E402
import sdt_core.inference.template_choice as template_choice  # noqa: E402
from sdt_core.audio.decode import load_audio  # noqa: E402
from sdt_core.inference.template_drift import HOLD_JITTER, TemplateDrift  # noqa: E402
from sdt_core.lifting.silence import SILENCE_DB, frame_energy_db, silent_runs  # noqa: E402

FPS = 15
_CURRENT: dict[str, np.ndarray] = {}


class PauseDrift(TemplateDrift):
    """The default drift with each change moved into the longest pause of its jitter range (module docstring)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        audio = _CURRENT["audio"]
        frames = len(audio) * FPS // 16000
        silent = frame_energy_db(audio, 16000, FPS, frames) < SILENCE_DB
        runs = silent_runs(silent)
        count = int(len(audio) / 16000 / (self.hold_s * (1 - HOLD_JITTER))) + 2
        self._draw_changes(count)
        drawn = [0.0, *self.changes_s]
        moved, prev = [], 0.0
        for k in range(count):
            lo, hi = prev + self.hold_s * (1 - HOLD_JITTER), prev + self.hold_s * (1 + HOLD_JITTER)
            best, best_len = None, 0.0
            for a, b in runs:
                a_s, b_s = max(a / FPS, lo), min(b / FPS, hi)
                if b_s - a_s > best_len:
                    best, best_len = 0.5 * (a_s + b_s), b_s - a_s
            t = best if best is not None else prev + (drawn[k + 1] - drawn[k])
            moved.append(t)
            prev = t
        self.changes_s[:] = moved


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--model", type=Path, default=REPO / "sdt_core" / "data" / "default_model.safetensors")
    ap.add_argument("--hold", type=float, default=4.0)
    args = ap.parse_args()
    from sdt_core.formats.checkpoint import load_model
    from sdt_core.inference.template_choice import TemplateChoice

    files = validation_speech(args.out / "speech")
    model = load_model(args.model)
    real_take = unseen.generate_take

    def take(model, path, **kw):
        _CURRENT["audio"] = load_audio(path)
        return real_take(model, path, **kw)

    unseen.generate_take = take
    spec = TemplateChoice.parse(f"drift:{args.hold:g}")
    rows = {}
    for name, cls in (("drawn times", TemplateDrift), ("in pauses", PauseDrift)):
        template_choice.TemplateDrift = cls
        f = unseen.measure_unseen(model, files, SEEDS, template=spec).as_dict()
        rows[name] = f
        print(f"drift {args.hold:g} s, changes {name}",
              json.dumps({k: round(v, 4) for k, v in f.items() if k not in ("files", "seeds")}), flush=True)
    (args.out / "drift_pauses.json").write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
