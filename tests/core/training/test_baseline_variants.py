"""The paper's baselines through the whole tool chain, on real keypoints and speech: `sdt train` (losses, exact
resume, 2-process DDP), `sdt evaluate`, `sdt generate` (seed and temperature) and `sdt info`."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from sdt_core.cli.commands import main
from sdt_core.dataset.prepare import prepare_speaker
from sdt_core.formats.checkpoint import load_model
from sdt_core.formats.take_file import load_take
from sdt_core.training.config import load_config
from sdt_core.training.loop import train
from tests.conftest import SPEECH
from tests.core.dataset.test_prepare import _write_raw

# tiny sizes of every family: seconds per run
TINY = ["channels=16", "batch_size=8", "log_every=1", "data.speaker=spk", "optim.lr=1e-3",
        "discriminator.channels=8,8,8", "abd.hidden=8", "abd.delay=2",
        "moglow.hidden=8", "moglow.steps=2", "moglow.pose_context=2", "moglow.cond_dim=8"]
BASELINES = ("s2g", "abd", "moglow")


@pytest.fixture(scope="module")
def data_root(tmp_path_factory) -> Path:
    """Real OpenPose frames and LibriSpeech audio prepared into 151 train and 13 dev clips."""
    base = tmp_path_factory.mktemp("baseline_data")
    _write_raw(base / "raw")
    prepare_speaker(base / "raw", base / "data", "spk")
    return base / "data"


def _cfg(data_root: Path, out: Path, *extra: str):
    return load_config(None, [*TINY, f"data.root={data_root}", f"out_dir={out}", *extra])


@pytest.fixture(scope="module")
def trained(data_root, tmp_path_factory) -> dict[str, Path]:
    """One epoch of each baseline (18 steps of 8 clips) and a pose VAE for FTD."""
    runs = tmp_path_factory.mktemp("baseline_runs")
    models = {v: train(_cfg(data_root, runs / v, f"variant={v}", "epochs=1"), progress=False) for v in BASELINES}
    models["vae"] = train(_cfg(data_root, runs / "vae", "variant=vae", "epochs=1", "max_steps=3"), progress=False)
    return models


def _metrics(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def test_each_baseline_trains_validates_and_saves_its_family(trained):
    """Every step logs the family's own terms, the epoch ends with a validation, the file rebuilds the family."""
    keys = {"s2g": {"l1", "adv", "disc"}, "abd": {"l1"}, "moglow": {"nll"}}
    for variant in BASELINES:
        records = _metrics(trained[variant].parent)
        steps = [r for r in records if "loss" in r]
        assert len(steps) == 151 // 8 and keys[variant] <= set(steps[0])
        assert all(np.isfinite(r["loss"]) for r in steps)
        assert any("val_E_lip" in r for r in records)
        model = load_model(trained[variant])
        assert model.config.family == variant and model.templates is None
        assert model.speaker.hierarchical == (variant != "s2g")  # Speech2Gesture learns global poses
    nll = [r["nll"] for r in _metrics(trained["moglow"].parent) if "nll" in r]
    assert np.mean(nll[-4:]) < np.mean(nll[:4])


@pytest.mark.parametrize("variant", ["s2g", "moglow"])
def test_resume_is_exact(tmp_path, data_root, variant):
    """Stopping mid-epoch and resuming ends bit-identical: the discriminator, its batch norm and MoGlow's
    data-dropout masks all come back."""
    straight = train(_cfg(data_root, tmp_path / "a", f"variant={variant}", "max_steps=6"), progress=False)
    train(_cfg(data_root, tmp_path / "b", f"variant={variant}", "max_steps=3"), progress=False)
    resumed = train(None, resume=tmp_path / "b", overrides={"max_steps": "6"}, progress=False)
    a, b = load_model(straight).state_dict(), load_model(resumed).state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_two_process_ddp_matches_one_process(tmp_path, data_root):
    """torchrun with 2 CPU processes trains MoGlow to the 1-process weights (each process takes its share of the
    global batch and of its dropout mask). Tolerance: float rounding of a different reduction order, 1e-4 of each
    tensor's scale: the 1x1 mixes' LU factors reach magnitude 7 and one entry differs by 1.7e-4 (a wrong share of
    the batch moves weights by the learning rate, 1e-3 a step)."""
    args = [*TINY, f"data.root={data_root}", "variant=moglow", "max_steps=3"]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one thread, as each torchrun process has: the same reduction order inside a kernel
    try:
        one = train(load_config(None, [*args, f"out_dir={tmp_path / 'one'}"]), progress=False)
    finally:
        torch.set_num_threads(threads)
    torchrun = shutil.which("torchrun", path=str(Path(sys.executable).parent)) or "torchrun"
    cmd = [torchrun, "--standalone", "--nproc_per_node", "2", "-m", "sdt_core", "train", "-q"]
    cmd += [f"--set={a}" for a in [*args, f"out_dir={tmp_path / 'two'}"]]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "TMPDIR": str(tmp_path)}
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    a, b = load_model(one).state_dict(), load_model(tmp_path / "two" / "moglow.safetensors").state_dict()
    for key in a:  # the tolerance scales with the tensor: Adam's first steps amplify rounding of tiny gradients
        scale = max(1.0, a[key].abs().max().item())
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=1e-4 * scale, msg=lambda m, key=key: f"{key}: {m}")
    assert a["generator.steps.0.coupling.out.weight"].abs().max() > 1e-3  # zero at the start: moved 10x the tol


def test_evaluate_puts_the_baselines_beside_each_other(trained, data_root, tmp_path, capsys):
    """`sdt evaluate` scores every family on the dev split (MoGlow's noise drawn from the seed: repeatable)."""
    args = ["evaluate", *(str(trained[v]) for v in BASELINES), "--data", str(data_root), "--speaker", "spk",
            "--vae", str(trained["vae"]), "--out", str(tmp_path), "--seed", "1"]
    assert main(args) == 0
    rows = json.loads((tmp_path / "results.json").read_text())
    assert [r["variant"] for r in rows] == list(BASELINES)
    assert all(np.isfinite([r["L2"], r["E_lip"], r["FTD"]]).all() for r in rows)
    assert main(args) == 0
    assert json.loads((tmp_path / "results.json").read_text()) == rows
    # --temperature cools MoGlow's samples and leaves the deterministic families as they were
    assert main([*args, "--temperature", "0.2"]) == 0
    cold = {r["variant"]: r for r in json.loads((tmp_path / "results.json").read_text())}
    warm = {r["variant"]: r for r in rows}
    assert cold["moglow"]["wrist_speed"] < warm["moglow"]["wrist_speed"]
    assert all(cold[v] == warm[v] for v in BASELINES if v != "moglow")
    capsys.readouterr()
    assert main([*args, "--temperature", "0"]) == 2
    assert "temperature must be a positive number" in capsys.readouterr().err


def test_generate_and_info(trained, tmp_path, capsys):
    """`sdt generate --model` runs every family; MoGlow's seed and temperature choose its take; `sdt info` names
    the family and its config; a temperature for a deterministic model is a clear error."""
    audio = SPEECH / "sdt_demo_audio.wav"  # 12 s: 180 frames
    takes = {}
    for name, variant, extra in [("s2g", "s2g", []), ("abd", "abd", []), ("m3", "moglow", ["-s", "3"]),
                                 ("m3b", "moglow", ["-s", "3"]), ("m4", "moglow", ["-s", "4"]),
                                 ("m3cold", "moglow", ["-s", "3", "--temperature", "0.2"])]:
        out = tmp_path / f"{name}.npz"
        assert main(["generate", str(audio), "-m", str(trained[variant]), "-o", str(out), "-q", *extra]) == 0
        takes[name] = load_take(out)
    capsys.readouterr()
    assert all(t.keypoints.shape == (180, 121, 2) and np.isfinite(t.keypoints).all() for t in takes.values())
    assert np.array_equal(takes["m3"].keypoints, takes["m3b"].keypoints)
    assert not np.allclose(takes["m3"].keypoints, takes["m4"].keypoints)
    assert takes["m3cold"].template_info["temperature"] == 0.2 and takes["m3"].template_info["noise_seed"] == 3
    motion = {k: np.abs(np.diff(takes[k].keypoints, axis=0)).mean() for k in ("m3", "m3cold")}
    assert motion["m3cold"] < motion["m3"]
    assert main(["generate", str(audio), "-m", str(trained["abd"]), "-o", str(tmp_path / "x.npz"), "-q",
                 "--temperature", "0.5"]) == 2
    assert "applies only to a stochastic model" in capsys.readouterr().err
    for variant in BASELINES:
        assert main(["info", str(trained[variant]), "--json"]) == 0
        info = json.loads(capsys.readouterr().out)
        assert info["family"] == variant and info["family_config"] and info["templates"] == 0
    assert main(["info", str(trained["moglow"]), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["family_config"]["steps"] == 2
