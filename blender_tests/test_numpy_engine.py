"""The numpy engine inside Blender's own Python (Blender 3.4: the system Python, no torch): the stored torch take
reproduced to 1e-4, and speech read through Blender's ``aud`` module close to the torch path on WAV, FLAC, OGG, MP3.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import tempfile
from pathlib import Path

import bpy
import numpy as np
from helpers import FIXTURES, REPO, BlenderTestCase

from sdt_core import numpy_engine
from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH
from sdt_core.inference.template_choice import TemplateChoice
from sdt_core.inference.window_plan import WindowConfig

STORED = REPO / "blender_tests" / "data" / "numpy_engine_torch_take.npz"
CORE_PYTHON = REPO / ".venv" / "bin" / "python"
SPEECH = FIXTURES / "speech"
FILES = {  # name -> (fixture, lossless at 16 kHz: held to 1e-4 like the model itself)
    "wav": (SPEECH / "arctic" / "arctic_a0007.wav", True),
    "flac": (SPEECH / "librispeech" / "librispeech_test-other" / "1688" / "1688-142285-0000.flac", True),
    "ogg": (SPEECH / "rhubarb" / "en_male_watchingtv.ogg", False),  # Vorbis at 44.1 kHz
    "mp3": (None, False),  # the 44.1 kHz OGG's samples encoded as MP3 by the torch side's soundfile
}

# Runs in the core's Python: writes the MP3 and the torch path's take of every file.
TORCH_SIDE = """
import json, sys
import numpy as np, soundfile as sf
from sdt_core.data import DEFAULT_MODEL
from sdt_core.formats.checkpoint import load_model
from sdt_core.inference.generate_file import generate_take
from sdt_core.inference.template_choice import TemplateChoice
files, out = json.loads(sys.argv[1]), sys.argv[2]
wave, rate = sf.read(files["ogg"], dtype="float32")
sf.write(files["mp3"], wave, rate, format="MP3", subtype="MPEG_LAYER_III")
model = load_model(DEFAULT_MODEL)
takes = {name: generate_take(model, path, template=TemplateChoice("row", row=3), seed=0).keypoints
         for name, path in files.items()}
np.savez(out, **takes)
"""


class NumpyEngineTest(BlenderTestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.model = numpy_engine.load_model(DEFAULT_MODEL)
        cls.tmp = Path(tempfile.mkdtemp(prefix="sdt_numpy_engine_"))

    @classmethod
    def tearDownClass(cls) -> None:
        shutil.rmtree(cls.tmp, ignore_errors=True)

    def test_blenders_own_python_reproduces_the_stored_torch_take(self):
        """Demo speech via aud, three blended windows, seeded template: the torch take within 1e-4."""
        if bpy.app.version < (4, 0, 0):
            assert importlib.util.find_spec("torch") is None, "Blender 3.4's system Python should have no torch"
        assert numpy_engine.available_backends()[0] == "aud"
        with np.load(STORED) as z:
            stored = {key: z[key] for key in z.files}
        take = numpy_engine.generate_take(self.model, DEMO_SPEECH, template=TemplateChoice("random"),
                                          seed=int(stored["seed"]), model_id=numpy_engine.model_id(DEFAULT_MODEL),
                                          windows=WindowConfig(int(stored["window"]), int(stored["overlap"])))
        worst = np.abs(take.keypoints - stored["keypoints"]).max() / np.abs(stored["keypoints"]).max()
        print(f"\nnumpy engine in Blender {bpy.app.version_string} against the stored torch take: {worst:.1e}")
        assert take.keypoints.shape == (180, 121, 2)
        assert worst < 1e-4
        assert take.template_info == json.loads(stored["template_info"].item())
        assert take.model_id == stored["model_id"].item()

    def test_speech_through_aud_stays_close_to_the_torch_path(self):
        """wav, flac (16 kHz) within 1e-4; 44.1 kHz OGG and MP3 (decoded by aud, resampled by the engine) within
        0.05 px of the torch path's soundfile + soxr, at a shoulder width of 316 px."""
        if not CORE_PYTHON.is_file():
            self.skipTest(f"no core Python at {CORE_PYTHON} to compute the torch takes")
        files = {name: str(path) if path else str(self.tmp / "speech.mp3") for name, (path, _) in FILES.items()}
        out = self.tmp / "torch_takes.npz"
        proc = subprocess.run([str(CORE_PYTHON), "-c", TORCH_SIDE, json.dumps(files), str(out)], cwd=REPO,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        with np.load(out) as z:
            theirs = {key: z[key] for key in z.files}
        report = []
        for name, (_, lossless) in FILES.items():
            take = numpy_engine.generate_take(self.model, files[name], template=TemplateChoice("row", row=3), seed=0,
                                              audio_backend="aud")
            assert take.keypoints.shape == theirs[name].shape, name
            diff = np.abs(take.keypoints - theirs[name])
            report.append(f"{name} max {diff.max():.4f} px, mean {diff.mean():.5f} px")
            if lossless:
                assert diff.max() / np.abs(theirs[name]).max() < 1e-4, name
            else:
                assert diff.max() < 0.05, name
        print(f"\naud in Blender {bpy.app.version_string} against soundfile + soxr: " + "; ".join(report))

    def test_a_file_aud_cannot_read_is_a_clear_error(self):
        """Refused from its header (aud's data() would end Blender instead of raising)."""
        from sdt_core.errors import AudioError

        bad = self.tmp / "notes.mp3"
        bad.write_text("these are not samples")
        with self.assertRaisesRegex(AudioError, "not an audio file Blender can read"):
            numpy_engine.read_speech(bad, backend="aud")
        with self.assertRaisesRegex(AudioError, "file not found"):
            numpy_engine.read_speech(self.tmp / "missing.wav", backend="aud")
