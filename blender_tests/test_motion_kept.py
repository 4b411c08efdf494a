"""The 3-D take keeps the motion: after lifting and baking on the default character, the world-space wrist paths move
at least 0.9x as much as the 2-D take they came from (issue 12).

The default model generates from the bundled 12 s demo speech with the panel's default smoothing (0.5) onto the
default character, as ``scripts/demo.sh`` does; the operator saves the 2-D take it baked (``save_take``). Both are
measured in shoulder widths: the 2-D wrists at 15 fps in the image plane, the baked hand bones' heads in world
space at the scene's 24 fps, projected on the character's frontal plane (its shoulder line and the world's up
axis). The measures are those of ``sdt_core.evaluation.motion`` (written out here with numpy: Blender 3.4's Python
has no scipy): the within-window wrist std (windows of 64 frames at 15 fps, the same 4.27 s at 24 fps) and the mean
wrist speed, per second so that the two frame rates compare.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import bpy
import numpy as np
from helpers import BlenderTestCase

import addon
from addon.bake import bridge
from addon.bake.rig_access import bone_name
from rigs import default_character

CHARACTER = default_character.BLEND
ARMATURE = default_character.NAME
WINDOW_S = 64 / 15
R_SHOULDER, L_SHOULDER, R_WRIST, L_WRIST = 1, 4, 3, 6  # 121-layout indices


def window_std(track: np.ndarray, window: int) -> float:
    """Mean over windows (half overlap), points and axes of the std over each window's frames; ``(T, P, A)``."""
    hop = max(1, window // 2)
    starts = range(0, max(1, len(track) - window + 1), hop)
    return float(np.mean([track[s : s + window].std(axis=0).mean() for s in starts]))


def speed_per_second(track: np.ndarray, fps: float) -> float:
    """Mean Euclidean frame-to-frame displacement of ``(T, P, A)`` points, times the frame rate."""
    return float(np.linalg.norm(np.diff(track, axis=0), axis=-1).mean() * fps)


def motion_2d(keypoints: np.ndarray, fps: float) -> tuple[float, float]:
    """(within-window std, speed per second) of a take's wrists, in shoulder widths."""
    sw = float(np.linalg.norm(keypoints[:, R_SHOULDER] - keypoints[:, L_SHOULDER], axis=-1).mean())
    wrists = keypoints[:, [R_WRIST, L_WRIST]] / sw
    return window_std(wrists, round(WINDOW_S * fps)), speed_per_second(wrists, fps)


def motion_3d(obj, rigmap, frames: range, fps: float) -> tuple[float, float]:
    """(within-window std, speed per second) of the baked hand bones' world positions on the frontal plane."""
    names = {role: bone_name(rigmap, role) for role in ("upper_arm.R", "upper_arm.L", "hand.R", "hand.L")}
    world = obj.matrix_world
    pos = {role: [] for role in names}
    for frame in frames:
        bpy.context.scene.frame_set(frame)
        for role, name in names.items():
            pos[role].append(np.array(world @ obj.pose.bones[name].head))
    pos = {role: np.array(v) for role, v in pos.items()}
    across = pos["upper_arm.L"] - pos["upper_arm.R"]
    sw = float(np.linalg.norm(across, axis=-1).mean())
    lateral = across.mean(axis=0)
    lateral[2] = 0.0
    lateral /= np.linalg.norm(lateral)
    up = np.array([0.0, 0.0, 1.0])
    wrists = np.stack([pos["hand.R"], pos["hand.L"]], axis=1)  # (T, 2, 3)
    plane = np.stack([wrists @ lateral, wrists @ up], axis=-1) / sw  # (T, 2, 2)
    return window_std(plane, round(WINDOW_S * fps)), speed_per_second(plane, fps)


class MotionKeptTest(BlenderTestCase):
    def setUp(self) -> None:
        super().setUp()
        self.tmp = Path(tempfile.mkdtemp(prefix="sdt_motion_kept_"))
        self.addCleanup(shutil.rmtree, self.tmp, True)

    # Met since the bake solves the arms exactly (issue 13): 1.19x the 2-D within-window std and 1.03x its wrist
    # speed (bpy 5.0 module, 2026-12-17); the IK bake kept 0.92x and 0.80x.
    def test_baked_wrists_keep_the_motion_of_the_2d_take(self):
        """Within-window wrist std and wrist speed of the baked character are at least 0.9x the 2-D take's."""
        from sdt_core.data import DEFAULT_MODEL, DEMO_SPEECH
        from sdt_core.formats.take_file import load_take

        bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
        if not hasattr(bpy.types.Scene, "sdt"):
            addon.register()
            self.addCleanup(addon.unregister)
        scene = bpy.context.scene
        scene.render.fps, scene.render.fps_base = 24, 1.0
        settings = scene.sdt
        settings.audio_path, settings.model_path = str(DEMO_SPEECH), str(DEFAULT_MODEL)
        settings.start_frame, settings.seed = 1, 0
        obj = bpy.data.objects[ARMATURE]
        bpy.context.view_layer.objects.active = obj
        self.assertAlmostEqual(settings.smoothing, 0.5)  # the panel's default
        take_path = self.tmp / "take.npz"
        self.assertEqual(bpy.ops.sdt.generate_gestures(save_take=str(take_path)), {"FINISHED"})
        take = load_take(take_path)
        std_2d, speed_2d = motion_2d(take.keypoints.astype(np.float64), take.fps)
        frames = range(1, 1 + int(take.duration * 24))
        std_3d, speed_3d = motion_3d(obj, bridge.resolve_rigmap(obj), frames, 24.0)
        print(f"[motion kept] 2-D std {std_2d:.4f} speed {speed_2d:.4f}/s; 3-D std {std_3d:.4f} "
              f"speed {speed_3d:.4f}/s; ratios {std_3d / std_2d:.3f} {speed_3d / speed_2d:.3f}")
        self.assertGreater(std_2d, 0.01)  # the take itself moves
        self.assertGreaterEqual(std_3d / std_2d, 0.9)
        self.assertGreaterEqual(speed_3d / speed_2d, 0.9)
