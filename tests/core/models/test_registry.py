"""The model families: which class a file rebuilds, old files without a family, and where baselines cannot run."""

import pytest

from sdt_core.errors import CheckpointError, ConfigError
from sdt_core.formats.checkpoint import save_model
from sdt_core.models.config import ModelConfig
from sdt_core.models.registry import FAMILIES, describe, is_stochastic, model_from_config
from sdt_core.numpy_engine.model import load_model as load_numpy_model
from tests.core.models.baseline_helpers import tiny_config, tiny_model


def test_every_family_is_registered_and_described():
    assert set(FAMILIES) == {"sdt", "s2g", "abd", "moglow"}
    for family in ("s2g", "abd", "moglow"):
        model = model_from_config(tiny_config(family))
        assert type(model) is FAMILIES[family][0] and model.config.family == family
        assert is_stochastic(model) == (family == "moglow")
        assert describe(family).split(" (")[0] in {"Speech2Gesture", "Audio to Body Dynamics", "MoGlow"}


def test_a_config_without_a_family_is_sdt():
    """Files written before the family key existed load as SDT models."""
    d = ModelConfig().to_dict()
    del d["family"], d["family_config"]
    assert ModelConfig.from_dict(d).family == "sdt"
    with pytest.raises(ConfigError, match="unknown model family 'gan'"):
        ModelConfig.from_dict({**d, "family": "gan"})


def test_the_numpy_engine_refuses_a_baseline_by_name(tmp_path):
    """The torch-free engine reads the config (no torch needed for that) and says where a baseline runs."""
    path = save_model(tiny_model("abd"), tmp_path / "abd.safetensors")
    with pytest.raises(CheckpointError, match=r"is a 'abd' model; the numpy engine runs SDT models only"):
        load_numpy_model(path)
