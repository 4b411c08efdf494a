# Sourced by the other scripts: create or reuse the project's virtual environment in .venv and install into it
# exactly the locked dependencies (requirements/<set>.txt, with hashes; see scripts/lock.sh), then the project
# itself (editable, no dependency resolution). Re-installs only when pyproject.toml or the lock file changed.
#   source scripts/env.sh [test]       (test: the lock with bpy, pytest, ruff and mypy; none: the runtime lock)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${SDT_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
PIP_VERSION="26.3.1"  # pinned like the rest; pip >= 25.1 reads [dependency-groups]

lock_set="${1:-main}"
LOCK="$ROOT/requirements/$lock_set.txt"
if [ ! -f "$LOCK" ]; then
    echo "[env] no lock file $LOCK (sets: main, test; scripts/lock.sh writes them)" >&2
    return 1 2>/dev/null || exit 1
fi
if [ ! -x "$VENV/bin/python" ]; then
    echo "[env] creating virtual environment $VENV ($("$PY" --version))"
    "$PY" -m venv "$VENV"
fi
[ -f "$VENV/.gitignore" ] || echo '*' > "$VENV/.gitignore"  # git never lists the environment

stamp="$VENV/.sdt-installed-$lock_set"
want="$(cat "$ROOT/pyproject.toml" "$LOCK" | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
    echo "[env] installing the locked dependencies ($(basename "$LOCK")) and the project into $VENV"
    "$VENV/bin/python" -m pip install --quiet "pip==$PIP_VERSION"
    # --require-hashes: every package exactly as locked; torch's CPU build lies on this machine's disk (no CUDA).
    "$VENV/bin/python" -m pip install --quiet --require-hashes -r "$LOCK"
    # The project itself: no dependency resolution (the lock has them), built with the locked setuptools.
    "$VENV/bin/python" -m pip install --quiet --no-deps --no-build-isolation -e "$ROOT"
    echo "$want" > "$stamp"
fi
export PATH="$VENV/bin:$PATH"
