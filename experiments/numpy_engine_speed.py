"""Benchmark: 60 s of speech through the numpy engine inside both Blenders and through the torch path, in one run.

    .venv/bin/python experiments/numpy_engine_speed.py [--seconds 60] [--repeats 3] [--openblas DIR] [--json OUT]

Writes the bundled demo speech (``sdt_core/data/demo_speech.wav``, 12 s) tiled to ``--seconds`` as 16-bit PCM WAVs
at 16 kHz and at 44.1 kHz (soxr), then times ``generate_take`` with the default model, template row 0, on each:

* **torch**: the torch path in this Python (what the warm worker or the bpy-module environment runs), decoding with
  soundfile + soxr;
* **numpy, bpy 5.0**: the numpy engine in a child Python that imports the bpy 5.0 module first (numpy 1.26 with
  OpenBLAS; audio through ``aud``);
* **numpy, Blender 3.4**: the numpy engine in the Blender 3.4 binary's own Python (Debian's numpy 1.24 on the
  reference BLAS; audio through ``aud``), started without the project's environment;
* with ``--openblas DIR``, also **numpy, Blender 3.4 + OpenBLAS**: the same with ``LD_LIBRARY_PATH=DIR``, a folder
  holding OpenBLAS's ``libblas.so.3`` (what ``apt-get install libopenblas0`` switches Debian's numpy to; extracted
  with ``apt-get download libopenblas0-pthread && dpkg-deb -x libopenblas0-pthread_*.deb x``, DIR
  ``x/usr/lib/x86_64-linux-gnu/openblas-pthread``), to measure that advice without changing the system.

Per path: the model load (the numpy engine's first load also times its matrix products once), and the median of
``--repeats`` takes after one warm-up take, end to end (decode, resample, mel, generator, pixels). The machine's
load average before and after is printed with the figures, since other work on the machine slows every path.
Figures are in docs/addon.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf
import soxr

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sdt_core.audio.decode import load_audio  # noqa: E402
from sdt_core.audio.rate import SAMPLE_RATE  # noqa: E402
from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH  # noqa: E402

# Runs in the child (bpy 5.0 module, or the Blender 3.4 binary): the numpy engine's timings as one JSON line.
CHILD = r'''
import json, statistics, sys, time
args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
repo, model_path, repeats, files = args[0], args[1], int(args[2]), args[3:]
import bpy, aud  # the bpy module registers aud on import; the binary has both
sys.path.insert(0, repo)
import numpy
start = time.perf_counter()
from sdt_core import numpy_engine
from sdt_core.inference.template_choice import TemplateChoice
imported = time.perf_counter()
model = numpy_engine.load_model(model_path)
loaded = time.perf_counter()
out = {"blender": bpy.app.version_string, "numpy": numpy.__version__, "import_s": imported - start,
       "load_s": loaded - imported, "products": f"{model.generator.products.kind} x{model.generator.products.threads}",
       "takes": {}}
for path in files:
    take = lambda: numpy_engine.generate_take(model, path, template=TemplateChoice("row", row=0), seed=0)
    take()
    times, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        take()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    t = time.perf_counter()
    numpy_engine.read_speech(path)
    out["takes"][path] = {"take_s": statistics.median(times), "cpu_s": statistics.median(cpu),
                          "decode_s": time.perf_counter() - t}
print("RESULT " + json.dumps(out), flush=True)
'''


def speech_files(seconds: float, folder: Path) -> list[Path]:
    """The demo speech tiled to ``seconds``, as 16-bit PCM WAVs at 16 and 44.1 kHz."""
    demo = load_audio(DEMO_SPEECH)
    n = int(seconds * SAMPLE_RATE)
    wave = np.tile(demo, n // demo.size + 1)[:n]
    files = [folder / f"speech_{seconds:g}s_16k.wav", folder / f"speech_{seconds:g}s_44k.wav"]
    sf.write(files[0], wave, SAMPLE_RATE, subtype="PCM_16")
    sf.write(files[1], soxr.resample(wave, SAMPLE_RATE, 44100, quality="HQ"), 44100, subtype="PCM_16")
    return files


def torch_figures(files: list[Path], repeats: int) -> dict:
    import torch

    from sdt_core.formats.checkpoint import load_model
    from sdt_core.inference.generate_file import generate_take
    from sdt_core.inference.template_choice import TemplateChoice

    start = time.perf_counter()
    model = load_model(DEFAULT_MODEL)
    out = {"torch": torch.__version__, "threads": torch.get_num_threads(), "load_s": time.perf_counter() - start,
           "takes": {}}
    for path in files:
        def take(path: Path = path) -> None:
            generate_take(model, path, template=TemplateChoice("row", row=0), seed=0)

        take()
        times, cpu = [], []
        for _ in range(repeats):
            t, c = time.perf_counter(), time.process_time()
            take()
            times.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        out["takes"][str(path)] = {"take_s": statistics.median(times), "cpu_s": statistics.median(cpu)}
    return out


def _plain_env() -> dict[str, str]:
    """The environment of a user's Blender: no virtual environment on PATH (scripts/plain_env.sh)."""
    venv_bin = str(REPO / ".venv" / "bin")
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p != venv_bin)
    return env


def child_figures(command: list[str], env: dict[str, str] | None = None) -> dict:
    proc = subprocess.run(command, capture_output=True, text=True, timeout=1800, env=env, cwd=REPO)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    if proc.returncode != 0 or not lines:
        raise SystemExit(f"{command[0]} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return json.loads(lines[-1][len("RESULT "):])


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--blender", default="blender", help="the Blender 3.4 binary (default: blender on PATH)")
    parser.add_argument("--openblas", type=Path, help="a folder with OpenBLAS's libblas.so.3 for an extra 3.4 row")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="sdt-numpy-bench-") as tmp:
        folder = Path(tmp)
        files = speech_files(args.seconds, folder)
        script = folder / "child.py"
        script.write_text(CHILD)
        common = [str(REPO), str(DEFAULT_MODEL), str(args.repeats), *map(str, files)]
        blender = [args.blender, "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1", "--python",
                   str(script), "--", *common]
        figures = {
            "torch": torch_figures(files, args.repeats),
            "numpy, bpy 5.0": child_figures([sys.executable, str(script), *common]),
            "numpy, Blender 3.4": child_figures(blender, env=_plain_env()),
        }
        if args.openblas:
            figures["numpy, 3.4 + OpenBLAS"] = child_figures(blender, env={**_plain_env(),
                                                                            "LD_LIBRARY_PATH": str(args.openblas)})
    figures["machine"] = {"cpus": os.cpu_count(), "platform": platform.platform(), "processor": platform.machine(),
                          "load_before": load_before, "load_after": os.getloadavg(), "seconds": args.seconds}
    print(f"{args.seconds:g} s of speech, default model, median of {args.repeats} takes after a warm-up "
          f"({os.cpu_count()} CPUs; load average {load_before[0]:.1f} before, {os.getloadavg()[0]:.1f} after)")
    print("wall s (CPU s): a take end to end, from the WAV file to pixels")
    print(f"{'path':<23}{'library':<18}{'products':<11}{'load s':>7}{'16 kHz WAV':>16}{'44.1 kHz WAV':>16}")
    for name in [k for k in figures if k != "machine"]:
        row = figures[name]
        library = f"torch {row['torch'].split('+')[0]}" if name == "torch" else f"numpy {row['numpy']}"
        products = f"{row['threads']} threads" if name == "torch" else row["products"]
        cells = [f"{t['take_s']:.2f} ({t['cpu_s']:.2f})" for t in (row["takes"][str(f)] for f in files)]
        print(f"{name:<23}{library:<18}{products:<11}{row['load_s']:>7.2f}{cells[0]:>16}{cells[1]:>16}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
