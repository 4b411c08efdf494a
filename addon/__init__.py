"""SDT gestures: speech -> 2-D gesture keypoints -> a baked action on a character (docs/addon.md).

This file stays tiny: ``register``/``unregister`` delegate to ``registration.py``. ``blender_compat.py`` holds every
Blender-version branch; ``bake/`` is where numpy arrays meet bpy; ``core_link/`` runs the core (docs/architecture.md).
"""

bl_info = {
    "name": "SDT Gestures",
    "author": "SDT project",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > SDT",
    "description": "Generate co-speech gestures from an audio file and bake them onto an armature",
    "doc_url": "",
    "category": "Animation",
}


def register() -> None:
    from .core_link.numpy_provider import ensure_numpy

    ensure_numpy()  # Debian's Blender runs a system Python that may lack numpy: borrow the core's (instant if not)
    from . import registration

    registration.register()


def unregister() -> None:
    from . import registration

    registration.unregister()
