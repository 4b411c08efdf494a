"""The lock files in requirements/ agree with pyproject.toml: every dependency pinned once, inside its range."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==(\S+)")


def _pins(lock: str) -> dict[str, str]:
    """Package name -> pinned version of a lock file; each pin must carry at least one hash."""
    text = (ROOT / "requirements" / lock).read_text()
    pins: dict[str, str] = {}
    for entry in re.split(r"\n(?=[A-Za-z0-9])", text):
        match = PIN.match(entry)
        if match:
            name = canonicalize_name(match.group(1))
            assert name not in pins, f"{lock} pins {name} twice"
            assert "--hash=sha256:" in entry, f"{lock}: {name} has no hash"
            pins[name] = match.group(2)
    return pins


def _requirements(*groups: str, extras: tuple[str, ...] = ()) -> list[Requirement]:
    project = PYPROJECT["project"]
    reqs = list(project["dependencies"])
    for extra in extras:
        reqs += project["optional-dependencies"][extra]
    for group in groups:
        reqs += PYPROJECT["dependency-groups"][group]
    return [Requirement(r) for r in reqs]


def _pose_inputs() -> list[Requirement]:
    lines = (ROOT / "requirements" / "pose.in").read_text().splitlines()
    return [Requirement(line) for line in lines if line.strip() and not line.startswith("#")]


@pytest.mark.parametrize(("lock", "reqs"), [
    ("main.txt", _requirements()),
    ("test.txt", _requirements("test")),
    ("pose.txt", _requirements(extras=("pose",)) + _pose_inputs()),
])
def test_every_dependency_is_pinned_inside_its_range(lock, reqs):
    """Each requirement of pyproject.toml (and pose.in) is pinned in the lock at a version its range allows."""
    pins = _pins(lock)
    for req in reqs:
        name = canonicalize_name(req.name)
        assert name in pins, f"{lock} does not pin {name}: run scripts/lock.sh"
        assert req.specifier.contains(pins[name], prereleases=True), \
            f"{lock} pins {name}=={pins[name]}, outside pyproject's {req.specifier}: run scripts/lock.sh"


def test_torch_is_the_cpu_build():
    """The locks take torch's CPU build (the one on this machine's disk), never PyPI's CUDA build."""
    for lock in ("main.txt", "test.txt", "pose.txt"):
        assert _pins(lock)["torch"].endswith("+cpu"), lock
