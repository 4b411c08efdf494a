#!/usr/bin/env bash
# Refresh the lock files in requirements/ from pyproject.toml: every package pinned to one version with its hashes,
# so that a fresh machine installs exactly what the suite was run with (an unpinned scipy once resolved to 1.17 and
# moved a metric). Run it after changing a dependency in pyproject.toml, then run the tests and commit the locks.
#   bash scripts/lock.sh [--upgrade]       (--upgrade: newest versions within pyproject's ranges; default: keep pins)
# The resolver is uv (installed into a throwaway virtual environment); installing uses plain pip (scripts/env.sh).
# torch is resolved from /opt/wheels, where this kind of machine keeps the CPU build (PyPI's is a CUDA build).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
tool="$(mktemp -d)"
trap 'rm -rf "$tool"' EXIT
"$PY" -m venv "$tool/venv"
"$tool/venv/bin/python" -m pip install --quiet "uv==0.13.15"
uv="$tool/venv/bin/uv"
upgrade=()
[ "${1:-}" = --upgrade ] && upgrade=(--upgrade)
common=(--python-version 3.11 --python-platform x86_64-manylinux_2_28 --generate-hashes --no-emit-find-links
        --find-links "${SDT_WHEELS:-/opt/wheels}" --quiet "${upgrade[@]}")
cd "$ROOT"
# main: what `pip install sdt-gestures` needs; test: that plus bpy, pytest, ruff and mypy (the .venv of the scripts);
# pose: the main set plus MediaPipe, PyAV and pytest (the separate .venv-pose of scripts/pose_env.sh).
"$uv" pip compile pyproject.toml "${common[@]}" -o requirements/main.txt
"$uv" pip compile pyproject.toml --group test "${common[@]}" -o requirements/test.txt
"$uv" pip compile pyproject.toml requirements/pose.in --extra pose "${common[@]}" -o requirements/pose.txt
for f in requirements/{main,test,pose}.txt; do
    echo "[lock] $f: $(grep -c '^[A-Za-z0-9]' "$f") packages"
done
