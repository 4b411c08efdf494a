"""Shared paths and fixtures: the reference vectors and real fixtures live in ../shared beside the repository."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
REFERENCE = SHARED / "reference"
FIXTURES = SHARED / "fixtures"
SPEECH = FIXTURES / "speech"


@pytest.fixture(scope="session")
def reference_model():
    """The reference SDT-BP checkpoint (random weights) with its Pose2Pose VAE, loaded through the compat layer."""
    from sdt_core.formats.reference_import import load_reference

    return load_reference(REFERENCE / "sdt_bp_random.pth", REFERENCE / "pose2pose_random.pth")


@pytest.fixture(scope="session")
def reference_model_file(tmp_path_factory, reference_model):
    """The reference model saved in our own format, with Oliver's statistics, as `sdt import-reference` does."""
    from sdt_core.data import SPEAKER_STATS
    from sdt_core.formats.checkpoint import save_model
    from sdt_core.formats.reference_import import load_reference
    from sdt_core.keypoints import load_reference_speaker_stats

    stats = load_reference_speaker_stats(SPEAKER_STATS, "oliver")
    model = load_reference(REFERENCE / "sdt_bp_random.pth", REFERENCE / "pose2pose_random.pth", speaker=stats)
    return save_model(model, tmp_path_factory.mktemp("models") / "reference.safetensors")
