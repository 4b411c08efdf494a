"""Key reduction on the default character's 12 s demo take: keys before and after, and the largest error, per
tolerance.

    .venv/bin/python experiments/key_reduction.py [--tolerances 0.1 0.25 0.5 1 2] [--location 0.01]   (bpy 5.0)
    blender -b --factory-startup --python experiments/key_reduction.py -- [...]                        (3.4)

Opens ``rigs/default_character/character.blend`` at 24 fps, registers the add-on and bakes one take of
``sdt_core/data/demo_speech.wav`` with the default model (template row 0, no reduction) through
``bpy.ops.sdt.generate_gestures()``; then each tolerance reduces a copy of that take's action
(``addon.bake.key_reduce.reduce_action``) and the script prints one table row: tolerance (degrees), keys before,
keys after, kept share, the largest rotation error (degrees) and location error (share of the bone's length) left.
Figures are in docs/addon.md ("Controls").
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

import bpy  # noqa: TID251 (runs inside Blender)

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tools")]

from default_scene import open_default_scene  # noqa: E402  (tools/)

from addon import blender_compat  # noqa: E402
from addon.bake import key_reduce, takes  # noqa: E402

SPEECH = REPO / "sdt_core" / "data" / "demo_speech.wav"


def _args() -> argparse.Namespace:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tolerances", type=float, nargs="+", default=[0.1, 0.25, 0.5, 1.0, 2.0])
    parser.add_argument("--location", type=float, default=0.01)
    return parser.parse_args(argv)


def main() -> None:
    args = _args()
    obj = open_default_scene(SPEECH)
    if bpy.ops.sdt.generate_gestures() != {"FINISHED"}:
        raise SystemExit("the take was not made")
    take = takes.find_takes(obj)[-1]
    print(f"Blender {bpy.app.version_string} on {platform.node()}: {SPEECH.name}, {take.record.frames} frames at "
          f"24 fps, default model, row 0")
    print("| tolerance (deg) | keys before | keys after | kept | max rotation error (deg) | max location error |")
    print("|---|---|---|---|---|---|")
    for tol in args.tolerances:
        copy = take.strip.action.copy()
        result = key_reduce.reduce_action(obj, blender_compat.fcurves(copy), tol, args.location)
        print(f"| {tol:g} | {result.keys_before} | {result.keys_after} | {result.keys_after / result.keys_before:.1%} "
              f"| {result.max_rotation_deg:.3f} | {result.max_location:.4f} |")
        blender_compat.remove_action(copy)


if __name__ == "__main__":
    main()
