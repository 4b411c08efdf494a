"""The default character ``SDT_Character``: its skeleton (``skeleton.py``) and skinned body (``mesh.py``) as plain
data, the bpy script that builds them into Blender objects (``build.py``, run inside Blender) and the ``.blend`` it
made (``character.blend``, shipped with the add-on). Importing this package needs no bpy; docs/rigs.md describes it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

BLEND: Final = Path(__file__).with_name("character.blend")  # the generated file: do not edit it by hand
NAME: Final = "SDT_Character"  # the armature object (bones named after the lifting roles, map rigs/maps/default.json)
BODY_NAME: Final = "SDT_Character_Body"  # the skinned mesh
