"""The 2-D preview button: Generate keeps the take in Blender's session folder, the button writes its skeleton video
with the speech into the panel's folder (H.264 + AAC, as many frames as the take, the audio as long), a new file
each time, and bad settings are refused.

In Blender 3.4 (no torch, no PyAV) the video is written by the core Python (the repository's .venv, found by
discovery); in the bpy 5.0 module, in-process. The video is read back with PyAV in the .venv's Python.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
import unittest
from pathlib import Path

import bpy
from helpers import REPO
from test_addon import AUDIO, AddonTestCase
from test_batch import run_batch

PROBE = """import json, sys, av
with av.open(sys.argv[1]) as f:
    v, a = f.streams.video[0], f.streams.audio[0]
    print(json.dumps({"frames": sum(1 for _ in f.decode(video=0)), "rate": float(v.average_rate),
                      "audio": a.codec_context.name, "seconds": float(a.duration * a.time_base)}))
"""


def _probe(video: str) -> dict:
    out = subprocess.run([str(REPO / ".venv" / "bin" / "python"), "-c", PROBE, video], check=True,
                         capture_output=True, text=True, timeout=120)
    return json.loads(out.stdout)


def _refusal() -> str:
    try:
        bpy.ops.sdt.preview_2d()
    except RuntimeError as exc:  # background Blender turns an ERROR report into RuntimeError
        return str(exc)
    return ""


class PreviewTest(AddonTestCase):
    def character(self) -> Path:
        """The default character, its previews going to a temporary folder (removed after the test)."""
        self.load_character()
        folder = Path(tempfile.mkdtemp(prefix="sdt_preview_test_"))
        self.addCleanup(shutil.rmtree, folder, True)
        bpy.context.scene.sdt.preview_folder = str(folder)
        return folder

    def test_generate_then_preview_writes_the_take_with_its_speech(self):
        folder = self.character()
        assert self.generate(take_mode="TEMPLATE", template_index=0) == {"FINISHED"}
        settings = bpy.context.scene.sdt
        take = Path(settings.preview_take)
        assert take.name == "arctic_a0007 row 0.take.npz", take
        assert take.is_file()
        assert settings.preview_audio == str(AUDIO)
        assert bpy.ops.sdt.preview_2d() == {"FINISHED"}
        video = Path(settings.preview_video)
        assert video == folder / "arctic_a0007 row 0 skeleton.mp4", video
        facts = _probe(str(video))
        seconds = facts.pop("seconds")
        assert facts == {"frames": 60, "rate": 15.0, "audio": "aac"}, facts  # 4 s at 15 fps
        assert abs(seconds - 4.0) < 1e-3, seconds
        assert bpy.ops.sdt.preview_2d() == {"FINISHED"}  # again: a new file, the first one kept
        assert Path(settings.preview_video).name == "arctic_a0007 row 0 skeleton 2.mp4"
        assert video.is_file()

    def test_bad_settings_are_refused_and_write_nothing(self):
        folder = self.character()
        settings = bpy.context.scene.sdt
        assert "no take to preview" in _refusal()
        settings.preview_take = str(folder / "missing.take.npz")
        assert "take file not found" in _refusal()
        take = folder / "kept.take.npz"
        take.write_bytes(b"not a take")
        settings.preview_take = str(take)
        settings.preview_renderer = "WARP"
        assert "choose the photo" in _refusal()
        settings.preview_photo = str(folder / "missing.jpg")
        assert "photo not found" in _refusal()
        settings.preview_renderer = "SKELETON"
        assert "2-D preview failed" in _refusal()  # the core reads the take and says what is wrong with it
        assert sorted(p.name for p in folder.iterdir()) == ["kept.take.npz"]

    def test_the_batch_writes_each_takes_preview(self):
        folder = self.character()
        proc = run_batch(["--audio", str(AUDIO), "--rig", "default", "--out", str(folder), "--preview"])
        assert proc.returncode == 0, proc.stdout + proc.stderr
        take = json.loads((folder / "summary.json").read_text())["takes"][0]
        assert take["outputs"]["preview"] == str(folder / "arctic_a0007.mp4"), take
        facts = _probe(take["outputs"]["preview"])
        assert facts["frames"] == 60, facts


if __name__ == "__main__":
    unittest.main()
