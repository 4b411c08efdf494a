"""Evaluating only the armature: skinned meshes are switched off while the bake steps through frames.

A frame of the GENEA character costs 69 ms in Blender 3.4 with its 18,000-vertex mesh skinned, 1 ms without it
(docs/addon.md §7). The bake never needs the mesh: it reads bone matrices. ``armature_only`` hides, for the
duration, the objects that follow the armature (children and meshes with an Armature modifier on it) from the
viewport's evaluation, and puts every flag back, whatever happens.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import bpy


def followers(obj: bpy.types.Object) -> list[bpy.types.Object]:
    """Objects the armature moves: its descendants and anything whose Armature modifier points at it."""
    out = list(obj.children_recursive) if hasattr(obj, "children_recursive") else []
    for other in bpy.data.objects:
        if other is obj or other in out:
            continue
        if any(m.type == "ARMATURE" and m.object is obj for m in getattr(other, "modifiers", ())):
            out.append(other)
    return out


@contextmanager
def armature_only(obj: bpy.types.Object) -> Iterator[None]:
    """Within the block, frame changes evaluate the armature but not the meshes that follow it."""
    hidden = [o for o in followers(obj) if not o.hide_viewport]
    try:
        for other in hidden:
            other.hide_viewport = True
        yield
    finally:
        for other in hidden:
            if other.name in bpy.data.objects:
                other.hide_viewport = False


__all__ = ["armature_only", "followers"]
