"""The SHA-256 of a file's bytes: a take's record of its speech file and the model id (``<name>-<12 hex>``) both
come from it, on the torch path and in the numpy engine alike. Standard library only (Blender's own Python runs it).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

CHUNK = 1 << 20  # bytes read at a time: an hour of speech or a model file never sits in memory whole


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of the bytes of ``path``."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(CHUNK):
            digest.update(chunk)
    return digest.hexdigest()
