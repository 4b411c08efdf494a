"""Shared helpers of the Blender tests: an empty scene per test, fixture paths, importing the fixture rigs."""

from __future__ import annotations

import contextlib
import os
import subprocess
import unittest
from collections.abc import Iterator
from pathlib import Path

import bpy

REPO = Path(__file__).resolve().parents[1]
# The fixtures live beside the repository (../shared/fixtures), as for the pytest suite; SDT_FIXTURES overrides.
FIXTURES = Path(os.environ.get("SDT_FIXTURES", REPO.parent / "shared" / "fixtures"))
RIGS = FIXTURES / "rigs"


def reset() -> None:
    """Start from an empty factory-settings file (no cube, camera or light; add-ons back to defaults).

    In the bpy 5.0 module, factory settings turn Rigify off without unregistering it and leave its load_post
    handler behind, which then fails on every later file load; such leftover handlers are removed.
    """
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if "rigify" not in bpy.context.preferences.addons:
        for handler in list(bpy.app.handlers.load_post):
            if getattr(handler, "__module__", "").startswith("rigify."):
                bpy.app.handlers.load_post.remove(handler)


class BlenderTestCase(unittest.TestCase):
    """Each test starts from an empty scene."""

    def setUp(self) -> None:
        reset()


def _allow_numpy_bool() -> None:
    """Blender 3.x's bundled glTF importer still uses ``np.bool``, which numpy 1.24 removed (machine_facts.md)."""
    if bpy.app.version >= (4, 0, 0):
        return
    import numpy

    if "bool" not in vars(numpy):  # vars(): hasattr would trip numpy's FutureWarning about the removed alias
        numpy.bool = bool


def import_rig(path: Path) -> list[bpy.types.Object]:
    """Import a .glb/.gltf/.fbx with Blender's own importer; returns the armature objects it created."""
    before = set(bpy.data.objects)
    if path.suffix.lower() == ".fbx":
        result = bpy.ops.import_scene.fbx(filepath=str(path))
    else:
        _allow_numpy_bool()
        result = bpy.ops.import_scene.gltf(filepath=str(path))
    if result != {"FINISHED"}:
        raise RuntimeError(f"importing {path} returned {result}")
    return [obj for obj in bpy.data.objects if obj not in before and obj.type == "ARMATURE"]


def enable_rigify() -> None:
    """Rigify ships with Blender but is off in factory settings and must be enabled explicitly in background mode."""
    import addon_utils

    addon_utils.enable("rigify", default_set=True)


@contextlib.contextmanager
def tmpfs(folder: Path, options: str) -> Iterator[Path]:
    """``folder`` (created empty) as a tmpfs mounted with ``options`` ("ro,size=64k": read-only; "size=600k": a
    small disk) for the block. Root ignores permission bits, so this is how a test gets a read-only folder or a
    full disk; skipped where mounting is not allowed."""
    folder.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0:
        raise unittest.SkipTest("mounting a tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)], capture_output=True,
                          text=True, check=False)
    if done.returncode != 0:
        raise unittest.SkipTest(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)
