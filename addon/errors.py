"""The add-on's error base, in the core's one error family: every error meant for the user is an ``SdtError``.

The operators catch ``SdtError`` and report its message; anything else is a bug, logged and re-raised. bpy-free.
"""

from __future__ import annotations

from .core_link.core_path import ensure_importable

ensure_importable()

from sdt_core.errors import SdtError  # noqa: E402 (importable once the core's folder is on sys.path)


class AddonError(SdtError):
    """A problem the user can fix (a setting, the rig, the batch's arguments, the export target); says which."""
