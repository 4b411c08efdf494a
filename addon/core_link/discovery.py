"""Finding the core's Python: the first candidate that can ``import sdt_core, torch``; bpy-free, no numpy.

Candidates, in order: the add-on preference "Core Python", ``$SDT_PYTHON``, the ``.venv`` beside the add-on's
source folder, ``python3``/``python`` on PATH. An explicit preference or ``$SDT_PYTHON`` must work (an error says
so); the others are skipped when they cannot. The check takes about 1.5 s, so the answer is remembered.
``numpy_provider`` uses this module before numpy exists in Blender's Python: it imports nothing but the standard
library and ``sdt_core.errors``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from .core_path import ADDON_DIR, worker_cwd
from .errors import RunnerError

ENV_PYTHON = "SDT_PYTHON"
CHECK = "import sdt_core, torch"

_VERIFIED: dict[tuple[tuple[str, str], ...], str] = {}  # candidate list -> the Python that passed the check


def can_import_core(python: str) -> bool:
    """Whether ``python`` runs ``import sdt_core, torch`` (in the worker's folder, as the worker will)."""
    try:
        proc = subprocess.run([python, "-c", CHECK], capture_output=True, timeout=120, cwd=worker_cwd())
    except (OSError, subprocess.SubprocessError):
        return False
    return proc.returncode == 0


def python_candidates(preference: str = "") -> list[tuple[str, str]]:
    """(where it came from, path) in the order they are tried."""
    found: list[tuple[str, str]] = []
    if preference:
        found.append(("preferences", preference))
    if os.environ.get(ENV_PYTHON):
        found.append((f"${ENV_PYTHON}", os.environ[ENV_PYTHON]))
    for base in (ADDON_DIR.parent, ADDON_DIR):
        for rel in (".venv/bin/python", ".venv/Scripts/python.exe"):
            if (base / rel).is_file():
                found.append(("the .venv beside the add-on", str(base / rel)))
    on_path = shutil.which("python3") or shutil.which("python")
    if on_path:
        found.append(("PATH", on_path))
    return found


def find_core_python(preference: str = "") -> str:
    """The first candidate that can ``import sdt_core, torch``; an explicit preference or $SDT_PYTHON must.

    The answer is remembered for the same candidate list while that Python still exists, so that pressing
    "Generate" again does not freeze Blender for the import check.
    """
    candidates = python_candidates(preference)
    key = tuple(candidates)
    known = _VERIFIED.get(key)
    if known is not None and Path(known).is_file():
        return known
    tried = []
    for origin, python in candidates:
        if can_import_core(python):
            _VERIFIED[key] = python
            return python
        tried.append(f"{python} ({origin})")
        if origin in ("preferences", f"${ENV_PYTHON}"):
            raise RunnerError(f"the core Python {python} from {origin} cannot run '{CHECK}'; fix the path or "
                              "install the project there (pip install -e .)")
    raise RunnerError("no Python with the SDT core found; tried: " + (", ".join(tried) or "nothing")
                      + f". Set the add-on preference 'Core Python' or ${ENV_PYTHON} to the project's "
                      ".venv/bin/python")


def forget() -> None:
    """Drop the remembered answers (the next call checks again)."""
    _VERIFIED.clear()
