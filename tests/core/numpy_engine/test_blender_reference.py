"""The torch take stored for the Blender tests (blender_tests/data/numpy_engine_torch_take.npz) is still what
torch gives, and the numpy engine reproduces it here too (Blender's side runs blender_tests/test_numpy_engine.py)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from sdt_core import numpy_engine
from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH
from sdt_core.inference.template_choice import TemplateChoice
from sdt_core.inference.window_plan import WindowConfig
from tests.conftest import REPO

TOOL = REPO / "tools" / "numpy_engine_reference.py"
STORED = REPO / "blender_tests" / "data" / "numpy_engine_torch_take.npz"

pytestmark = pytest.mark.skipif(not DEFAULT_MODEL.is_file(), reason="no default model is shipped yet")


def test_stored_take_is_current():
    result = subprocess.run([sys.executable, str(TOOL), "--check"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f"{result.stdout}{result.stderr}; run `python {TOOL.relative_to(REPO)}`"


def test_numpy_engine_reproduces_the_stored_take():
    with np.load(STORED) as z:
        stored = {key: z[key] for key in z.files}
    take = numpy_engine.generate_take(numpy_engine.load_model(DEFAULT_MODEL), DEMO_SPEECH,
                                      template=TemplateChoice("random"), seed=int(stored["seed"]),
                                      windows=WindowConfig(int(stored["window"]), int(stored["overlap"])),
                                      model_id=numpy_engine.model_id(DEFAULT_MODEL))
    assert np.abs(take.keypoints - stored["keypoints"]).max() / np.abs(stored["keypoints"]).max() < 1e-4
    assert take.template_info == json.loads(stored["template_info"].item())
    assert take.model_id == stored["model_id"].item()
