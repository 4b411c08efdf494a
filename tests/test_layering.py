"""sdt_core never imports bpy or mathutils (the add-on's side of the boundary)."""

import subprocess
import sys

from tests.conftest import REPO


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
