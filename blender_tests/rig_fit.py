"""Shared by the rig-fit test and the contact-sheet tool: every shipped, fixture and generated rig, generated onto
through the add-on's own operator, and the figures of the baked take (motion, reach, lengths, natural pose).

``RIGS`` names each rig and how to bring it into an empty scene; ``fit(name)`` runs "Generate from audio" (the
shipped default model, a fixture speech, template row 0) and measures the evaluated rig frame by frame with the
meshes switched off.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np
from helpers import FIXTURES, RIGS, enable_rigify, import_rig, reset
from mathutils import Matrix
from procedural_rigs import build_biped, build_rigify

import addon
from addon import blender_compat
from addon.bake import bake_job, bridge, rig_geometry, takes
from addon.bake.evaluation import armature_only
from rigs import default_character
from sdt_core.lifting.pose_figures import human_scale

AUDIO = FIXTURES / "speech" / "arctic" / "arctic_a0007.wav"
FPS = 24


def _default() -> bpy.types.Object:
    bpy.ops.wm.open_mainfile(filepath=str(default_character.BLEND))
    return bpy.data.objects[default_character.NAME]


def _rigify() -> bpy.types.Object:
    enable_rigify()
    return build_rigify()


RIGS_UNDER_TEST = {
    "default character": _default,
    "GENEA Geneva": lambda: import_rig(RIGS / "genea_geneva" / "GenevaModel_v2_Tpose_Final.fbx")[0],
    "GENEA Geneva (BVH: names)": lambda: import_rig(RIGS / "genea_geneva" / "GenevaModel_v2_Tpose_texture-fix.fbx")[0],
    "CesiumMan": lambda: import_rig(RIGS / "cesium_man" / "CesiumMan.glb")[0],
    "RiggedFigure": lambda: import_rig(RIGS / "rigged_figure" / "RiggedFigure.glb")[0],
    "RobotExpressive": lambda: import_rig(RIGS / "robot_expressive" / "RobotExpressive.glb")[0],
    "Rigify (generated)": _rigify,
    "3ds Max Biped style": build_biped,
}


@dataclass
class Fit:
    """One rig's generated take and what the evaluated rig did with it (positions in armature space)."""

    name: str
    obj: bpy.types.Object
    detection: object
    lifted: object  # the take in armature space
    report: bridge.BakeReport
    keypoints: np.ndarray  # the 2-D take, 15 fps
    frames: np.ndarray
    joints: dict[str, np.ndarray] = field(default_factory=dict)  # "shoulder"/"elbow"/"wrist" -> (F, 2, 3)
    rest: dict[str, np.ndarray] = field(default_factory=dict)  # the same at rest, (2, 3)
    length_error: float = 0.0  # worst change of a driven bone's length over sampled frames, in arm lengths
    frame: np.ndarray = field(default_factory=lambda: np.eye(3))  # C: armature -> rig space
    world_scale: float = 1.0
    clip: str = ""  # the rig's own active action before Generate ("" when none)
    body_travel: float = 0.0  # the largest entry of (the body's pose - its rest) over the frames: a clip under it

    @property
    def arm_length(self) -> np.ndarray:
        return self.lifted.rig.upper_arms + self.lifted.rig.forearms

    def human_scale(self) -> float:
        """Rig units -> metres of a person-sized character (its arms an adult's 56 cm, ``pose_figures``)."""
        return human_scale(self.lifted.rig.upper_arms, self.lifted.rig.forearms)

    def in_rig_space(self, name: str) -> np.ndarray:
        return self.joints[name] @ self.frame.T


class _Capture:
    """Keeps the lifted take and the bake's report of the operator's run (the operator deletes its files)."""

    def __enter__(self):
        self.calls = []
        self._orig = bake_job.BakeJob.run
        capture = self

        def wrapped(job):
            out = capture._orig(job)
            capture.calls.append((job.lifted, job.report))
            return out

        bake_job.BakeJob.run = wrapped
        return self

    def __exit__(self, *exc) -> None:
        bake_job.BakeJob.run = self._orig


def bring_in(name: str) -> bpy.types.Object:
    """An empty scene with the rig (and the add-on registered)."""
    reset()
    obj = RIGS_UNDER_TEST[name]()  # a glTF rig keeps its own clip as the active action: Generate pushes it down
    if not hasattr(bpy.types.Scene, "sdt"):
        addon.register()
    return obj


def generate(obj: bpy.types.Object, audio: Path = AUDIO, template: str = "row:0", arm_mode: str = "AUTO") -> tuple:
    """Run the operator on ``obj`` (``arm_mode``: the panel's Arms): ``(lifted take, bake report, 2-D keypoints)``."""
    from sdt_core.formats.take_file import load_take

    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    settings = scene.sdt
    settings.audio_path, settings.model_path, settings.start_frame = str(audio), "", 1
    settings.arm_mode = arm_mode
    work = Path(tempfile.mkdtemp(prefix="sdt_rig_fit_"))
    try:
        with _Capture() as capture:
            result = bpy.ops.sdt.generate_gestures(armature=obj.name, template=template,
                                                   save_take=str(work / "take.npz"))
        if result != {"FINISHED"}:
            raise RuntimeError(f"generating onto {obj.name} returned {result}")
        keypoints = load_take(work / "take.npz").keypoints.astype(np.float64)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    lifted, report = capture.calls[-1]
    return lifted, report, keypoints


def body_base(obj: bpy.types.Object, upper: str, take: bpy.types.Action) -> str | None:
    """The bone the take's upper body hangs from: the parent of the topmost bone above ``upper`` (an upper arm)
    that the take keys, or None (the take keys the chain up to the root)."""
    keyed = {c.data_path.split('"')[1] for c in blender_compat.fcurves(take) if c.data_path.startswith("pose.")}
    bone, top = obj.data.bones[upper], None
    while bone is not None:
        top = bone if bone.name in keyed else top
        bone = bone.parent
    return top.parent.name if top is not None and top.parent is not None else None


def fit(name: str, audio: Path = AUDIO, arm_mode: str = "AUTO", template: str = "row:0") -> Fit:
    """Bring the rig in, generate onto it (``template``: a template spec, row 0 by default), and measure the
    evaluated joints on every frame."""
    obj = bring_in(name)
    detection = bridge.resolve_rigmap(obj)
    clip = obj.animation_data.action if obj.animation_data is not None else None
    bpy.context.view_layer.update()
    before = {pb.name: pb.matrix.copy() for pb in obj.pose.bones}  # the pose the bake starts from
    lifted, report, keypoints = generate(obj, audio, template=template, arm_mode=arm_mode)
    chains = {side: rig_geometry.arm_chain(obj, detection, side) for side in "RL"}
    c = rig_geometry.frame_rotation(obj, detection, chains)
    result = Fit(name, obj, detection, report.targets, report, keypoints,
                 np.arange(1, 1 + lifted.num_frames), frame=c, world_scale=rig_geometry.metres_per_unit(obj),
                 clip=clip.name if clip is not None else "")
    bones = {"shoulder": "upper", "elbow": "elbow", "wrist": "hand"}
    for joint, attr in bones.items():
        result.rest[joint] = np.array([obj.data.bones[getattr(chains[s], attr)].head_local for s in "RL"])
        result.joints[joint] = np.zeros((lifted.num_frames, 2, 3))
    # the skeleton the take drives: every mapped bone and the arms' riders (a face rig's lips may stretch)
    names = sorted({*detection.mapped.values(), *(r for chain in chains.values() for r in chain.riders)})
    rest_lengths = np.array([obj.data.bones[n].length for n in names])
    unit = float(result.arm_length.mean())
    scene = bpy.context.scene
    # A rig's own clip, pushed down under the take, still moves what the take does not key (a walk's hips): the
    # joints are measured in the frame of that bone as the bake found it, which is where the take's targets are.
    base = body_base(obj, chains["R"].upper, takes.newest_take(obj).action)
    with armature_only(obj):
        for i, frame in enumerate(result.frames):
            scene.frame_set(int(frame))
            carry = before[base] @ obj.pose.bones[base].matrix.inverted() if base else Matrix.Identity(4)
            result.body_travel = max(result.body_travel, float(np.abs(np.array(carry) - np.eye(4)).max()))
            for joint, attr in bones.items():
                for s, side in enumerate("RL"):
                    result.joints[joint][i, s] = carry @ obj.pose.bones[getattr(chains[side], attr)].head
            if i % 8 == 0:
                posed = np.array([(obj.pose.bones[n].tail - obj.pose.bones[n].head).length for n in names])
                change = np.abs(posed - rest_lengths) / unit
                result.length_error = max(result.length_error, float(change.max()))
    return result


__all__ = ["AUDIO", "RIGS_UNDER_TEST", "Fit", "body_base", "bring_in", "fit", "generate"]
