"""``sdt demo``: the main job on the embedded default, end to end, with a printed summary of what it wrote.

Steps here: bundled speech -> default model -> take (.npz and .json) -> 2-D preview video with the speech. The
Blender half (the default character animated, .blend, .usd) is ``scripts/demo_blender.py``, run after this by
``scripts/demo.sh``: sdt_core never imports bpy.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

from ..data import DEFAULT_MODEL, DEMO_SPEECH, SPEAKER_STATS
from ..errors import CheckpointError
from ..formats.checkpoint import load_model, model_id, save_model
from ..formats.take_file import save_take
from ..inference.generate_file import generate_take
from ..render.skeleton_video import render_video
from ..render.take_audio import read_soundtrack

log = logging.getLogger(__name__)

# Until a trained default model ships, the demo runs on the reference interoperability checkpoint from
# ../shared/reference (random weights, Oliver's statistics): the pipeline is real, the motion is not meaningful.
_REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference"


def _demo_model(out: Path) -> tuple[Path, str]:
    if DEFAULT_MODEL.is_file():
        return DEFAULT_MODEL, "default model"
    ckpt = _REFERENCE / "sdt_bp_random.pth"
    if not ckpt.is_file():
        raise CheckpointError(f"no default model at {DEFAULT_MODEL} and no reference checkpoint at {ckpt}")
    from ..formats.reference_import import load_reference
    from ..keypoints import load_reference_speaker_stats

    path = out / "reference_random.safetensors"
    if not path.is_file():
        stats = load_reference_speaker_stats(SPEAKER_STATS, "oliver")
        save_model(load_reference(ckpt, speaker=stats, name="reference-random"), path)
    return path, "reference checkpoint with RANDOM weights (no trained default model ships yet): motion is noise"


def run_demo(out: Path, seed: int = 0) -> dict:
    """Run every step into ``out`` and print a JSON summary of the files written."""
    out.mkdir(parents=True, exist_ok=True)
    model_path, origin = _demo_model(out)
    model = load_model(model_path)
    take = generate_take(model, DEMO_SPEECH, seed=seed, model_id=model_id(model_path))
    npz = save_take(take, out / "demo.take.npz")
    js = save_take(take, out / "demo.take.json")
    video = render_video(take, out / "demo_preview.mp4", audio=read_soundtrack(DEMO_SPEECH))
    summary = {"audio": str(DEMO_SPEECH), "model": str(model_path), "model_origin": origin,
               "frames": take.num_frames, "fps": take.fps, "template": take.template_info,
               "take_npz": str(npz), "take_json": str(js), "preview_video": str(video),
               "next": "scripts/demo_blender.py animates the default character from this speech (.blend, .usd)"}
    print(json.dumps(summary, indent=2))
    return summary
