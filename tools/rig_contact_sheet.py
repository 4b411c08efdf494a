"""A contact sheet of each shipped, fixture and generated rig over a take: docs/rigs/<rig>.png, and its figures.

    blender -b --factory-startup -noaudio --python tools/rig_contact_sheet.py -- [--out DIR] [--frames 4] [--only S]
    .venv/bin/python tools/rig_contact_sheet.py [--out DIR] ...                        (the bpy module)

Each rig of ``blender_tests/rig_fit.py`` is brought into an empty scene and generated onto with "Generate from
audio" (the shipped default model, real speech: by default 36.8 s of a read story from the fixtures, template
row 0; ``--template SPEC`` another take, e.g. ``drift``, the panel's default, from seed 0), then measured frame by
frame (``rig_fit.fit``). At ``--frames`` frames spread over the take it is rendered
with Workbench from the front (top row) and from its left side (bottom row), with orthographic cameras framed on
its upper body. It prints each rig's figures: the mean upper-arm forward pitch, how far in front of the shoulders
the hands are where the take holds them low, and how much the wrists and elbows move (cm of a person-sized
character, its arms an adult's 56 cm: ``pose_figures.human_scale``).
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
from pathlib import Path

import bpy  # noqa: TID251 (runs inside Blender)
import numpy as np
from mathutils import Vector  # noqa: TID251 (runs inside Blender)

REPO = Path(__file__).resolve().parents[1]
for path in (REPO / "blender_tests", REPO):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from helpers import FIXTURES  # noqa: E402
from rig_fit import FPS, RIGS_UNDER_TEST, fit  # noqa: E402

from addon.bake import rig_geometry  # noqa: E402
from sdt_core.lifting.pose_figures import low_hand_frames, pose_figures, resample_frames  # noqa: E402

SPEECH = FIXTURES / "speech" / "rhubarb" / "shorted-threelittlekittens_01_rountreesmith.ogg"
BACKGROUND = np.array([0.93, 0.93, 0.93], np.float32)


def _head_top(obj, detection) -> Vector:
    """A point above the top of the head (armature space): bone tails are invented, so a margin of 2 x the
    longer of the neck-to-head distance and the head bone."""
    bone = obj.pose.bones[detection.mapped["head"]]
    neck = obj.pose.bones[detection.mapped["neck"]].head if "neck" in detection.mapped else bone.head
    up = (bone.head - neck) if (bone.head - neck).length > 1e-9 else (bone.tail - bone.head)
    size = max((bone.head - neck).length, bone.length)
    return bone.head + 2.0 * size * up.normalized()


def _upper_body_box(obj, detection, chains) -> tuple[Vector, float]:
    """World centre and height of the region from the hips to the top of the head, arms included."""
    world = obj.matrix_world
    names = [detection.mapped[r] for r in ("head", "neck", "spine", "chest", "hips") if r in detection.mapped]
    names += [getattr(chains[s], a) for s in "RL" for a in ("upper", "elbow", "hand")]
    points = [world @ obj.pose.bones[n].head for n in names] + [world @ _head_top(obj, detection)]
    lo = Vector([min(p[i] for p in points) for i in range(3)])
    hi = Vector([max(p[i] for p in points) for i in range(3)])
    return (lo + hi) / 2, max((hi - lo).z, (hi - lo).x, 1e-6)


def _camera(scene, name: str) -> bpy.types.Object:
    data = bpy.data.cameras.new(name)
    data.type = "ORTHO"
    cam = bpy.data.objects.new(name, data)
    scene.collection.objects.link(cam)
    return cam


def _look(cam, centre: Vector, direction: Vector, distance: float, size: float) -> None:
    cam.location = centre + direction * distance
    cam.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
    cam.data.ortho_scale = size
    cam.data.clip_end = 10 * distance


def _render(scene, cam, path: Path) -> np.ndarray:
    scene.camera = cam
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(path))
    pixels = np.array(image.pixels[:], np.float32).reshape(image.size[1], image.size[0], 4)
    bpy.data.images.remove(image)
    alpha = pixels[..., 3:4]
    pixels[..., :3] = pixels[..., :3] * alpha + BACKGROUND * (1.0 - alpha)
    pixels[..., 3] = 1.0
    return pixels


def _motion_cm(track: np.ndarray, scale: float) -> tuple[float, float]:
    """``(F, 2, 3)`` -> mean and 95th percentile (over frames and sides) of the distance from the take's mean
    position, in cm of a person with 35 cm between the shoulder joints."""
    dev = np.linalg.norm(track - track.mean(axis=0), axis=-1) * scale * 100.0
    return float(dev.mean()), float(np.percentile(dev, 95))


def figures_line(result) -> str:
    """The measured figures of one rig's take (what docs/rigs.md §8 lists)."""
    scale = result.human_scale()
    low = resample_frames(low_hand_frames(result.keypoints), 15.0, FPS, result.lifted.num_frames)
    figures = pose_figures(low, result.in_rig_space("shoulder"), result.in_rig_space("elbow"),
                           result.in_rig_space("wrist"), scale)
    wrist, elbow = (_motion_cm(result.joints[j], scale) for j in ("wrist", "elbow"))
    return (f"{result.name}: arms {result.lifted.info.get('arm_mode')}; {figures.describe()}; wrist motion "
            f"{wrist[0]:.2f} cm mean, {wrist[1]:.2f} cm p95; elbow motion {elbow[0]:.2f} cm mean, {elbow[1]:.2f} cm "
            f"p95; bake {result.report.summary()['arms']}, reach {max(result.report.reach.values()):.1e}")


def render_rig(name: str, frames: int, size: int, work: Path, audio: Path,
               arm_mode: str = "AUTO", template: str = "row:0") -> tuple[list[np.ndarray], str]:
    """Front renders (top row) and side renders (bottom row) of one rig at ``frames`` frames spread over the take,
    and its figures line."""
    result = fit(name, audio, arm_mode, template)
    obj, detection = result.obj, result.detection
    scene = bpy.context.scene
    n = result.lifted.num_frames
    shown = [1 + round(n * (k + 1) / (frames + 1)) for k in range(frames)]
    chains = {s: rig_geometry.arm_chain(obj, detection, s) for s in "RL"}
    c = rig_geometry.frame_rotation(obj, detection, chains)
    turn = obj.matrix_world.to_3x3().normalized()
    forward = (turn @ Vector(c.T @ np.array([0.0, -1.0, 0.0]))).normalized()
    left = (turn @ Vector(c.T @ np.array([1.0, 0.0, 0.0]))).normalized()
    scene.frame_set(shown[0])
    centre, height = _upper_body_box(obj, detection, chains)
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "OBJECT"
    scene.display.shading.show_cavity = True
    scene.render.resolution_x, scene.render.resolution_y = size, round(size * 1.25)
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True  # composited onto a light grey below
    scene.render.image_settings.file_format = "PNG"
    for other in scene.objects:
        if other.type == "MESH":
            other.color = (0.75, 0.72, 0.68, 1.0)
    cameras = {view: _camera(scene, f"sheet_{view}") for view in ("front", "side")}
    _look(cameras["front"], centre, forward, 4.0 * height, 1.25 * height)
    _look(cameras["side"], centre, left, 4.0 * height, 1.25 * height)
    rows: dict[str, list[np.ndarray]] = {"front": [], "side": []}
    for frame in shown:
        scene.frame_set(frame)
        for view, cam in cameras.items():
            rows[view].append(_render(scene, cam, work / f"{view}_{frame}.png"))
    print(f"    frames {shown} of {n}")
    return rows["front"] + rows["side"], figures_line(result)


def sheet(cells: list[np.ndarray], per_row: int) -> np.ndarray:
    """Cells (all one size) laid out ``per_row`` a row, top row first; Blender images are stored bottom row first."""
    h, w = cells[0].shape[:2]
    rows = math.ceil(len(cells) / per_row)
    out = np.ones((rows * h, per_row * w, 4), np.float32)
    for i, cell in enumerate(cells):
        r, col = divmod(i, per_row)
        y = (rows - 1 - r) * h
        out[y:y + h, col * w:(col + 1) * w] = cell
    return out


def save_png(pixels: np.ndarray, path: Path) -> None:
    h, w = pixels.shape[:2]
    image = bpy.data.images.new("contact_sheet", w, h, alpha=True)
    image.pixels.foreach_set(pixels.ravel())
    image.filepath_raw = str(path)
    image.file_format = "PNG"
    image.save()


def slug(name: str) -> str:
    """A file name for a rig: ``GENEA Geneva (BVH: names)`` -> ``genea_geneva_bvh_names``."""
    return "_".join("".join(ch if ch.isalnum() else " " for ch in name.lower()).split())


def main() -> None:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "docs" / "rigs"), help="folder of the sheets (one PNG a rig)")
    parser.add_argument("--audio", default=str(SPEECH), help="the speech (default: 36.8 s of a read story)")
    parser.add_argument("--frames", type=int, default=4, help="frames shown, spread over the take (default 4)")
    parser.add_argument("--size", type=int, default=240, help="width of one render in pixels")
    parser.add_argument("--only", default="", help="render only the rigs whose name contains this")
    parser.add_argument("--arm-mode", default="AUTO", choices=("AUTO", "PROPORTIONAL", "POSITIONS"),
                        help="the panel's Arms setting (POSITIONS: the depth from bone lengths, as before issue 13)")
    parser.add_argument("--template", default="row:0", help="the take's template spec (default row:0; drift: the "
                        "panel's default take, seed 0)")
    parser.add_argument("--suffix", default="", help="added to each sheet's file name")
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="sdt_sheet_"))
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = []
    try:
        for name in RIGS_UNDER_TEST:
            if args.only.lower() not in name.lower():
                continue
            cells, line = render_rig(name, args.frames, args.size, work, Path(args.audio), args.arm_mode,
                                     args.template)
            suffix = ("" if args.arm_mode == "AUTO" else f"_{args.arm_mode.lower()}") + args.suffix
            out = out_dir / f"{slug(name)}{suffix}.png"
            tmp = out.with_name(f".{out.stem}.tmp.png")
            save_png(sheet(cells, args.frames), tmp)
            tmp.replace(out)
            lines.append(line)
            print(f"contact sheet: {out}")
            print(f"    [figures] {line}", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"speech: {args.audio}; Blender {bpy.app.version_string}")
    for line in lines:
        print(f"[figures] {line}")


if __name__ == "__main__":
    main()
