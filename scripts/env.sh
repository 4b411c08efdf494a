# Sourced by the other scripts: create or reuse the project's virtual environment in .venv and install the project
# into it (editable) with the given dependency groups. Re-installs only when pyproject.toml changed.
#   source scripts/env.sh [GROUP ...]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${SDT_VENV:-$ROOT/.venv}"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3

if [ ! -x "$VENV/bin/python" ]; then
    echo "[env] creating virtual environment $VENV ($("$PY" --version))"
    "$PY" -m venv "$VENV"
fi
# pip >= 25.1 reads [dependency-groups]
"$VENV/bin/python" -m pip install --quiet --upgrade "pip>=25.1"

groups=("$@")
stamp="$VENV/.sdt-installed-$(printf '%s' "${groups[*]:-none}" | tr ' ' '-')"
want="$(sha256sum "$ROOT/pyproject.toml" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
    echo "[env] installing the project${groups:+ with groups: ${groups[*]}}"
    args=(-e "$ROOT")
    for g in "${groups[@]}"; do args+=(--group "$ROOT/pyproject.toml:$g"); done
    # torch is pinned to 2.13.0 in pyproject: that CPU build lies on this machine's disk (no CUDA download)
    "$VENV/bin/python" -m pip install --quiet "${args[@]}"
    echo "$want" > "$stamp"
fi
export PATH="$VENV/bin:$PATH"
