"""The add-on's third path: the numpy engine in Blender's own Python when there is neither torch nor a core Python;
the choice between the three, and what "Check setup" reports about it."""

from __future__ import annotations

import time

import numpy as np
import pytest

from addon.core_link import discovery, launch, numpy_provider, setup_check
from addon.core_link.errors import RunnerError
from sdt_core.formats.take_file import load_take
from sdt_core.inference.template_choice import TemplateChoice
from sdt_core.lifting import load_lifted
from sdt_core.worker.protocol import GenerateRequest, lifted_path
from tests.addon.core_link.test_launch import SPEECH, default_character_rig


@pytest.fixture
def fresh():
    discovery.forget()
    yield
    discovery.forget()


def _request(tmp_path, name: str) -> GenerateRequest:
    return GenerateRequest(audio=str(SPEECH), output=str(tmp_path / f"{name}.npz"),
                           template=TemplateChoice("row", row=3), seed=0, rig=default_character_rig(), fps=24.0)


def _run(job):
    while not job.poll():
        time.sleep(0.01)
    return job.stages


@pytest.mark.slow
def test_the_numpy_path_writes_the_take_and_tracks_of_the_torch_path(tmp_path):
    """The same request through the numpy engine and through torch here: keypoints within 1e-4, the same lifted
    tracks to within what that moves them, every stage reported."""
    ours = launch.start_numpy(_request(tmp_path, "numpy"))
    stages = _run(ours)
    assert (ours.mode, ours.error) == ("numpy", None)
    assert {"loading model", "generating", "lifting"} <= set(stages)
    theirs = launch.start_in_process(_request(tmp_path, "torch"))
    _run(theirs)
    a, b = load_take(ours.result), load_take(theirs.result)
    assert np.abs(a.keypoints - b.keypoints).max() / np.abs(b.keypoints).max() < 1e-4
    assert (a.template_info, a.model_id) == (b.template_info, b.model_id)
    lifted_a, lifted_b = load_lifted(lifted_path(ours.result)), load_lifted(lifted_path(theirs.result))
    assert lifted_a.fps == lifted_b.fps == 24.0
    np.testing.assert_allclose(lifted_a.wrist, lifted_b.wrist, atol=1e-4)


def test_a_numpy_failure_and_a_cancel_are_reported(tmp_path):
    bad = GenerateRequest(audio=str(tmp_path / "missing.wav"), output=str(tmp_path / "take.npz"))
    job = launch.start_numpy(bad)
    job.wait(timeout=120)
    assert job.result is None
    assert job.error.endswith("missing.wav: file not found")
    job = launch.start_numpy(_request(tmp_path, "cancelled"))
    job.cancel()
    job.wait(timeout=120)
    assert job.cancelled and job.error == "cancelled"


def test_the_path_choice(monkeypatch, fresh):
    """torch here first; without it the core Python (here the .venv beside the add-on); a core Python set but
    unusable is an error, not a quiet switch to the numpy engine."""
    assert launch.choose_path().kind == launch.IN_PROCESS
    monkeypatch.setenv(launch.ENV_FORCE_SUBPROCESS, "1")
    choice = launch.choose_path()
    assert choice.kind == launch.WORKER
    assert choice.python.endswith(".venv/bin/python")
    monkeypatch.setenv(discovery.ENV_PYTHON, "/usr/bin/false")
    with pytest.raises(RunnerError, match=r"/usr/bin/false from \$SDT_PYTHON cannot run"):
        launch.choose_path()


def test_check_setup_says_which_path_and_why(monkeypatch, fresh, tmp_path):
    report = setup_check.check_setup()
    assert report.path == launch.IN_PROCESS
    assert report.summary == "generation runs with torch in Blender's Python"
    lines = "\n".join(report.findings)
    for expected in (f"numpy {np.__version__}", "torch 2.", "core Python: ", "/.venv/bin/python",
                     f"default_model.safetensors ({_default_name()}, {_default_templates()} templates",
                     "audio: read with soundfile",
                     "path: torch in Blender's Python, because Blender's Python has torch"):
        assert expected in lines, expected
    monkeypatch.setenv(launch.ENV_FORCE_SUBPROCESS, "1")
    assert setup_check.check_setup().path == launch.WORKER
    report = setup_check.check_setup(model_preference=str(tmp_path / "mine.safetensors"))
    assert report.path is None
    assert report.problem == f"model file not found: {tmp_path / 'mine.safetensors'}"
    report = setup_check.check_setup("/usr/bin/false")
    assert report.path is None
    assert report.summary.startswith("generation cannot run: the core Python /usr/bin/false from preferences")


def test_the_numpy_advice_names_the_command_for_this_python():
    advice = numpy_provider.install_advice()
    assert advice.startswith("install it with `")
    assert ("apt-get install python3-numpy" in advice) or ("-m pip install numpy" in advice)


def _default_name() -> str:
    """The shipped default model's name, as its card (``sdt_core/data/default_model.json``) gives it."""
    import json

    from sdt_core.data import DATA_DIR

    return json.loads((DATA_DIR / "default_model.json").read_text())["model"]


def _default_templates() -> int:
    """The number of template rows of the shipped default model (its card counts its training clips)."""
    from sdt_core.data import DEFAULT_MODEL
    from sdt_core.formats.checkpoint import read_header

    return read_header(DEFAULT_MODEL).config.num_templates
