"""Makes the core's packages importable: here (``rigs``, ``sdt_core`` on ``sys.path``) and in the core's Python
(its working folder and ``PYTHONPATH``); bpy-free, standard library only.

Two layouts are supported:

* **packaged** (``tools/build_addon.py``): the zip carries copies of ``rigs/`` and ``sdt_core/`` (Python files
  only) in ``<add-on>/_vendor/``, which goes on ``sys.path``;
* **source checkout**: the add-on is ``<repo>/addon`` and the repository root (holding ``rigs/`` and
  ``sdt_core/``) goes on ``sys.path``.

Only numpy-level code runs in Blender's own Python; generation (torch) runs in the core's Python (``launch.py``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ADDON_DIR = Path(__file__).resolve().parents[1]  # the add-on package: this module sits in its core_link/
VENDOR_DIR = ADDON_DIR / "_vendor"


def source_repo() -> Path | None:
    """The repository the add-on lives in (a source checkout), or None for an installed zip."""
    repo = ADDON_DIR.parent
    if (repo / "sdt_core" / "__init__.py").is_file() and (repo / "rigs" / "rigmap.py").is_file():
        return repo
    return None


def ensure_importable() -> Path:
    """Put the folder that holds ``rigs`` and ``sdt_core`` on ``sys.path`` (idempotent); returns it."""
    root = VENDOR_DIR if (VENDOR_DIR / "rigs").is_dir() else source_repo()
    if root is None:
        raise ImportError(f"the add-on at {ADDON_DIR} has neither a _vendor folder nor a source checkout around it")
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return root


def worker_cwd() -> str | None:
    """The working folder of the core's processes: the source checkout, when the add-on runs from one."""
    repo = source_repo()
    return str(repo) if repo is not None else None


def worker_env() -> dict[str, str]:
    """The core process's environment: this one, plus the source checkout on PYTHONPATH when the add-on runs from
    one (so that the worker imports the same sdt_core as the add-on)."""
    env = dict(os.environ)
    repo = source_repo()
    if repo is not None:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(repo), env.get("PYTHONPATH", "")) if p)
    return env
