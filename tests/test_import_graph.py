"""The import graph: no cycles in sdt_core and addon/core_link, and what the add-on imports in Blender's own
Python needs nothing beyond the standard library and numpy (Blender 3.4's system Python has no more)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from tests.conftest import REPO

PACKAGES = ("sdt_core", "addon/core_link")
# Imported by the add-on only where Blender's Python has torch (in-process generation) or pxr (in-process USD).
IN_PROCESS_ONLY = {"sdt_core.worker.handlers", "sdt_core.usdskel.writer"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, module: str) -> set[str]:
    """Every module ``path`` imports, at its top or inside a function, as dotted names (``from a import b`` gives
    both ``a`` and ``a.b``)."""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: level 1 is the module's own package, 2 its parent, ...
                base = ".".join([*package[: len(package) - node.level + 1], base]).strip(".")
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
    return found


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for package in PACKAGES for p in (REPO / package).rglob("*.py")}
    return {name: {m for m in _imports(path, name) if m in files and m != name} for name, path in files.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (the modules in order), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                return [*path[path.index(dep):], dep]
            if dep not in state and (found := visit(dep)):
                return found
        state[node] = 2
        path.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_core_and_the_core_link_have_no_import_cycle():
    """Counting imports inside functions too: a lazy import that closes a loop is still a loop."""
    graph = _graph()
    assert {"sdt_core.worker.protocol", "addon.core_link.launch"} <= set(graph)
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_the_cycle_finder_finds_one():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]


_ONLY = """
import importlib, importlib.abc, sys
allowed = set(sys.stdlib_module_names) | {{"sdt_core", "rigs", "addon", *{extra!r}}}
class Refuse(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] not in allowed:
            raise ModuleNotFoundError(f"{{name}} is not in Blender's own Python", name=name)
sys.meta_path.insert(0, Refuse())
for name in {modules!r}:
    importlib.import_module(name)
print(sorted(m for m in sys.modules if m.partition(".")[0] not in sys.stdlib_module_names))
"""


def _import_with_only(modules: list[str], extra: tuple[str, ...]) -> subprocess.CompletedProcess:
    code = _ONLY.format(modules=modules, extra=extra)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)


def test_what_the_add_on_imports_in_blender_needs_only_numpy():
    """Every module of core_link and every core module the add-on imports (but the in-process-only ones) imports
    with the standard library and numpy alone: no torch, scipy, soundfile or pxr."""
    core_link = sorted(_module_name(p) for p in (REPO / "addon" / "core_link").rglob("*.py"))
    used = set()
    for path in (REPO / "addon").rglob("*.py"):
        used |= {m for m in _imports(path, _module_name(path)) if m.partition(".")[0] in ("sdt_core", "rigs")}
    core = sorted(m for m in used - IN_PROCESS_ONLY if (REPO / m.replace(".", "/")).with_suffix(".py").is_file()
                  or (REPO / m.replace(".", "/") / "__init__.py").is_file())
    assert "sdt_core.worker.protocol" in core and "sdt_core.inference.template_choice" in core
    result = _import_with_only(core_link + core, ("numpy",))
    assert result.returncode == 0, result.stderr[-2000:]
    assert "torch" not in result.stdout


def test_numpy_provider_imports_before_numpy_exists():
    """register() borrows numpy through numpy_provider and discovery, so they need no numpy themselves."""
    result = _import_with_only(["addon.core_link.numpy_provider", "addon.core_link.discovery"], ())
    assert result.returncode == 0, result.stderr[-2000:]
