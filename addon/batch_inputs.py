"""The batch's inputs before Blender reads them: is a rig or scene file what its name says, and one line for any
failure (no bpy here).

Blender's importers answer a file that is not what its suffix says with a Python traceback inside a RuntimeError,
and a truncated or foreign ``.blend`` with a message several lines long; the batch gives the user one line instead,
naming the file. See docs/batch.md, "Exit status".
"""

from __future__ import annotations

from pathlib import Path

# The first bytes of each kind of file Blender reads here (a .gltf is JSON text, checked by its importer).
_MAGIC = {
    ".blend": (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd"),  # plain, gzip- or zstd-compressed
    ".fbx": (b"Kaydara FBX Binary",),  # Blender imports binary FBX only
    ".glb": (b"glTF",),
}
_KIND = {".blend": "a .blend file", ".fbx": "a binary FBX file", ".glb": "a binary glTF (.glb) file"}


class InputError(Exception):
    """A rig or scene file that is not what it claims to be; the message names it."""


def check_file_kind(path: Path, what: str) -> None:
    """Raise :class:`InputError` when ``path`` does not start like the kind of file its suffix names.

    ``what`` names the option in the message (``--rig``, ``--scene``).
    """
    magic = _MAGIC.get(path.suffix.lower())
    if magic is None:
        return
    try:
        with path.open("rb") as f:
            head = f.read(32)
    except OSError as exc:
        raise InputError(f"{what} {path} cannot be read: {exc.strerror or exc}") from exc
    if not head.startswith(magic):
        empty = " (the file is empty)" if not head else ""
        raise InputError(f"{what} {path} is not {_KIND[path.suffix.lower()]}{empty}")


def one_line(exc: BaseException) -> str:
    """The last meaningful line of an error: Blender's reports and importers' tracebacks become one line.

    ``RuntimeError("Error: Python: Traceback ...\\nValueError: bad\\n\\nlocation: <unknown location>:-1\\n")``
    gives ``"ValueError: bad"``; a plain message is kept (without Blender's ``Error:`` prefix).
    """
    lines = [line.strip() for line in str(exc).splitlines()]
    lines = [line for line in lines if line and not line.startswith("location:")]
    if not lines:
        return type(exc).__name__
    return lines[-1].removeprefix("Error: ").strip() or type(exc).__name__


def newer_than(file_version: tuple[int, ...], app_version: tuple[int, ...]) -> bool:
    """Whether a .blend saved by Blender ``file_version`` comes from a newer release than ``app_version``."""
    return tuple(file_version[:2]) > tuple(app_version[:2])
