"""``sdt demo``: the main job on the embedded default, end to end, with a printed summary of what it wrote.

Steps here: bundled speech -> the shipped default model -> take (.npz and .json, ``generate_file``) -> 2-D preview
video with the speech. The Blender half (the default character animated, .blend, .usd) is the add-on's headless
batch (``addon/batch.py``), run after this by ``scripts/demo.sh``: sdt_core never imports bpy.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from ..data import DEMO_SPEECH
from ..formats.take_file import save_take
from ..inference.generate_file import generate_file
from ..render.skeleton_video import render_video
from ..render.take_audio import read_soundtrack

log = logging.getLogger(__name__)


def run_demo(out: Path, seed: int = 0) -> dict:
    """Run every step into ``out`` and print a JSON summary of the files written."""
    out.mkdir(parents=True, exist_ok=True)
    made = generate_file(DEMO_SPEECH, out / "demo.take.npz", seed=seed)  # the shipped default model
    take = made.take
    js = save_take(take, out / "demo.take.json")
    video = render_video(take, out / "demo_preview.mp4", audio=read_soundtrack(DEMO_SPEECH))
    summary = {"audio": str(DEMO_SPEECH), "model": str(made.model.path), "model_id": take.model_id,
               "frames": take.num_frames, "fps": take.fps, "template": take.template_info,
               "take_npz": str(made.path), "take_json": str(js), "preview_video": str(video),
               "next": "addon/batch.py (run by scripts/demo.sh) animates the default character (.blend, .usd)"}
    print(json.dumps(summary, indent=2))
    return summary
