"""The default character opened for "Generate from audio", shared by the scripts that picture or measure it.

Used inside Blender (the 3.4 binary or the bpy module) by ``tools/controls_sheet.py``,
``tools/controls_screenshot.py``, ``tools/panel_screenshot.py`` and ``experiments/key_reduction.py``; each puts
the repository and ``tools/`` on ``sys.path`` first.
"""

from __future__ import annotations

from pathlib import Path

import bpy  # noqa: TID251 (runs inside Blender)

from rigs import default_character


def open_default_scene(speech: str | Path, *, fps: int = 24, template_row: int = 0) -> bpy.types.Object:
    """Open ``rigs/default_character/character.blend``, register the add-on (once), set the scene to ``fps`` and
    the panel to ``speech`` from frame 1 with template row ``template_row``; the armature is the only selected,
    active object and the panel's armature. Returns the armature."""
    import addon

    bpy.ops.wm.open_mainfile(filepath=str(default_character.BLEND))
    if not hasattr(bpy.types.Scene, "sdt"):
        addon.register()
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = fps, 1.0
    settings = scene.sdt
    armature = bpy.data.objects[default_character.NAME]
    settings.audio_path, settings.start_frame, settings.armature = str(speech), 1, armature
    settings.take_mode, settings.template_index = "TEMPLATE", template_row
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj is armature)
    bpy.context.view_layer.objects.active = armature
    return armature
