#!/usr/bin/env bash
# The Blender tests (blender_tests/) under both supported Blenders: the Blender 3.4 binary (Debian package) and the
# bpy 5.0 module of the project's virtual environment. Fails if either run fails; both always run.
#   bash scripts/blender_tests.sh [PATTERN ...]      (PATTERN: see blender_tests/run.py)
# When `blender` is missing and this runs as root, it installs Debian's blender and python3-numpy with apt-get
# (Blender 3.4's Python is the system Python, which needs python3-numpy for the glTF importer).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

blender_has_numpy() {
    env -u VIRTUAL_ENV blender -b --factory-startup --python-exit-code 1 --python-expr "import numpy" >/dev/null 2>&1
}
if ! command -v blender >/dev/null 2>&1 || ! blender_has_numpy; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "[blender-tests] installing blender and python3-numpy with apt-get"
        apt-get update -q
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q blender python3-numpy
    else
        echo "[blender-tests] no 'blender' binary (or no numpy for it): install blender and python3-numpy" >&2
        exit 1
    fi
fi

# The binary runs as in a user's session: without the project's virtual environment on PATH. With .venv/bin on
# PATH, Debian's Blender (linked to the system libpython) adopts .venv as its Python prefix and imports torch, so
# the worker-process path would go untested. SDT_EXPECT_CORE_MODE lets a test check which path is taken.
source "$ROOT/scripts/plain_env.sh"
status=0
echo "[blender-tests] $(plain_env blender --version 2>/dev/null | head -n 1) (binary)"
SDT_EXPECT_CORE_MODE=subprocess plain_env \
    blender -b --factory-startup -noaudio --python-exit-code 1 --python blender_tests/run.py -- "$@" || status=1

# shellcheck source=env.sh
source "$ROOT/scripts/env.sh" test
echo "[blender-tests] bpy $(python -c 'import bpy; print(bpy.app.version_string)' 2>/dev/null) (module)"
SDT_EXPECT_CORE_MODE=in-process python blender_tests/run.py "$@" || status=1

if [ "$status" -ne 0 ]; then
    echo "[blender-tests] FAILED in at least one Blender" >&2
fi
exit "$status"
