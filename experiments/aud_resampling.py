"""Experiment: Blender's own resamplers (audaspace) against soxr and the numpy engine's, and what each does to the
keypoints. Backs the choice in ``sdt_core/numpy_engine/speech.py`` (decode with ``aud``, resample in numpy).

    .venv/bin/python experiments/aud_resampling.py [--blender blender]

Decodes the 22.05, 44.1 and 48 kHz OGG fixtures with ``aud`` in the Blender 3.4 binary and in the bpy 5.0 module,
resamples them to 16 kHz with each of audaspace's resamplers (3.4: ``high_quality`` False/True; 5.0: ``quality``
0..3) and times them; then, here, compares each with soxr HQ (the torch path's resampler) and with the engine's
(``resample.py``): agreement with soxr below 7 and 7.5 kHz (dB), and the keypoints of the default model (torch
path, template row 0) against those from the soxr samples, in pixels at the 316 px shoulder width.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soxr

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sdt_core.numpy_engine.resample import resample  # noqa: E402

FIXTURES = REPO.parent / "shared" / "fixtures" / "speech" / "rhubarb"
FILES = {"22.05 kHz": FIXTURES / "shorted-threelittlekittens_01_rountreesmith.ogg",
         "44.1 kHz": FIXTURES / "en_male_watchingtv.ogg", "48 kHz": FIXTURES / "cs_female_o_a.ogg"}

CHILD = r'''
import sys, time
import bpy, aud
import numpy as np
args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
out, files = args[0], args[1:]
qualities = [False, True] if bpy.app.version < (4, 0, 0) else [0, 1, 2, 3]
arrays = {}
for i, path in enumerate(files):
    sound = aud.Sound(path)
    rate = int(sound.specs[0])
    raw = sound.data()[:, 0].copy()
    arrays[f"{i}_raw"] = raw
    arrays[f"{i}_rate"] = np.asarray(rate)
    for q in qualities:
        t = time.perf_counter()
        arrays[f"{i}_q{int(q)}"] = aud.Sound.buffer(raw[:, None], rate).resample(16000, q).data()[:, 0]
        arrays[f"{i}_q{int(q)}_s"] = np.asarray(time.perf_counter() - t)
np.savez(out, version=np.asarray(bpy.app.version_string), **arrays)
'''


def _agreement(ours: np.ndarray, reference: np.ndarray, below: float) -> float:
    n = min(ours.size, reference.size)  # audaspace's linear resampler may give one sample more
    a, b = np.fft.rfft(ours[:n]), np.fft.rfft(reference[:n])
    band = np.fft.rfftfreq(n, 1 / 16000) < below
    return float(10 * np.log10(np.sum(np.abs(b[band]) ** 2) / np.sum(np.abs(a[band] - b[band]) ** 2)))


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blender", default="blender")
    args = parser.parse_args(argv)
    from sdt_core.data import DEFAULT_MODEL
    from sdt_core.formats.checkpoint import load_model
    from sdt_core.inference.windows import generate_normalised

    model = load_model(DEFAULT_MODEL)
    template = model.template_table().numpy()[0]

    def keypoints(wave: np.ndarray) -> np.ndarray:
        return model.to_pixels(generate_normalised(model, [wave], template, expected_samples=wave.size))

    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    env["PATH"] = os.pathsep.join(p for p in env["PATH"].split(os.pathsep) if p != str(REPO / ".venv" / "bin"))
    files = [str(p) for p in FILES.values()]
    with tempfile.TemporaryDirectory(prefix="sdt-aud-") as tmp:
        script = Path(tmp) / "child.py"
        script.write_text(CHILD)
        runs = {}
        for name, command, child_env in (
                ("Blender 3.4", [args.blender, "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1",
                                 "--python", str(script), "--"], env),
                ("bpy 5.0", [sys.executable, str(script)], None)):
            out = Path(tmp) / f"{name}.npz"
            proc = subprocess.run([*command, str(out), *files], capture_output=True, text=True, env=child_env,
                                  timeout=1800)
            if proc.returncode != 0:
                raise SystemExit(proc.stdout[-2000:] + proc.stderr[-2000:])
            with np.load(out) as z:
                runs[name] = {k: z[k] for k in z.files}
    print(f"{'file':<11}{'resampler':<28}{'s per 60 s':>11}{'dB <7 kHz':>10}{'dB <7.5 kHz':>12}{'max px':>9}"
          f"{'mean px':>9}")
    for i, label in enumerate(FILES):
        raw, rate = runs["bpy 5.0"][f"{i}_raw"], int(runs["bpy 5.0"][f"{i}_rate"])
        per_minute = 60.0 / (raw.size / rate)
        reference = soxr.resample(raw, rate, 16000, quality="HQ")
        base = keypoints(reference)
        t = time.perf_counter()
        engine = resample(raw, rate, 16000)
        rows = [("numpy engine (resample.py)", engine, time.perf_counter() - t)]
        for name, names in (("Blender 3.4", {0: "linear", 1: "high quality"}),
                            ("bpy 5.0", {0: "quality 0", 1: "quality 1", 2: "quality 2", 3: "quality 3"})):
            for q, qname in names.items():
                rows.append((f"{name} aud {qname}", runs[name][f"{i}_q{q}"], float(runs[name][f"{i}_q{q}_s"])))
        for name, wave, seconds in rows:
            ours = keypoints(wave)
            diff = np.abs(ours[: len(base)] - base[: len(ours)])
            print(f"{label:<11}{name:<28}{seconds * per_minute:>11.2f}{_agreement(wave, reference, 7000):>10.1f}"
                  f"{_agreement(wave, reference, 7500):>12.1f}{diff.max():>9.4f}{diff.mean():>9.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
