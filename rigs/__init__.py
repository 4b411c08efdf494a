"""Character rigs: the bone roles the lifting drives, rig maps (role -> bone name) and their auto-detection.

Everything importable from here is pure Python (no bpy, numpy or torch), so Blender 3.4's bundled Python, the add-on
and plain pytest can all use it. The bpy script that builds the default character (``default_character/build.py``)
runs inside Blender. See docs/rigs.md.
"""
