"""The layers (docs/architecture.md): sdt_core never imports bpy or mathutils, every import between two folders of
sdt_core, rigs and addon points down the layers or is one of the few sideways arrows listed here, and the product
never looks for files in ../shared (which users do not have)."""

from __future__ import annotations

import ast
import subprocess
import sys

from tests.conftest import REPO
from tests.test_import_graph import _imports, _module_name

# Bottom first; a folder may import the folders of the tiers below its own. "" is the package's own __init__.
CORE_TIERS = (
    {"errors"},  # the error family
    {"", "keypoints", "data", "file_hash"},  # base: the version, the keypoint schema, the shipped files, hashing
    {"audio", "models"},  # the model and its front-end
    {"formats"},  # files
    {"inference", "lifting", "usdskel", "dataset", "video", "synthetic", "render", "evaluation", "training"},  # tasks
    {"worker", "numpy_engine", "cli"},  # entry points
    {"__main__"},  # python -m sdt_core
)
CORE_SIDEWAYS = {
    ("audio", "models"), ("models", "audio"),  # the mel front-end reads AudioConfig; the config reads SAMPLE_RATE
    ("evaluation", "dataset"), ("training", "dataset"), ("training", "evaluation"),
    ("render", "video"),  # the warp renderer reads a photo's keypoints with the video extractor (MediaPipe)
    ("evaluation", "inference"),  # the unseen-speech figures measure takes made by generate_file (issue 12)
    ("synthetic", "evaluation"),  # the speaker's calibration uses the motion measures of sdt evaluate
    ("synthetic", "lifting"),  # the speaker's hands are the lifting's 3-D hand model, projected
    ("numpy_engine", "worker"),  # the numpy engine answers the worker's protocol
    ("cli", "worker"),  # `sdt worker` starts the worker
}
ADDON_TIERS = (
    {"core_link", "errors", "blender_compat",  # core_link is bpy-free; errors needs core_link's core_path
     "batch_inputs", "batch_outputs", "batch_signals"},  # the batch's bpy-free helpers (tested with pytest)
    {"bake", "usd"},
    {"ui", "batch"},
    {"registration"},
    {""},  # addon/__init__.py: register() and bl_info
)
ADDON_SIDEWAYS = {("errors", "core_link")}


def _folder(module: str) -> str:
    """The folder (sub-package or top module) of a module under its package: sdt_core.formats.atomic -> formats."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _arrows() -> dict[tuple[str, str], str]:
    """Every import between two folders of our packages: (from, to) as 'package.folder' -> one module that does it."""
    files = {_module_name(p): p for package in ("sdt_core", "rigs", "addon") for p in (REPO / package).rglob("*.py")}
    arrows: dict[tuple[str, str], str] = {}
    for name, path in files.items():
        for target in _imports(path, name):
            if target not in files:
                continue
            source = f"{name.split('.')[0]}.{_folder(name)}"
            dest = f"{target.split('.')[0]}.{_folder(target)}"
            if dest == "addon." and target != name:  # `from .. import blender_compat` names the package too
                continue
            if source != dest and not (name.startswith("rigs") and target.startswith("rigs")):
                arrows.setdefault((source, dest), f"{name} imports {target}")
    return arrows


def _allowed(source: str, dest: str) -> bool:
    (spkg, sfolder), (dpkg, dfolder) = source.split("."), dest.split(".")
    if spkg == "rigs":
        return dest == "sdt_core.errors"  # rigs raises the core's errors (the add-on ships sdt_core beside rigs)
    if spkg == "sdt_core":
        return dpkg == "sdt_core" and _downward(CORE_TIERS, CORE_SIDEWAYS, sfolder, dfolder)
    if dpkg == "addon":
        return _downward(ADDON_TIERS, ADDON_SIDEWAYS, sfolder, dfolder)
    return True  # addon -> sdt_core, rigs: what Blender's Python can import is test_import_graph's to check


def _downward(tiers: tuple[set[str], ...], sideways: set[tuple[str, str]], source: str, dest: str) -> bool:
    rank = {folder: i for i, tier in enumerate(tiers) for folder in tier}
    assert source in rank and dest in rank, f"{source} or {dest} is in no tier of tests/test_layering.py"
    return rank[dest] < rank[source] or (source, dest) in sideways


def test_every_import_between_folders_points_down_the_layers():
    arrows = _arrows()
    assert ("sdt_core.cli", "sdt_core.inference") in arrows and ("addon.ui", "addon.core_link") in arrows
    wrong = sorted(why for (source, dest), why in arrows.items() if not _allowed(source, dest))
    assert not wrong, "imports against the layers of docs/architecture.md:\n" + "\n".join(wrong)


def test_the_layer_rule_refuses_an_upward_arrow():
    assert not _allowed("sdt_core.formats", "sdt_core.inference")
    assert not _allowed("sdt_core.worker", "sdt_core.cli")
    assert not _allowed("rigs.rigmap", "sdt_core.formats")
    assert not _allowed("addon.bake", "addon.ui")
    assert _allowed("sdt_core.training", "sdt_core.evaluation") and _allowed("addon.ui", "addon.bake")


def test_sdt_core_imports_without_bpy():
    """Importing every sdt_core module in a fresh interpreter loads neither bpy nor mathutils."""
    modules = sorted(
        ".".join(p.relative_to(REPO).with_suffix("").parts)
        for p in (REPO / "sdt_core").rglob("*.py") if p.name != "__main__.py"
    )
    code = ("import importlib, sys\n"
            f"for name in {modules!r}:\n    importlib.import_module(name)\n"
            "bad = [m for m in ('bpy', 'mathutils') if m in sys.modules]\n"
            "print('LOADED', len(sys.modules)); sys.exit(1 if bad else 0)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr + result.stdout
    assert len(modules) > 10


def test_the_product_never_looks_in_shared():
    """No module of sdt_core, rigs or addon builds a path into the project's ``../shared`` folder: data it needs is
    shipped (sdt_core/data, rigs) or named by the caller (the benchmark build's ``--fixtures``)."""
    found = []
    for package in ("sdt_core", "rigs", "addon"):
        for path in (REPO / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Constant) and isinstance(node.value, str) and (
                        node.value == "shared" or node.value.startswith(("../shared", "..\\shared"))):
                    found.append(f"{path.relative_to(REPO)}:{node.lineno}: {node.value!r}")
    assert not found, "\n".join(found)
