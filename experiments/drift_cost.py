"""Benchmark: what the drifting default take costs against one template, on both engines, side by side.

    .venv/bin/python experiments/drift_cost.py [--seconds 60] [--repeats 3] [--hold 4]

The bundled demo speech tiled to ``--seconds`` (16 kHz WAV), the shipped default model, seed 0: the torch path
(``generate_take``) and the numpy engine in this Python (``numpy_engine.generate_take``, audio through soundfile),
each with ``random`` (one template) and ``drift:HOLD``, the four interleaved ``--repeats`` times after one warm-up
each; the medians, the realtime factors and the drift's cost ratio per engine are printed with the load average.
Figures are in docs/performance.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sdt_core import numpy_engine  # noqa: E402
from sdt_core.audio.decode import load_audio  # noqa: E402
from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH  # noqa: E402
from sdt_core.formats.checkpoint import load_model  # noqa: E402
from sdt_core.inference.generate_file import generate_take  # noqa: E402
from sdt_core.inference.template_choice import TemplateChoice  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--hold", type=float, default=4.0)
    args = ap.parse_args()
    demo = load_audio(DEMO_SPEECH)
    wave = np.tile(demo, int(np.ceil(args.seconds * 16000 / len(demo))))[: int(args.seconds * 16000)]
    torch_model, engine = load_model(DEFAULT_MODEL), numpy_engine.load_model(DEFAULT_MODEL)
    runs = {
        ("torch", "one template"): lambda p: generate_take(torch_model, p, template=TemplateChoice("random")),
        ("torch", "drift"): lambda p: generate_take(torch_model, p, template=TemplateChoice.parse(
            f"drift:{args.hold:g}")),
        ("numpy", "one template"): lambda p: numpy_engine.generate_take(
            engine, p, template=TemplateChoice("random"), audio_backend="soundfile"),
        ("numpy", "drift"): lambda p: numpy_engine.generate_take(
            engine, p, template=TemplateChoice.parse(f"drift:{args.hold:g}"), audio_backend="soundfile"),
    }
    times: dict[tuple[str, str], list[float]] = {k: [] for k in runs}
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "speech.wav"
        sf.write(path, wave, 16000, subtype="PCM_16")
        for run in runs.values():
            run(path)  # warm-up
        for _ in range(args.repeats):
            for key, run in runs.items():
                t = time.perf_counter()
                run(path)
                times[key].append(time.perf_counter() - t)
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{args.seconds:g} s of speech, drift:{args.hold:g}, {args.repeats} interleaved runs, load average "
          f"{load_before:.2f} -> {os.getloadavg()[0]:.2f}")
    for engine_name in ("torch", "numpy"):
        one, drift = med[(engine_name, "one template")], med[(engine_name, "drift")]
        print(f"  {engine_name}: one template {one:.3f} s ({args.seconds / one:.0f}x realtime), drift {drift:.3f} s "
              f"({args.seconds / drift:.0f}x), drift cost ratio {drift / one:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
