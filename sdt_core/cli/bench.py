"""``sdt bench``: model load time, end-to-end speed, peak memory, and the generator's share of conv throughput.

All figures come from this machine in one run. The convolution ceiling is measured here too (a 3x3 conv2d at
the audio encoder's sizes), so "fraction of peak" compares the generator with what this CPU really sustains.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf
import torch
from torch import nn

from ..audio.decode import load_audio
from ..audio.rate import SAMPLE_RATE
from ..data import DEFAULT_MODEL, DEMO_SPEECH
from ..formats.checkpoint import load_model, save_model
from ..formats.take_file import Take, save_take
from ..inference.generate_file import generate_take
from ..inference.template_choice import TemplateChoice
from ..inference.windows import WindowConfig, frame_to_sample, window_length
from ..models.config import ModelConfig, VAEConfig
from ..models.sdt import SDTModel


def _speech_file(seconds: float, folder: Path) -> Path:
    """The bundled demo speech repeated to ``seconds``, written as 16-bit PCM WAV at the model input rate (16 kHz)."""
    demo = load_audio(DEMO_SPEECH)
    n = int(seconds * SAMPLE_RATE)
    wave = np.tile(demo, n // demo.size + 1)[:n]
    path = folder / f"speech_{seconds:g}s.wav"
    sf.write(path, wave, SAMPLE_RATE, subtype="PCM_16")
    return path


def _bench_model(model_path: str | None, folder: Path) -> tuple[Path, str]:
    if model_path:
        return Path(model_path), "given"
    if DEFAULT_MODEL.is_file():
        return DEFAULT_MODEL, "default"
    torch.manual_seed(0)  # speed does not depend on the weights: a randomly initialised model of the same shape
    model = SDTModel(ModelConfig(name="bench-random", num_templates=8, vae=VAEConfig()))
    return save_model(model, folder / "bench_random.safetensors"), "random weights (no default model yet)"


# 3x3 conv2d shapes of the audio encoder for a 24 s window: (in, out, mel rows, mel frames)
_CONV_SHAPES = ((64, 128, 40, 1200), (128, 256, 20, 600), (256, 256, 10, 300))


def conv_throughput(repeats: int = 5) -> float:
    """This machine's 3x3 conv2d ceiling in GFLOP/s: the best of the audio encoder's own 3x3 shapes."""
    best = 0.0
    with torch.no_grad():
        for cin, cout, h, w in _CONV_SHAPES:
            conv = nn.Conv2d(cin, cout, 3, padding=1, bias=False).eval()
            x = torch.randn(1, cin, h, w)
            conv(x)
            times = []
            for _ in range(repeats):
                t = time.perf_counter()
                conv(x)
                times.append(time.perf_counter() - t)
            best = max(best, 2 * cin * cout * 9 * h * w / min(times) / 1e9)
    return best


def generator_flops(model: SDTModel, mel: torch.Tensor, frames: int, template: torch.Tensor | None) -> float:
    """Multiply-adds × 2 of every convolution in one generator call, counted with forward hooks."""
    total = 0

    def hook(module: nn.Conv1d | nn.Conv2d, _inputs: tuple, output: torch.Tensor) -> None:
        nonlocal total
        kernel = int(np.prod(module.kernel_size))
        total += 2 * output.numel() * (module.in_channels // module.groups) * kernel

    generator = model.require_generator()
    convs = [m for m in generator.modules() if isinstance(m, nn.Conv1d | nn.Conv2d)]
    handles = [m.register_forward_hook(hook) for m in convs]
    with torch.no_grad():
        generator.forward_raw(mel, frames, template)
    for h in handles:
        h.remove()
    return float(total)


def training_throughput(channels: int, batch_size: int = 32, steps: int = 3) -> float:
    """Clips per second of template-BP training steps (forward, backward, Adam) on random 64-frame clips."""
    from ..models.config import GeneratorConfig
    from ..training.config import TrainConfig
    from ..training.modules import GeneratorTraining

    torch.manual_seed(0)
    model = SDTModel(ModelConfig(num_templates=4 * batch_size, generator=GeneratorConfig(channels=channels)))
    module = GeneratorTraining(model, TrainConfig(channels=channels))
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    audio, poses = 0.1 * torch.randn(batch_size, 68266), torch.randn(batch_size, 64, 2, 121)
    index = torch.arange(batch_size)
    times = []
    for _ in range(steps + 1):  # the first step warms up
        t = time.perf_counter()
        losses = module(audio, poses, index)
        opt.zero_grad()
        losses.total.backward()
        opt.step()
        times.append(time.perf_counter() - t)
    return batch_size / statistics.median(times[1:])


def _vm_hwm_kb() -> int:
    """This process's peak resident set (VmHWM) in KiB. Unlike ``ru_maxrss``, it starts afresh at exec, so a
    child started by a big parent does not inherit the parent's figure."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _peak_rss_mb(audio: Path, model: Path, out: Path) -> float:
    """Peak resident memory of a fresh ``sdt generate`` process on ``audio``, in MiB."""
    code = ("import sys; from sdt_core.cli import main; from sdt_core.cli.bench import _vm_hwm_kb; "
            "rc = main(sys.argv[1:]); print('PEAK', _vm_hwm_kb()); sys.exit(rc)")
    result = subprocess.run([sys.executable, "-c", code, "generate", str(audio), "-m", str(model), "-o", str(out),
                             "-s", "0", "-q"], capture_output=True, text=True, check=True)
    peak_kb = int(result.stdout.split("PEAK")[-1].split()[0])
    return peak_kb / 1024


def _baseline_rss_mb(model: Path) -> float:
    code = ("import sys; from sdt_core.formats.checkpoint import load_model; "
            "from sdt_core.cli.bench import _vm_hwm_kb; "
            "load_model(sys.argv[1]); print(_vm_hwm_kb())")
    result = subprocess.run([sys.executable, "-c", code, str(model)], capture_output=True, text=True, check=True)
    return int(result.stdout.split()[-1]) / 1024


def _end_to_end(model: SDTModel, speech: Path, choice: TemplateChoice, out: Path) -> tuple[float, Take]:
    """Median seconds of three whole takes of ``speech`` (generate and write ``out``), and the last take."""
    runs = []
    for _ in range(3):
        t = time.perf_counter()
        take = generate_take(model, speech, template=choice, seed=0)
        save_take(take, out)
        runs.append(time.perf_counter() - t)
    return statistics.median(runs), take


def run_benchmark(model_path: str | None = None, seconds: float = 60.0, long_minutes: float = 30.0,
                  output: str | None = None) -> dict:
    """Measure and print every figure; returns them as a dict (also written as JSON to ``output``)."""
    figures: dict[str, object] = {"threads": torch.get_num_threads(), "cpus": os.cpu_count(),
                                  "torch": torch.__version__}
    with tempfile.TemporaryDirectory(prefix="sdt-bench-") as tmp:
        folder = Path(tmp)
        model_file, origin = _bench_model(model_path, folder)
        figures["model"] = f"{model_file.name} ({origin})"
        loads = []
        for _ in range(3):
            t = time.perf_counter()
            model = load_model(model_file)
            loads.append(time.perf_counter() - t)
        figures["model_load_s"] = min(loads)

        speech = _speech_file(seconds, folder)
        take_path = folder / "take.npz"
        choice = TemplateChoice("row", row=0)
        generate_take(model, _speech_file(5, folder), template=choice, seed=0)  # warm-up
        e2e, take = _end_to_end(model, speech, choice, take_path)
        figures.update(speech_s=seconds, frames=take.num_frames, end_to_end_s=e2e, realtime_factor=seconds / e2e)
        if model.num_templates > 1:  # the default take: each row's stretch generated with its own context
            drifting, _ = _end_to_end(model, speech, TemplateChoice("drift"), take_path)
            figures.update(drift_end_to_end_s=drifting, drift_realtime_factor=seconds / drifting,
                           drift_cost_ratio=drifting / e2e)

        # The generator alone on one window of the length the speed test used, and its conv FLOPs.
        frames = window_length(take.num_frames, WindowConfig())
        rates = model.config.audio
        wave = torch.from_numpy(load_audio(speech)[: frame_to_sample(frames, rates.fps, rates.sample_rate)].copy())
        template = model.template_table()[:1] if model.templates is not None else None
        generator = model.require_generator()
        with torch.no_grad():
            mel = model.mel(wave)
            generator.forward_raw(mel, frames, template)
            times = []
            for _ in range(5):
                t = time.perf_counter()
                generator.forward_raw(mel, frames, template)
                times.append(time.perf_counter() - t)
        gen_s = min(times)
        flops = generator_flops(model, mel, frames, template)
        peak = conv_throughput()
        window_s = frames / model.config.audio.fps
        figures.update(generator_window_frames=frames, generator_window_s=gen_s,
                       generator_gflops=flops / gen_s / 1e9, conv3x3_peak_gflops=peak,
                       fraction_of_conv_peak=flops / gen_s / 1e9 / peak,
                       # a recurrent baseline (abd, moglow) has no convolutions to count
                       generator_bound_realtime=window_s / (flops / (peak * 1e9)) if flops else float("nan"))

        for width in (256, 64):  # the paper's width, and the reduced one used for CPU experiments
            figures[f"train_clips_per_s_c{width}"] = training_throughput(width)

        figures["rss_after_load_mb"] = _baseline_rss_mb(model_file)
        figures[f"peak_rss_{seconds:g}s_mb"] = _peak_rss_mb(speech, model_file, take_path)
        long_file = _speech_file(long_minutes * 60, folder)
        figures[f"peak_rss_{long_minutes:g}min_mb"] = _peak_rss_mb(long_file, model_file, take_path)
    for key, value in figures.items():
        print(f"{key:>28}: {value:.4g}" if isinstance(value, float) else f"{key:>28}: {value}")
    if output:
        Path(output).write_text(json.dumps(figures, indent=2))
    return figures
