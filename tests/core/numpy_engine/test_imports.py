"""The numpy engine needs numpy and the standard library only: a take is generated with torch, safetensors,
soundfile, soxr and scipy made unimportable, and none of them is loaded afterwards."""

import subprocess
import sys

import pytest

from sdt_core.data import DEFAULT_MODEL
from tests.conftest import REPO, SPEECH

BLOCKED = ("torch", "safetensors", "soundfile", "soxr", "scipy", "bpy")

SCRIPT = f"""
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {BLOCKED!r}:
            raise ImportError(f"{{name}} is blocked in this test")
sys.meta_path.insert(0, Block())
from sdt_core import numpy_engine
from sdt_core.formats.take_file import save_take
assert numpy_engine.available_backends() == ["wav"], numpy_engine.available_backends()
model = numpy_engine.load_model(sys.argv[1])
take = numpy_engine.generate_take(model, sys.argv[2], seed=1, model_id=numpy_engine.model_id(sys.argv[1]))
save_take(take, sys.argv[3])
loaded = sorted({{m.split(".")[0] for m in sys.modules}} & set({BLOCKED!r}))
print("FRAMES", take.num_frames, "LOADED", loaded)
"""


@pytest.mark.skipif(not DEFAULT_MODEL.is_file(), reason="no default model is shipped yet")
def test_generates_without_torch_or_audio_packages(tmp_path):
    speech = SPEECH / "arctic" / "arctic_a0007.wav"
    take = tmp_path / "take.npz"
    result = subprocess.run([sys.executable, "-c", SCRIPT, str(DEFAULT_MODEL), str(speech), str(take)],
                            capture_output=True, text=True, cwd=REPO, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "FRAMES 60 LOADED []" in result.stdout
    assert take.stat().st_size > 10_000
