"""Headless batch: one take per speech file on a character, with .usd / .blend outputs and a JSON summary.

    blender -b [scene.blend] --python-exit-code 3 --python addon/batch.py -- --audio a.wav [--audio b.wav ...]
            --rig NAME_OR_FILE --out DIR [--map FILE_OR_NAME] [--template SPEC] [--seed N] [--fps 24] [--usd]
            [--blend] [--preview] ...
    python -m addon.batch --audio a.wav --rig default --out DIR [--scene scene.blend] ...   (bpy as a module)

``--rig`` is ``default`` (the bundled character), an object in the scene, or a rig file (.blend, .fbx, .glb,
.gltf) imported once. Every speech file starts from the same prepared scene (reloaded per file), gets one new action
through the add-on's own operator (``sdt.generate_gestures``) and, on request, ``OUT/<stem>.usd`` (the SDT UsdSkel
writer, or Blender's own with ``--usd-writer blender`` on 4.1+), ``OUT/<stem>.blend`` and ``OUT/<stem>.mp4`` (the
2-D preview with the speech, ``sdt.preview_2d``). ``OUT/summary.json``
lists every file's result. The exit status is 0 when every file worked, 1 when any failed (the reasons on stderr),
2 for bad arguments, an OUT that cannot be written or is in use, or a scene/rig that cannot be prepared (all checked
before any work), 130/143 when SIGINT/SIGTERM stopped it. A failed file does not stop the others unless
``--fail-fast`` is given, and leaves nothing in OUT. Nothing in OUT is replaced: a name in use gets ``_1``, ``_2``...
(unless ``--overwrite``); ``--resume`` keeps the complete takes of an earlier run of the same request. The default
model is used unless ``--model`` names another. OUT's handling lives in ``batch_outputs``, the signals in
``batch_signals``, the input checks in ``batch_inputs`` (bpy-free, tested with pytest).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import shutil
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

import bpy

if __package__:
    _PKG_NAME = __package__
else:  # run as a script file (blender --python addon/batch.py): import the add-on package by its folder
    _HERE = Path(__file__).resolve().parent
    if str(_HERE.parent) not in sys.path:
        sys.path.insert(0, str(_HERE.parent))
    _PKG_NAME = _HERE.name

if TYPE_CHECKING:
    from sdt_core.inference.template_choice import TemplateChoice

    from .batch_signals import StopOnSignal

RIG_FILE_SUFFIXES = (".blend", ".fbx", ".glb", ".gltf")
OUTPUT_SUFFIXES = (".usd", ".blend", ".take.npz", ".mp4")  # a name is in use in OUT when any of these exists


def _module(name: str):
    return importlib.import_module(f"{_PKG_NAME}.{name}")


class BatchError(_module("errors").AddonError):
    """The batch cannot start (bad arguments, scene or rig); the message is for the user."""


def script_args(argv: list[str]) -> list[str]:
    """Arguments after ``--`` (the Blender binary), else after the program name (``python -m``)."""
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return argv[1:]


def parse_args(args: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="sdt-batch", description=__doc__.split("\n\n")[0])
    parser.add_argument("--audio", action="extend", nargs="+", required=True, metavar="FILE",
                        help="speech files (wav, flac, ogg, mp3) or folders of them; one take per file; may be "
                             "repeated (--audio a.wav --audio b.wav, or --audio *.wav)")
    parser.add_argument("--rig", default="default", metavar="NAME_OR_FILE",
                        help="'default' (the bundled character), an armature object in the scene, or a rig file "
                             "(.blend, .fbx, .glb, .gltf) (default: default)")
    parser.add_argument("--armature", default="", metavar="NAME",
                        help="which armature to use when the rig file holds several")
    parser.add_argument("--map", default="", metavar="FILE_OR_NAME",
                        help="a rig-map JSON file or a built-in map name (default: detected from bone names)")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    parser.add_argument("--scene", default="", metavar="FILE.blend",
                        help="scene to start from (with the Blender binary, the .blend before --python works too)")
    parser.add_argument("--model", default="", metavar="FILE", help="gesture model (default: the bundled model)")
    parser.add_argument("--template", default="drift", metavar="SPEC",
                        help="drift[:HOLD_S[:EASE_S]] (a style that shifts every ~4 s between templates drawn from "
                             "--seed), random (one template drawn from --seed), row:I, blend:I:J:W, vector:FILE (a "
                             "32-d template, .npy or text) or normal (a draw from N(0, I) with --seed) "
                             "(default: drift)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the take (default: 0)")
    parser.add_argument("--fps", type=float, default=0.0, help="scene frame rate (default: the scene's)")
    parser.add_argument("--start-frame", type=int, default=1, help="frame where the speech starts (default: 1)")
    parser.add_argument("--strength", type=float, default=1.0, help="motion strength (default: 1)")
    parser.add_argument("--smoothing", type=float, default=0.5, help="smoothing 0..1 (default: 0.5)")
    for part, what in (("arms", "the arms and the upper body's lean"), ("hands", "the finger curls"),
                       ("head", "the head's turns and nods"), ("face", "the jaw, eyelids and brows")):
        parser.add_argument(f"--{part}-strength", type=float, default=1.0, metavar="S",
                            help=f"strength of {what}, 0..2, times --strength (default: 1)")
    parser.add_argument("--hand-height", type=float, default=0.0, metavar="W",
                        help="raise (+) or lower (-) both hands by W shoulder widths, -1..1 (default: 0)")
    parser.add_argument("--hand-spread", type=float, default=0.0, metavar="W",
                        help="move both hands outward (+) or inward (-) by W shoulder widths, -1..1 (default: 0)")
    parser.add_argument("--head-pitch", type=float, default=0.0, metavar="DEG",
                        help="degrees added to the head's pitch, + down, -30..30 (default: 0)")
    parser.add_argument("--reduce-keys", type=float, default=0.0, metavar="DEG",
                        help="after the bake, remove the keys that linear interpolation reproduces within DEG degrees "
                             "(rotations) and --reduce-location (locations); 0: keep every key (default: 0)")
    parser.add_argument("--reduce-location", type=float, default=0.01, metavar="SHARE",
                        help="the key reduction's location tolerance, a share of the bone's length (default: 0.01)")
    parser.add_argument("--regenerate", type=_range_spec, default=None, metavar="FIRST:LAST:SPEC",
                        help="after each take, make its frames FIRST..LAST again with the template SPEC (random uses "
                             "--seed + 1) and crossfade them in (e.g. 40:80:row:12)")
    parser.add_argument("--crossfade", type=int, default=6, metavar="N",
                        help="frames on each side of --regenerate's range over which the new motion blends in "
                             "(default: 6)")
    parser.add_argument("--silence", choices=("off", "rest", "keep"), default="off",
                        help="where the speech is quiet for over 0.5 s: off (the model's motion), rest (ease into "
                             "the rest pose) or keep (hold the pose) (default: off)")
    parser.add_argument("--arm-mode", choices=("auto", "proportional", "positions"), default="auto",
                        help="how the speaker's arms fit the rig's: proportional keeps the speaker's arm angles, "
                             "positions the take's hand positions (a rig with longer arms holds them forward); "
                             "auto: proportional wherever the rig's arm proportions differ from the speaker's "
                             "(default: auto)")
    parser.add_argument("--usd", action="store_true", help="write OUT/<audio stem>.usd")
    parser.add_argument("--usd-writer", choices=("sdt", "blender"), default="sdt",
                        help="sdt: our UsdSkel writer (any Blender); blender: Blender's exporter (4.1+)")
    parser.add_argument("--copy-audio", action="store_true",
                        help="copy each speech file into OUT and reference the copy from the .usd (self-contained)")
    parser.add_argument("--blend", action="store_true", help="write OUT/<audio stem>.blend")
    parser.add_argument("--takes", action="store_true",
                        help="keep each take's 2-D keypoints as OUT/<audio stem>.take.npz (docs/take_format.md)")
    parser.add_argument("--preview", action="store_true",
                        help="write OUT/<audio stem>.mp4: the take's 2-D skeleton video with its speech")
    parser.add_argument("--fail-fast", action="store_true", help="stop at the first failed file")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace outputs of the same names in OUT (default: keep them, write NAME_1.usd ...)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the takes an earlier run into OUT completed with the same settings and inputs")
    parser.add_argument("--python", default="", metavar="PYTHON",
                        help="the core's Python for a Blender without torch (default: discovered)")
    return parser.parse_args(args)


def _range_spec(text: str) -> tuple[int, int, str]:
    """``--regenerate FIRST:LAST:SPEC`` as (first, last, template spec)."""
    first, _, rest = text.partition(":")
    last, _, spec = rest.partition(":")
    try:
        a, b = int(first), int(last)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected FIRST:LAST:SPEC with whole frames, got {text!r}") from None
    if b < a or not spec:
        raise argparse.ArgumentTypeError(f"expected FIRST <= LAST and a template spec, got {text!r}")
    return a, b, spec


def check_template(spec: str) -> TemplateChoice:
    """``--template``, parsed once (a vector file made absolute); BatchError when it is not a valid spec."""
    from sdt_core.errors import TemplateError
    from sdt_core.inference.template_choice import TemplateChoice

    try:
        choice = TemplateChoice.parse(spec)
    except TemplateError as exc:
        raise BatchError(f"--template {spec!r}: {exc}") from exc
    if choice.kind == "vector":
        vector = Path(choice.vector_path).expanduser()
        if not vector.is_file():
            raise BatchError(f"--template {spec!r}: no such file {vector}")
        return replace(choice, vector_path=str(vector.resolve()))
    return choice


AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".mp3")


def expand_audio(paths: list[str]) -> list[str]:
    """The speech files: each path as given, a folder replaced by its audio files (sorted, not recursive)."""
    out: list[str] = []
    for path in paths:
        folder = Path(path).expanduser()
        if folder.is_dir():
            found = sorted(str(f) for f in folder.iterdir() if f.suffix.lower() in AUDIO_SUFFIXES and f.is_file())
            if not found:
                raise BatchError(f"--audio {path}: the folder holds no {'/'.join(AUDIO_SUFFIXES)} files")
            out += found
        else:
            out.append(path)
    return out


def _set_fps(scene: bpy.types.Scene, fps: float) -> None:
    if fps <= 0:
        return
    whole = round(fps)
    if abs(whole - fps) < 1e-6:
        scene.render.fps, scene.render.fps_base = int(whole), 1.0
    else:  # 23.976, 29.97: Blender stores fps / fps_base
        up = int(-(-fps // 1))
        scene.render.fps, scene.render.fps_base = up, up / fps


def _allow_numpy_bool() -> None:
    """Blender 3.x's glTF importer still uses ``np.bool``, removed from numpy 1.24 (machine_facts.md)."""
    if bpy.app.version >= (4, 0, 0):
        return
    import numpy

    if "bool" not in vars(numpy):
        numpy.bool = bool


def _new_objects(before: set) -> list[bpy.types.Object]:
    return [o for o in bpy.data.objects if o not in before]


def _append_blend(path: Path) -> None:
    with bpy.data.libraries.load(str(path), link=False) as (source, target):
        target.objects = list(source.objects)
    collection = bpy.context.scene.collection
    for obj in target.objects:
        if obj is not None and obj.name not in collection.objects:
            collection.objects.link(obj)


def _default_rig_file() -> Path:
    core_path = _module("core_link.core_path")
    root = core_path.ensure_importable()
    return Path(root) / "rigs" / "default_character" / "character.blend"


def prepare_rig(rig: str, armature: str = "") -> bpy.types.Object:
    """The armature to animate: found in the scene, or brought in from the default character or a rig file."""
    if rig != "default" and rig in bpy.data.objects and Path(rig).suffix.lower() not in RIG_FILE_SUFFIXES:
        obj = bpy.data.objects[rig]
        armature_obj = _module("bake.rig_access").armature_of(obj)  # a character's mesh stands for its armature
        if armature_obj is None:
            raise BatchError(f"--rig {rig!r} is a {obj.type.lower()} with no armature (no Armature modifier, no "
                             "armature parent)")
        return armature_obj
    path = _default_rig_file() if rig == "default" else Path(rig).expanduser()
    if not path.is_file():
        raise BatchError(f"--rig {rig!r}: no object of that name in the scene and no such file"
                         + (f" ({RIG_FILE_SUFFIXES} are read)" if path.suffix else ""))
    before = set(bpy.data.objects)
    suffix = path.suffix.lower()
    if suffix not in RIG_FILE_SUFFIXES:
        raise BatchError(f"--rig {path}: unsupported rig file; use one of {', '.join(RIG_FILE_SUFFIXES)}")
    _import_rig_file(path, suffix)
    armatures = [o for o in _new_objects(before) if o.type == "ARMATURE"]
    if armature:
        chosen = [o for o in armatures if o.name == armature]
        if not chosen:
            raise BatchError(f"{path} has no armature named {armature!r}; it has: "
                             + ", ".join(o.name for o in armatures))
        return chosen[0]
    if not armatures:
        raise BatchError(f"{path} holds no armature")
    if len(armatures) > 1:
        raise BatchError(f"{path} holds several armatures ({', '.join(o.name for o in armatures)}); "
                         "pick one with --armature")
    return armatures[0]


def _import_rig_file(path: Path, suffix: str) -> None:
    """Bring a rig file's objects into the scene; a damaged or foreign file is one BatchError line naming it."""
    inputs = _module("batch_inputs")
    try:
        inputs.check_file_kind(path, "--rig")
    except inputs.InputError as exc:
        raise BatchError(str(exc)) from exc
    try:
        if suffix == ".blend":
            _append_blend(path)
            return
        if suffix == ".fbx":
            result = bpy.ops.import_scene.fbx(filepath=str(path))
        else:
            _allow_numpy_bool()
            result = bpy.ops.import_scene.gltf(filepath=str(path))
    except (RuntimeError, OSError, ValueError) as exc:  # Blender's reader, or an importer's traceback
        raise BatchError(f"--rig {path} cannot be read: {_blend_hint(inputs.one_line(exc))}") from exc
    if result != {"FINISHED"}:
        raise BatchError(f"--rig {path}: importing it returned {result}")


def _blend_hint(message: str) -> str:
    """Blender's "not a blend file" for a file that starts like one: most likely a newer Blender's."""
    if "not a blend file" in message:
        return f"{message} (damaged, or saved by a newer Blender than this {bpy.app.version_string})"
    return message


def _open_scene(scene_file: Path) -> None:
    """Open ``--scene``: a damaged file, or one saved by a newer Blender, is one BatchError line naming it."""
    inputs = _module("batch_inputs")
    if not scene_file.is_file():
        raise BatchError(f"--scene {scene_file}: no such file")
    try:
        inputs.check_file_kind(scene_file, "--scene")
        bpy.ops.wm.open_mainfile(filepath=str(scene_file))
    except inputs.InputError as exc:
        raise BatchError(str(exc)) from exc
    except RuntimeError as exc:
        raise BatchError(f"--scene {scene_file} cannot be opened: {_blend_hint(inputs.one_line(exc))}") from exc
    saved_by = tuple(bpy.data.version)
    if inputs.newer_than(saved_by, tuple(bpy.app.version)):
        raise BatchError(f"--scene {scene_file} was saved by Blender {saved_by[0]}.{saved_by[1]}, newer than this "
                         f"Blender {bpy.app.version_string}: open and save it in this version first")


def _apply_map(settings, map_arg: str) -> None:
    if not map_arg:
        settings.rigmap_mode = "AUTO"
        return
    if Path(map_arg).expanduser().is_file():
        settings.rigmap_mode, settings.rigmap_file = "FILE", str(Path(map_arg).expanduser().resolve())
        return
    _module("core_link.core_path").ensure_importable()
    from rigs.rigmap import builtin_maps

    if map_arg not in builtin_maps():
        raise BatchError(f"--map {map_arg!r}: no such file and no built-in map of that name (built-in: "
                         + ", ".join(sorted(builtin_maps())) + ")")
    settings.rigmap_mode, settings.rigmap_builtin = "BUILTIN", map_arg


def _ensure_registered() -> None:
    if not hasattr(bpy.types.Scene, "sdt"):
        importlib.import_module(_PKG_NAME).register()


def _save_blend(path: Path) -> None:
    """Save a copy of the current file to ``path`` atomically (a temp file beside it, then a rename)."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.blend")
    try:
        result = bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True)
        if result != {"FINISHED"}:
            raise RuntimeError(f"saving {path} returned {result}")
        tmp.replace(path)
    finally:
        for leftover in (tmp, tmp.with_suffix(".blend1"), tmp.with_name(tmp.name + "@")):  # @: Blender's own temp
            leftover.unlink(missing_ok=True)


def _one_take(args: argparse.Namespace, armature_name: str, audio: str, stem: str, out: Path) -> dict:
    """Generate, bake and write one file's outputs as ``OUT/<stem>.*``; any failure raises (the caller rolls back)."""
    scene = bpy.context.scene
    settings = scene.sdt
    settings.audio_source = "FILE"
    settings.audio_path = str(Path(audio).expanduser().resolve())
    obj = bpy.data.objects[armature_name]
    settings.armature = obj
    try:
        take = str(out / f"{stem}.take.npz") if args.takes else ""
        bpy.ops.sdt.generate_gestures(armature=armature_name, template=str(args.template), save_take=take)
    except RuntimeError as exc:  # the operator's ERROR report
        raise BatchError(_module("batch_inputs").one_line(exc)) from exc
    strip = _module("bake.takes").newest_take(obj)  # the take is layered on its own NLA track
    if strip is None:
        raise BatchError("the generator made no take")
    action = strip.action
    start, end = round(strip.frame_start), round(strip.frame_end)
    if args.regenerate is not None:
        _regenerate(args, obj, armature_name)
    entry: dict = {"action": action.name, "frames": [start, end], "outputs": {}}
    if args.regenerate is not None:
        entry["regenerated"] = json.loads(action[_module("bake.takes").TAKE_KEY]).get("regenerated", [])
    if "sdt_bake" in action:  # what the bake used and how well the rig followed (reach, warnings, arm mode)
        entry["bake"] = json.loads(action["sdt_bake"])
    record = _module("bake.takes").TakeRecord.of(action)
    if record is not None and record.pushed_down:  # the rig's own action played over the take: pushed down
        entry["pushed_down"] = record.pushed_down
    if args.takes:
        entry["outputs"]["take"] = str(out / f"{stem}.take.npz")
    if args.preview:
        target = out / f"{stem}.mp4"
        try:
            bpy.ops.sdt.preview_2d(output=str(target))
        except RuntimeError as exc:  # the operator's ERROR report
            raise BatchError(_module("batch_inputs").one_line(exc)) from exc
        entry["outputs"]["preview"] = str(target)
    if args.usd:
        usd_export = _module("usd.export")
        target = out / f"{stem}.usd"
        try:
            result = usd_export.export_usd(obj, target, writer=args.usd_writer.upper(), frame_range=(start, end),
                                           copy_audio=args.copy_audio, python=args.python)
        except usd_export.UsdExportError as exc:
            raise BatchError(f"USD export: {exc}") from exc
        entry["outputs"]["usd"] = result.path
    if args.blend:
        target = out / f"{stem}.blend"
        _save_blend(target)
        entry["outputs"]["blend"] = str(target)
    return entry


def _write_summary(path: Path, summary: dict) -> bool:
    """Write the summary atomically; False (and a line on stderr) when it cannot be written (a full disk)."""
    from sdt_core.errors import OutputError
    from sdt_core.formats.atomic import atomic_write

    try:
        atomic_write(path, lambda f: f.write((json.dumps(summary, indent=2) + "\n").encode()))
    except OutputError as exc:
        print(f"sdt-batch: {exc}", file=sys.stderr)
        return False
    return True


def _detection_summary(obj: bpy.types.Object) -> dict:
    """What the rig map (detected, or the one given) resolves on the armature; BatchError when it cannot."""
    settings = bpy.context.scene.sdt
    bridge = _module("bake.bridge")
    try:
        detection = bridge.resolve_rigmap(obj, settings.rigmap_mode, settings.rigmap_builtin, settings.rigmap_file)
    except Exception as exc:
        from sdt_core.errors import SdtError

        if not isinstance(exc, SdtError):
            raise
        raise BatchError(f"rig map: {exc}") from exc
    return detection.summary()


def _prepare(args: argparse.Namespace, work: Path) -> tuple[Path, str, dict]:
    """Open the scene, register the add-on, bring in the rig, set fps and the take; save it as the base file.
    Returns the base file, the armature's name and what the rig map resolves on it."""
    if args.scene:
        _open_scene(Path(args.scene).expanduser())
    elif not bpy.data.filepath:
        bpy.ops.wm.read_factory_settings(use_empty=True)
    _ensure_registered()
    obj = prepare_rig(args.rig, args.armature)
    scene = bpy.context.scene
    _set_fps(scene, args.fps)
    settings = scene.sdt
    _apply_map(settings, args.map)
    settings.seed = args.seed
    if args.model:
        model = Path(args.model).expanduser()
        if not model.is_file():
            raise BatchError(f"--model {model}: no such file")
        settings.model_path = str(model.resolve())
    settings.start_frame = args.start_frame
    settings.strength, settings.smoothing = args.strength, args.smoothing
    settings.arm_mode = args.arm_mode.upper()
    _apply_controls(settings, args)
    settings.action_name = ""
    if args.python:
        os.environ["SDT_PYTHON"] = args.python
    if args.usd and args.usd_writer == "blender" and not _module("usd.export").blender_exporter_available():
        raise BatchError(f"--usd-writer blender needs Blender 4.1 or later (this is {bpy.app.version_string})")
    base = work / "base.blend"
    result = bpy.ops.wm.save_as_mainfile(filepath=str(base), copy=True)
    if result != {"FINISHED"}:
        raise BatchError(f"cannot save the prepared scene: {result}")
    return base, obj.name, _detection_summary(obj)


def _regenerate(args: argparse.Namespace, obj: bpy.types.Object, armature_name: str) -> None:
    """``--regenerate``: frames FIRST..LAST of the take just made, again with SPEC, crossfaded in."""
    first, last, spec = args.regenerate
    track = _module("bake.takes").find_takes(obj)[-1].track
    bpy.context.scene.sdt.seed = args.seed + 1  # a random SPEC draws another take than the first
    try:
        result = bpy.ops.sdt.generate_gestures(armature=armature_name, template=spec, regenerate=track.name,
                                               range_first=first, range_last=last, crossfade=args.crossfade)
    except RuntimeError as exc:  # the operator's ERROR report
        raise BatchError(_module("batch_inputs").one_line(exc)) from exc
    if result != {"FINISHED"}:
        raise BatchError(f"--regenerate {first}:{last}:{spec} did not finish")


def _apply_controls(settings: Any, args: argparse.Namespace) -> None:
    """The control flags into the scene's settings, checked as the lifting checks them (a BatchError names the
    flag's problem)."""
    import math

    from sdt_core.errors import SdtError
    from sdt_core.lifting.controls import LiftControls

    try:
        LiftControls(arms=args.arms_strength, hands=args.hands_strength, head=args.head_strength,
                     face=args.face_strength, hand_height=args.hand_height, hand_spread=args.hand_spread,
                     head_pitch_deg=args.head_pitch, silence=args.silence)
    except SdtError as exc:
        raise BatchError(f"controls: {exc}") from exc
    settings.arms_strength, settings.hands_strength = args.arms_strength, args.hands_strength
    settings.head_strength, settings.face_strength = args.head_strength, args.face_strength
    settings.hand_height, settings.hand_spread = args.hand_height, args.hand_spread
    settings.head_pitch, settings.silence = math.radians(args.head_pitch), args.silence.upper()
    if not (0.0 <= args.reduce_keys <= 10.0 and 0.0001 <= args.reduce_location <= 0.5):
        raise BatchError(f"--reduce-keys must be 0..10 degrees and --reduce-location 0.0001..0.5, got "
                         f"{args.reduce_keys} and {args.reduce_location}")
    settings.reduce_keys = args.reduce_keys > 0
    if settings.reduce_keys:
        settings.reduce_rotation = args.reduce_keys
    settings.reduce_location = args.reduce_location


def _check_rigmap(obj: bpy.types.Object, settings: Any) -> list[str]:
    """The rig map every file will use, checked once: a swapped map is an error, absent bones are warnings."""
    from rigs.rigmap import RigMapError

    bridge = _module("bake.bridge")
    try:
        detection = bridge.resolve_rigmap(obj, settings.rigmap_mode, settings.rigmap_builtin, settings.rigmap_file)
    except (RigMapError, bridge.BridgeError) as exc:
        raise BatchError(str(exc)) from exc
    for warning in detection.warnings:
        print(f"sdt-batch: warning: {warning}", file=sys.stderr)
    return list(detection.warnings)


def _file_digest(path: str) -> str | None:
    """sha256 of an input file named by an argument (None when the argument names no file)."""
    file = Path(path).expanduser() if path else None
    return _module("batch_outputs").sha256(file) if file is not None and file.is_file() else None


def _request(args: argparse.Namespace) -> dict:
    """What decides a take's outputs, with the content of every input file: ``--resume`` keeps a take only when
    its run asked for exactly this."""
    from sdt_core.data import resolve_model_path
    from sdt_core.errors import CheckpointError

    try:
        model = str(resolve_model_path(args.model or None))
    except CheckpointError:  # no default model installed: each file will say so
        model = ""
    template = str(args.template)
    return {"blender": bpy.app.version_string, "rig": args.rig, "rig_sha256": _file_digest(args.rig),
            "armature": args.armature, "map": args.map, "map_sha256": _file_digest(args.map),
            "scene": args.scene, "scene_sha256": _file_digest(args.scene),
            "model_sha256": _file_digest(model), "template": template,
            "template_sha256": _file_digest(template.partition(":")[2]) if template.startswith("vector:") else None,
            "seed": args.seed, "fps": args.fps, "start_frame": args.start_frame, "strength": args.strength,
            "smoothing": args.smoothing, "usd": args.usd, "usd_writer": args.usd_writer,
            "copy_audio": args.copy_audio, "blend": args.blend, "takes": args.takes, "preview": args.preview,
            "arm_mode": args.arm_mode, "controls": [args.arms_strength, args.hands_strength, args.head_strength,
                                                    args.face_strength, args.hand_height, args.hand_spread,
                                                    args.head_pitch, args.silence],
            "reduce_keys": [args.reduce_keys, args.reduce_location],
            "regenerate": list(args.regenerate) if args.regenerate else None, "crossfade": args.crossfade}


def _input_files(args: argparse.Namespace) -> set[Path]:
    """Every file the run reads (speech, scene, rig, map, model, template vector), resolved."""
    named = [*args.audio, args.scene, args.rig, args.map, args.model]
    template = str(args.template)
    if template.startswith("vector:"):
        named.append(template.partition(":")[2])
    return {Path(p).expanduser().resolve() for p in named if p and Path(p).expanduser().is_file()}


FULL_DISK_BYTES = 1 << 20  # OUT with less free space than this after a failure: say the disk is full


def _disk_full_note(out: Path) -> str:
    """A note for a file's error when OUT's disk is (nearly) full, else an empty string.

    USD's and Blender's own messages for a full disk ("bad arguments to mmap()", "Cannot open file") do not say so.
    """
    try:
        free = shutil.disk_usage(out).free
    except OSError:
        return ""
    return f" ({out} has {free // 1024} kB free: the disk is full)" if free < FULL_DISK_BYTES else ""


class _Batch:
    """One run over the speech files: the summary it keeps, and each file done, failed, resumed or rolled back."""

    def __init__(self, args: argparse.Namespace, out: Path, summary_path: Path, stop: StopOnSignal) -> None:
        self.args, self.out, self.summary_path, self.stop = args, out, summary_path, stop
        outputs = _module("batch_outputs")
        self.rollback = outputs.Rollback(out, keep={outputs.LOCK_NAME, summary_path.name})
        self.summary: dict = {"blender": bpy.app.version_string, "rig": args.rig, "map": args.map or "auto",
                              "model": args.model or "default", "template": str(args.template), "seed": args.seed,
                              "arm_mode": args.arm_mode, "takes": [], "ok": 0, "failed": 0}
        self.current: dict | None = None  # the entry of the file in progress

    def fail_start(self, exc: Exception) -> int:
        print(f"sdt-batch: {exc}", file=sys.stderr)
        self.summary["error"] = str(exc)
        self._save()
        return 2

    def _save(self) -> bool:
        with self.stop.held():  # a signal mid-write would leave the summary's temp file behind
            return _write_summary(self.summary_path, self.summary)

    def run(self, base: Path, armature: str) -> int:
        args, outputs = self.args, _module("batch_outputs")
        request = _request(args)
        self.summary["request"] = request
        kept = outputs.resumable(self.out, request) if args.resume else {}
        inputs = _input_files(args)

        def in_use(name: str) -> bool:  # an input is never an output, even with --overwrite
            paths = [(self.out / f"{name}{suffix}").resolve() for suffix in OUTPUT_SUFFIXES]
            return any(p in inputs for p in paths) or (not args.overwrite and any(p.exists() for p in paths))

        names = outputs.unique_names([Path(a).stem or "take" for a in args.audio], in_use)
        loaded = True  # the prepared scene is the open file before the first take
        for i, (audio, name) in enumerate(zip(args.audio, names, strict=True), start=1):
            started = time.perf_counter()
            source = Path(audio).expanduser().resolve()
            digest = _file_digest(str(source))
            earlier = kept.pop((str(source), digest), None) if digest else None
            if earlier is not None:
                self._record({**earlier, "resumed": True}, i, started)
                continue
            self.current = {"audio": str(source), "audio_sha256": digest, "name": name}
            self.rollback.mark()
            try:
                if not loaded:
                    bpy.ops.wm.open_mainfile(filepath=str(base))
                    self.stop.check()  # a signal while Blender's handlers ran
                loaded = False
                self.current.update(_one_take(args, armature, audio, name, self.out))
                self.stop.check()  # a signal an operator swallowed: the file is not done
                self.current["sha256"] = outputs.checksums(self.current["outputs"])
                self.current["ok"] = True
            except Exception as exc:  # that file's failure, whatever it is; OUT is left as before it
                self.stop.check()  # unless a signal caused it
                text = str(exc) if isinstance(exc, BatchError) else _module("batch_inputs").one_line(exc)
                text += _disk_full_note(self.out)  # before the roll-back frees the space
                self.rollback.undo()
                self.current.update(ok=False, error=text, outputs={})
                print(f"sdt-batch: {audio}: {text}", file=sys.stderr)
            entry, self.current = self.current, None
            self._record(entry, i, started)
            if not entry["ok"] and args.fail_fast:
                self.summary["stopped"] = "--fail-fast"
                self.summary["skipped"] = [str(Path(a).expanduser().resolve()) for a in args.audio[i:]]
                break
        return self.finish()

    def _record(self, entry: dict, i: int, started: float) -> None:
        entry["seconds"] = round(time.perf_counter() - started, 3)
        self.summary["takes"].append(entry)
        self.summary["ok" if entry["ok"] else "failed"] += 1
        state = ("ok (kept from an earlier run)" if entry.get("resumed") else "ok") if entry["ok"] else "FAILED"
        print(f"[{i}/{len(self.args.audio)}] {Path(entry['audio']).name}: {state} ({entry['seconds']:.1f} s)",
              flush=True)
        self._save()

    def finish(self) -> int:
        saved = self._save()
        print(f"sdt-batch: {self.summary['ok']} ok, {self.summary['failed']} failed; summary: "
              f"{self.summary_path if saved else 'not written'}", flush=True)
        return 0 if self.summary["failed"] == 0 and not self.summary.get("skipped") else 1

    def interrupted(self, signal_name: str, code: int) -> int:
        """Roll back the file in progress, list what exists and what was not done; the exit status for the signal."""
        if self.current is not None:
            self.rollback.undo()
            self.summary["takes"].append({**self.current, "ok": False, "interrupted": True, "outputs": {}})
        self.summary.update(interrupted=True, signal=signal_name)
        untried = self.args.audio[len(self.summary["takes"]):] if isinstance(self.args.audio, list) else []
        self.summary["skipped"] = [str(Path(a).expanduser().resolve()) for a in untried]
        saved = self._save()
        print(f"sdt-batch: stopped by {signal_name}; {self.summary['ok']} ok; summary: "
              f"{self.summary_path if saved else 'not written'}", file=sys.stderr, flush=True)
        return code


def run(args: argparse.Namespace) -> int:
    """The batch, with SIGINT and SIGTERM stopping it at once (exit 130 / 143) wherever it is."""
    signals = _module("batch_signals")
    # disarmed until OUT is checked and locked and the summary can be written: a signal meanwhile waits for arm()
    with signals.StopOnSignal(_defer_in_blender_scripts(), armed=False) as stop:
        try:
            return _run(args, stop)
        except signals.Interrupted as sig:  # before the first file, or while cleaning up after the last
            return sig.exit_code


def _defer_in_blender_scripts() -> Callable[[FrameType | None], bool]:
    """The signal test that tells Blender's own scripts (app handlers, bundled add-ons) from the add-on and core."""
    root = Path(_module("core_link.core_path").ensure_importable()).resolve()
    ours = (Path(__file__).resolve().parent, root / "sdt_core", root / "rigs")
    foreign = tuple(Path(p).resolve() for p in bpy.utils.script_paths())
    return _module("batch_signals").in_foreign_script(ours, foreign)


def _run(args: argparse.Namespace, stop: StopOnSignal) -> int:
    outputs = _module("batch_outputs")
    try:
        out = outputs.check_out_folder(Path(args.out))  # before any work: a bad OUT fails in a second
        lock = outputs.OutLock(out)
        lock.acquire()
    except outputs.OutFolderError as exc:
        print(f"sdt-batch: {exc}", file=sys.stderr)  # no summary: OUT cannot take one, or is another batch's
        return _module("batch_signals").Interrupted(stop.requested).exit_code if stop.requested is not None else 2
    try:
        work = Path(tempfile.mkdtemp(prefix="sdt_batch_"))
        try:
            with _temporary_files_in(work):
                return _run_locked(args, out, work, stop)
        finally:
            stop.disarm()
            shutil.rmtree(work, ignore_errors=True)
    finally:
        lock.release()


def _run_locked(args: argparse.Namespace, out: Path, work: Path, stop: StopOnSignal) -> int:
    signals = _module("batch_signals")
    summary_path = _module("batch_outputs").first_free(out, "summary", ".json", overwrite=args.overwrite)
    batch = _Batch(args, out, summary_path, stop)
    try:
        stop.arm()  # a signal that came while OUT was being checked and locked stops the batch here, with a summary
        try:
            args.template = check_template(args.template)
            args.audio = expand_audio(args.audio)
            base, armature, batch.summary["rig_map"] = _prepare(args, work)
            batch.summary["warnings"] = _check_rigmap(bpy.data.objects[armature], bpy.context.scene.sdt)
        except BatchError as exc:
            stop.check()
            return batch.fail_start(exc)
        scene = bpy.context.scene
        batch.summary.update(armature=armature, fps=scene.render.fps / scene.render.fps_base)
        return batch.run(base, armature)
    except signals.Interrupted as sig:
        stop.disarm()
        return batch.interrupted(signal.Signals(sig.signum).name, sig.exit_code)


@contextlib.contextmanager
def _temporary_files_in(work: Path) -> Iterator[None]:
    """Every temporary file of the run (the add-on's, the USD writer's, the core worker's) goes under ``work``,
    which is removed at the end, interrupted or not."""
    saved = tempfile.tempdir, os.environ.get("TMPDIR")
    tempfile.tempdir, os.environ["TMPDIR"] = str(work), str(work)
    try:
        yield
    finally:
        tempfile.tempdir = saved[0]
        if saved[1] is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = saved[1]


def main(argv: list[str] | None = None) -> int:
    """``argv``: the batch's own arguments (default: taken from ``sys.argv``)."""
    return run(parse_args(script_args(sys.argv) if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
