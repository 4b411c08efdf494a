"""The whole learning side on the benchmark speaker: build -> prepare -> train every variant -> evaluate."""

import json

import numpy as np
import pytest

from sdt_core.cli.commands import main
from sdt_core.dataset.layout import read_index
from sdt_core.evaluation.paper_claims import clip_styles, style_probe
from sdt_core.synthetic.build import build_benchmark
from tests.conftest import FIXTURES

READERS = ("1688", "1998", "2033")  # three LibriSpeech test-other readers, ~75 s of speech each
TINY = ["--set=channels=16", "--set=batch_size=8", "--set=epochs=1", "--set=max_steps=12", "--set=log_every=4"]


@pytest.mark.slow
def test_prepare_train_every_variant_and_evaluate(tmp_path, capsys):
    """The CI run of the pipeline: every variant trains on the benchmark and the evaluation table is written."""
    build = build_benchmark(tmp_path / "raw", seed=0, speakers=READERS, fixtures_root=FIXTURES)
    assert len(build.videos) == 3
    assert main(["prepare", str(tmp_path / "raw"), "--root", str(tmp_path / "data"), "--speaker", "bench",
                 "--stride", "10", "--idle-clips", "7", "-q"]) == 0
    common = [*TINY, f"--set=data.root={tmp_path / 'data'}", "--set=data.speaker=bench"]
    runs = tmp_path / "runs"
    assert main(["train", "-q", "--set=variant=vae", f"--set=out_dir={runs / 'vae'}", *common]) == 0
    vae = runs / "vae" / "vae.safetensors"
    for variant in ("none", "bp", "bp-frame", "sdt-vae"):
        extra = [f"--set=vae_checkpoint={vae}"] if variant == "sdt-vae" else []
        assert main(["train", "-q", f"--set=variant={variant}", f"--set=out_dir={runs / variant}", *common,
                     *extra]) == 0
    capsys.readouterr()
    models = [str(runs / v / f"{v}.safetensors") for v in ("none", "bp", "bp-frame", "sdt-vae")]
    assert main(["evaluate", *models, "--data", str(tmp_path / "data"), "--speaker", "bench", "--vae", str(vae),
                 "--out", str(tmp_path / "eval")]) == 0
    table = capsys.readouterr().out
    assert all(v in table for v in ("none", "bp-frame", "sdt-vae", "ground truth")) and "FTD" in table
    rows = json.loads((tmp_path / "eval" / "results.json").read_text())
    reference = json.loads((tmp_path / "eval" / "reference.json").read_text())
    assert [r["variant"] for r in rows] == ["none", "bp", "bp-frame", "sdt-vae"]
    assert [r["model"] for r in reference["rows"]] == ["ground truth", "ground truth, mismatched audio"]
    assert reference["settings"]["beats"]["sigma_s"] == 0.3 and reference["settings"]["diversity_samples"] == 5
    measures = ("L2", "E_lip", "FTD", "wrist_std", "wrist_speed", "std_ratio", "speed_ratio", "BC", "diversity",
                "L1Div")
    for r in rows:
        assert r["clips"] > 20 and all(np.isfinite([r[k] for k in measures])), r
    assert rows[0]["diversity"] == 0.0  # no template: every draw gives the same take
    assert rows[1]["diversity"] > 0.0  # template-BP: different templates, different takes
    # Reference rows: the real motion on its own audio, and on another clip's audio (BC reacts to the audio).
    real, shuffled = reference["rows"]
    assert (real["L2"], real["E_lip"], real["std_ratio"], real["speed_ratio"]) == (0.0, 0.0, 1.0, 1.0)
    assert real["wrist_std"] > 4.0 and real["diversity"] > 0 and real["L1Div"] > 0
    assert 0 < shuffled["BC"] < real["BC"] and shuffled["L2"] is None
    assert (tmp_path / "eval" / "results.md").read_text().startswith("| model |")
    assert (tmp_path / "eval" / "template_pca.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # the hidden style labels reach every training clip, for the template-space probe
    styles = json.loads((tmp_path / "raw" / "styles.json").read_text())
    train = [r for r in read_index(tmp_path / "data", "bench") if r.split == "train"]
    labels = clip_styles(train, styles)
    assert len(labels) == len(train) and {"dominant_hand", "rest_pose"} <= set(labels[0])


def test_style_probe_finds_structure_and_only_structure():
    """The leave-one-video-out probe recovers labels that the features encode, and stays near chance otherwise."""
    rng = np.random.default_rng(0)
    groups = [f"v{i // 20}" for i in range(200)]
    labels = ["left" if (i // 10) % 2 else "right" for i in range(200)]
    informative = rng.normal(size=(200, 8)) + np.array([[3.0 if lab == "left" else -3.0] + [0] * 7
                                                         for lab in labels])
    good = style_probe(informative, labels, groups)
    assert good["accuracy"] > 0.95 and good["chance"] == 0.5 and good["clips"] == 200
    noise = style_probe(rng.normal(size=(200, 8)), labels, groups)
    assert noise["accuracy"] < 0.7
