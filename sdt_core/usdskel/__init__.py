"""Blender armature animation -> UsdSkel (a SkelRoot with a Skeleton, its Animation, skinned meshes and audio).

``scene`` is numpy only (the add-on imports it inside Blender to hand its armature over); ``writer`` and
``readback`` import ``pxr`` (usd-core) when called. See docs/usd_export.md.
"""

from .scene import SCENE_FORMAT, SCENE_VERSION, SkelMesh, SkelScene, joint_paths, usd_identifier

__all__ = ["SCENE_FORMAT", "SCENE_VERSION", "SkelMesh", "SkelScene", "joint_paths", "usd_identifier"]
