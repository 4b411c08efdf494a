"""The Blender half of the demo: animate the default character from the bundled speech, save .blend and .usd.

    .venv/bin/python scripts/demo_blender.py OUT_DIR        (bpy 5.0 as a module; the core runs in-process)

Opens rigs/default_character/character.blend, registers the add-on, runs "Generate from audio" with the default model
on the bundled speech, and writes OUT_DIR/demo.blend and OUT_DIR/demo.usd (the add-on's UsdSkel writer: the skinned
character, its skeleton and animation, and the speech, copied beside it, as a SpatialAudio prim; docs/usd_export.md).
Prints a JSON summary.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import bpy

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import addon  # noqa: E402  (after the path: the add-on package lives in the repository)
from addon.usd import export  # noqa: E402
from rigs import default_character  # noqa: E402
from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH  # noqa: E402


def main(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.open_mainfile(filepath=str(default_character.BLEND))
    if not hasattr(bpy.types.Scene, "sdt"):
        addon.register()
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    settings = scene.sdt
    settings.audio_path = str(DEMO_SPEECH)
    settings.model_path = str(DEFAULT_MODEL)
    settings.start_frame = 1
    armature = bpy.data.objects["SDT_Character"]
    bpy.context.view_layer.objects.active = armature
    result = bpy.ops.sdt.generate_gestures()
    if result != {"FINISHED"}:
        raise SystemExit(f"Generate from audio did not finish: {result}")
    action = armature.animation_data.action
    blend = out / "demo.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    usd = out / "demo.usd"
    export.export_usd(armature, usd, writer="SDT", copy_audio=True)
    summary = {"blend": str(blend), "usd": str(usd), "action": action.name,
               "frames": [scene.frame_start, scene.frame_end], "fps": scene.render.fps}
    print(json.dumps(summary, indent=2))
    return summary


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "out" / "demo")
