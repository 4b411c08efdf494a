"""The shipped default model still measures what its model card says, on readers it never heard."""

import json
import shutil

import pytest

from sdt_core.data import DATA_DIR, DEFAULT_MODEL
from sdt_core.dataset.prepare import PrepareConfig, prepare_speaker
from sdt_core.dataset.torch_data import ClipDataset
from sdt_core.evaluation.report import EvalSettings, JoinedClips, evaluate_model
from sdt_core.evaluation.unseen import espeak_sentences, measure_unseen
from sdt_core.formats.checkpoint import load_model
from sdt_core.synthetic.build import build_benchmark
from tests.conftest import FIXTURES

CARD = DATA_DIR / "default_model.json"
pytestmark = pytest.mark.skipif(not DEFAULT_MODEL.is_file(), reason="no default model is shipped yet")


def test_default_model_loads_fast_and_is_small():
    """The default model is a few MB, loads without the network and has its template table and statistics."""
    assert DEFAULT_MODEL.stat().st_size < 40 * 2**20
    model = load_model(DEFAULT_MODEL)
    assert model.num_templates > 100 and model.speaker is not None and model.generator is not None


@pytest.mark.slow
def test_heldout_metrics_match_the_model_card(tmp_path):
    """Rebuilding the held-out readers and evaluating gives the card's L2, E_lip and FTD within 2 %."""
    card = json.loads(CARD.read_text())
    readers = card["heldout_readers"]
    build_benchmark(tmp_path / "raw", seed=1, speakers=readers, fixtures_root=FIXTURES)
    stride = card["training"]["prepare_stride"]
    prepare_speaker(tmp_path / "raw", tmp_path / "data", "heldout",
                    PrepareConfig(stride=stride, idle_clips=-(-65 // stride)))
    model = load_model(DEFAULT_MODEL)
    vae = load_model(DATA_DIR / "benchmark_vae.safetensors")
    held = [ClipDataset(tmp_path / "data", "heldout", split, stats=model.speaker) for split in ("train", "dev")]

    settings = EvalSettings(diversity_samples=1)
    row = evaluate_model(model, JoinedClips(held, model.speaker), vae, settings=settings, name="default").as_dict()
    expected = card["heldout"][card["model"]]
    assert row["clips"] == expected["clips"]
    for key in ("L2", "E_lip", "FTD"):
        assert row[key] == pytest.approx(expected[key], rel=0.02), key


def test_model_card_names_no_path_of_the_training_machine():
    """Every path in the shipped model card is relative (``WORK/...`` as its command names the work folder)."""
    card = json.loads(CARD.read_text())

    def strings(value):
        if isinstance(value, dict):
            return [s for v in value.values() for s in strings(v)]
        if isinstance(value, list):
            return [s for v in value for s in strings(v)]
        return [value] if isinstance(value, str) else []

    assert card["training"]["config"]["out_dir"].startswith("WORK/")
    assert not [s for s in strings(card) if s.startswith(("/", "~")) or s[1:3] == ":\\"]


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed (scripts/test.sh adds it)")
def test_unseen_speech_figures_match_the_model_card(tmp_path):
    """The card's figures on espeak-ng's sentences (ten seeds, the default take) come out again within 2 %, and
    the targets the card says are met are met."""
    card = json.loads(CARD.read_text())["unseen"]
    got = measure_unseen(load_model(DEFAULT_MODEL), espeak_sentences(tmp_path), tuple(range(10))).as_dict()
    for key in ("window_std_pct", "speed_pct", "lip_energy_r", "wrist_gap_pct", "diversity_px"):
        assert got[key] == pytest.approx(card["espeak"][key], rel=0.02), key
    assert got["high_share"] == pytest.approx(card["espeak"]["high_share"], abs=0.005)
    missed = {line.split(": ")[1].split(" =")[0] for line in card["missed"] if line.startswith("espeak-ng")}
    for key, op, value in card["targets"]:
        if key not in missed:
            assert got[key] >= value if op == ">=" else got[key] <= value, key
