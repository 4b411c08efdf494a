"""What the preferences' "Check setup" button reports: which path a generation will take and why; bpy-free.

One finding per line: Blender's Python, its numpy (version, where from, how fast its matrix products run), torch,
the core Python (set, found, or not), the model file, the audio reader, and the path :func:`launch.choose_path`
picks. Nothing is started or changed; the check takes about as long as finding the core Python (up to 2 s).
"""

from __future__ import annotations

import importlib
import os
import sys
from dataclasses import dataclass
from pathlib import Path

from . import launch
from .discovery import ENV_PYTHON, find_core_python, python_candidates
from .errors import RunnerError

PATH_NAMES = {launch.IN_PROCESS: "torch in Blender's Python", launch.WORKER: "the core Python (warm worker)",
              launch.NUMPY: "the numpy engine in Blender's Python"}


@dataclass(frozen=True)
class SetupReport:
    """The path a generation will take (None: none can, ``problem`` says why) and the findings behind it."""

    path: str | None
    findings: tuple[str, ...]
    problem: str = ""

    @property
    def summary(self) -> str:
        if self.path is None:
            return f"generation cannot run: {self.problem}"
        return f"generation runs with {PATH_NAMES[self.path]}"


def _numpy() -> tuple[str, bool]:
    try:
        import numpy
    except ImportError:
        from .numpy_provider import install_advice

        return f"numpy: missing; {install_advice()}", False
    where = "Blender's own" if not any("sdt_gestures" in p for p in numpy.__path__) else "borrowed from the core"
    line = f"numpy {numpy.__version__} ({where}, {Path(numpy.__file__).parent})"
    from sdt_core.numpy_engine.products import default_products

    if default_products().kind == "einsum":
        line += ("; its BLAS is the slow reference one: the numpy engine uses its own products (on Debian, "
                 "`sudo apt-get install libopenblas0` makes it faster)")
    return line, True


def _torch() -> str:
    try:
        torch = importlib.import_module("torch")
    except ImportError:
        return "torch: not in Blender's Python"
    return f"torch {torch.__version__} in Blender's Python"


def _core_python(preference: str) -> tuple[str, str | None]:
    """The finding, and the problem when a core Python was set (preference or $SDT_PYTHON) but cannot run."""
    try:
        python = find_core_python(preference)
    except RunnerError as exc:
        explicit = bool(preference or os.environ.get(ENV_PYTHON))
        return f"core Python: {'unusable' if explicit else 'none'}: {exc}", str(exc) if explicit else None
    origin = next((o for o, p in python_candidates(preference) if p == python), "found")
    return f"core Python: {python} (from {origin})", None


def _model(model_preference: str) -> tuple[str, str | None]:
    from sdt_core.errors import SdtError

    try:
        from sdt_core.data import resolve_model_path
        from sdt_core.numpy_engine.model_file import open_model_file

        header = open_model_file(resolve_model_path(model_preference or None))
    except SdtError as exc:
        return f"model: {exc}", str(exc)
    cfg = header.config
    return (f"model: {header.path} ({cfg.name}, {cfg.num_templates} templates, "
            f"{header.size_bytes / 2**20:.1f} MB)"), None


def check_setup(python_preference: str = "", model_preference: str = "") -> SetupReport:
    """Every finding, and the path a generation would take with these preferences."""
    v = sys.version_info
    findings = [f"Blender's Python {v.major}.{v.minor}.{v.micro} ({sys.prefix})"]
    numpy_line, has_numpy = _numpy()
    findings.append(numpy_line)
    if not has_numpy:
        return SetupReport(None, tuple(findings), "Blender's Python has no numpy")
    findings.append(_torch())
    core_line, core_problem = _core_python(python_preference)
    findings.append(core_line)
    model_line, model_problem = _model(model_preference)
    findings.append(model_line)
    from sdt_core.numpy_engine.speech import available_backends

    findings.append(f"audio: read with {available_backends()[0]}")
    if core_problem:
        return SetupReport(None, tuple(findings), core_problem)
    choice = launch.choose_path(python_preference)
    findings.append(f"path: {PATH_NAMES[choice.kind]}, because {choice.reason}")
    if model_problem and (model_preference or choice.kind == launch.NUMPY):  # the worker has its own default
        return SetupReport(None, tuple(findings), model_problem)
    return SetupReport(choice.kind, tuple(findings))
