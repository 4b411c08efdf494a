"""numpy for a Blender whose Python has none, borrowed from the core's Python; bpy-free.

The add-on's Blender side reads the lifted tracks and writes F-curves with numpy. Official Blender builds bundle
numpy, but Debian's ``blender`` package runs the system Python and does not depend on ``python3-numpy``. When
``import numpy`` fails, ``ensure_numpy`` asks the core's Python (``discovery.find_core_python``: the project's
``.venv``) where its numpy is and, if that build fits this interpreter (same Python version and ABI tag), puts a
folder holding only that numpy (links, or a copy where links are not allowed) at the end of ``sys.path``. Nothing
else of the core's environment becomes importable, so torch stays out of Blender. Otherwise it raises ImportError
saying exactly how to install numpy for Blender's Python (:func:`install_advice`).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

_QUERY = ("import json, numpy, os, sys, sysconfig; print(json.dumps({'dir': os.path.dirname(numpy.__file__), "
          "'version': numpy.__version__, 'python': list(sys.version_info[:2]), "
          "'soabi': sysconfig.get_config_var('SOABI')}))")


def _cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "sdt_gestures"


def _link_or_copy(source: Path, target: Path) -> None:
    try:
        target.symlink_to(source, target_is_directory=True)
    except OSError:  # no symlinks (Windows without the privilege): a copy
        shutil.copytree(source, target)


def numpy_folder(info: dict, root: Path | None = None) -> Path:
    """A folder holding only the core's numpy (and its bundled libraries), made once per numpy build."""
    package = Path(info["dir"])
    folder = (root or _cache_root()) / f"numpy-{info['version']}-{info['soabi']}"
    if (folder / "numpy").exists():
        return folder
    staging = folder.with_name(folder.name + f".{os.getpid()}.tmp")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    _link_or_copy(package, staging / "numpy")
    libs = package.parent / "numpy.libs"  # manylinux wheels keep OpenBLAS beside the package
    if libs.is_dir():
        _link_or_copy(libs, staging / "numpy.libs")
    try:
        staging.replace(folder)
    except OSError:  # another Blender made it meanwhile
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def _compatible(info: dict) -> str | None:
    """Why the core's numpy cannot load here, or None when it can."""
    here = list(sys.version_info[:2])
    if info.get("python") != here:
        return f"the core's Python is {'.'.join(map(str, info.get('python', [])))}, Blender's is " \
               f"{'.'.join(map(str, here))}"
    if info.get("soabi") != sysconfig.get_config_var("SOABI"):
        return f"its ABI is {info.get('soabi')}, Blender's Python needs {sysconfig.get_config_var('SOABI')}"
    return None


def install_advice() -> str:
    """What to install, for this Python: Debian's package for the system Python, else pip for Blender's own."""
    version = ".".join(map(str, sys.version_info[:3]))
    if sys.prefix == "/usr" and Path("/etc/debian_version").is_file():
        return (f"install it with `sudo apt-get install python3-numpy` (Blender runs the system Python {version}), "
                "or use a Blender from blender.org, which bundles numpy")
    name = "python.exe" if os.name == "nt" else f"bin/python{sys.version_info[0]}.{sys.version_info[1]}"
    return (f"install it with `\"{Path(sys.prefix) / name}\" -m pip install numpy` (Blender's own Python {version}), "
            "or use a Blender from blender.org, which bundles numpy")


def ensure_numpy(python_preference: str = "") -> str:
    """Make ``import numpy`` work here; returns where numpy came from ("own" or the folder borrowed)."""
    try:
        import numpy
    except ImportError:
        pass
    else:
        return "own"
    from .discovery import find_core_python
    from .errors import RunnerError

    advice = install_advice()
    try:
        python = find_core_python(python_preference)
        out = subprocess.run([python, "-c", _QUERY], capture_output=True, text=True, timeout=120, check=True)
        info = json.loads(out.stdout.strip().splitlines()[-1])
    except (RunnerError, OSError, subprocess.SubprocessError, ValueError, IndexError) as exc:
        raise ImportError(f"Blender's Python has no numpy and the core's Python could not lend one ({exc}); "
                          f"{advice}") from exc
    problem = _compatible(info)
    if problem:
        raise ImportError(f"Blender's Python has no numpy and the core's numpy does not fit it ({problem}); {advice}")
    folder = numpy_folder(info)
    if str(folder) not in sys.path:
        sys.path.append(str(folder))
    try:
        import numpy  # noqa: F401
    except ImportError as exc:
        sys.path.remove(str(folder))
        raise ImportError(f"the core's numpy ({info['dir']}) does not load in Blender's Python ({exc}); "
                          f"{advice}") from exc
    return str(folder)
