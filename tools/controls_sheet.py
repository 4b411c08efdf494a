"""A contact sheet of the panel's controls on the default character: docs/controls.png.

    .venv/bin/python tools/controls_sheet.py [--out docs/controls.png] [--size 240]                  (bpy module)
    blender -b --factory-startup -noaudio --python tools/controls_sheet.py -- [...]                 (3.4)

Opens ``rigs/default_character/character.blend`` at 24 fps and makes one take per row with "Generate from audio"
(the shipped default model, template row 0) of a LibriSpeech reading with a pause from 1.1 to 3.7 s (the speech
fixtures): as generated; Arms strength 0; Hands height +0.3; In silence: Rest. Each take is rendered from the front
with Workbench at the same frames (0.6 s, 2.6 s in the pause, 5 s, 8 s), one row per take, top row first, and the
script prints how far the right hand travels over the take in each row (cm of the character).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import bpy  # noqa: TID251 (runs inside Blender)
import numpy as np
from mathutils import Vector  # noqa: TID251 (runs inside Blender)

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tools")]

from default_scene import open_default_scene  # noqa: E402  (tools/, beside this script)
from rig_contact_sheet import _camera, _look, _render, save_png, sheet  # noqa: E402  (tools/, beside this)

from addon.bake import takes  # noqa: E402

SPEECH = REPO.parent / "shared" / "fixtures" / "speech" / "librispeech" / "librispeech_train-clean-100" / \
    "1926-143879-0000.flac"
SECONDS = (0.6, 2.6, 5.0, 8.0)
ROWS = (("as generated", {}), ("arms strength 0", {"arms_strength": 0.0}),
        ("hands height +0.3", {"hand_height": 0.3}), ("in silence: rest", {"silence": "REST"}))
DEFAULTS = {"arms_strength": 1.0, "hand_height": 0.0, "silence": "OFF"}


def _args() -> argparse.Namespace:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "controls.png")
    parser.add_argument("--size", type=int, default=240)
    return parser.parse_args(argv)


def main() -> None:
    args = _args()
    obj = open_default_scene(SPEECH)
    scene = bpy.context.scene
    settings = scene.sdt
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "OBJECT"
    scene.render.resolution_x, scene.render.resolution_y = args.size, round(args.size * 1.25)
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.render.image_settings.file_format = "PNG"
    for other in scene.objects:
        if other.type == "MESH":
            other.color = (0.75, 0.72, 0.68, 1.0)
    head = obj.matrix_world @ obj.pose.bones["head"].tail
    hips = obj.matrix_world @ obj.pose.bones["spine"].head
    height = (head - hips).z * 1.3
    cam = _camera(scene, "controls_front")
    _look(cam, (head + hips) / 2 - Vector((0.0, 0.0, 0.15 * height)), Vector((0.0, -1.0, 0.0)), 4.0 * height,
          1.65 * height)  # down to the thighs, where hands at rest hang
    frames = [1 + round(s * 24) for s in SECONDS]
    cells = []
    with tempfile.TemporaryDirectory(prefix="sdt_controls_") as work:
        for label, values in ROWS:
            for key, value in {**DEFAULTS, **values}.items():
                setattr(settings, key, value)
            if bpy.ops.sdt.generate_gestures() != {"FINISHED"}:
                raise SystemExit(f"the take '{label}' was not made")
            for t in takes.find_takes(obj)[:-1]:
                t.track.mute = True  # only the newest take plays
            n = takes.find_takes(obj)[-1].record.frames
            hand = []
            for frame in range(1, n + 1, 2):
                scene.frame_set(frame)
                hand.append(np.array(obj.matrix_world @ obj.pose.bones["hand.R"].head))
            travel = np.linalg.norm(np.diff(np.array(hand), axis=0), axis=1).sum() * 100
            print(f"{label}: right hand travels {travel:.1f} cm over {n} frames")
            for frame in frames:
                scene.frame_set(frame)
                cells.append(_render(scene, cam, Path(work) / f"{len(cells)}.png"))
    save_png(sheet(cells, len(frames)), args.out)
    print(f"wrote {args.out}: rows {[r[0] for r in ROWS]}, columns at {SECONDS} s (frames {frames})")


if __name__ == "__main__":
    main()
