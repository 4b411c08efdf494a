"""Lifting: a 2-D take (121 keypoints, pixels) -> per-frame 3-D targets for an armature (pure numpy).

Rig space is Blender's armature space: Z up, the character faces −Y, its left is +X; the root is the neck. Side
index 0 is the right side, 1 the left. The Blender add-on consumes :class:`LiftedTake` (``to_npz``/``to_dict``);
nothing here imports bpy or mathutils, and cv2 / scipy are optional (see ``docs/lifting.md``).
"""

from .arms import ArmLift, lift_arms
from .head import HeadPose, estimate_head_pose, project_face
from .resample import resample
from .rig import RigMeasurements
from .rotations import euler_to_matrix, euler_to_quaternion, matrix_to_euler, quaternion_to_matrix
from .scale import PlaneMap, fit_plane_map
from .smoothing import smooth_angles, smooth_tracks
from .take import CONVENTION, LiftedTake, lift_take
from .take_files import lift_take_file, load_lifted

__all__ = ["CONVENTION", "ArmLift", "HeadPose", "LiftedTake", "PlaneMap", "RigMeasurements", "estimate_head_pose",
           "euler_to_matrix", "euler_to_quaternion", "fit_plane_map", "lift_arms", "lift_take", "lift_take_file",
           "load_lifted", "matrix_to_euler", "project_face", "quaternion_to_matrix", "resample", "smooth_angles",
           "smooth_tracks"]
