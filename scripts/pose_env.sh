#!/usr/bin/env bash
# Create or reuse .venv-pose, the SEPARATE environment for video -> keypoint extraction (MediaPipe Holistic):
# the project (editable) with its `pose` extra (mediapipe==0.10.21), PyAV (reads a video's audio track) and pytest,
# all as locked in requirements/pose.txt.
# SDT_POSE_NO_AV=1 leaves PyAV out (its wheels bundle FFmpeg with GPL parts such as x264; without it, give the
# speech as --audio FILE).
#   bash scripts/pose_env.sh            # then: .venv-pose/bin/python -m pytest tests/core/video/test_extract.py
#   source scripts/pose_env.sh          # same, and puts .venv-pose/bin first on PATH
#
# Why separate: mediapipe depends on opencv-contrib-python (with GUI), the project on opencv-contrib-python-headless;
# both install the same `cv2` package, so one environment cannot hold both cleanly. Here the headless one is
# removed and mediapipe's is reinstalled over it (pip check then reports the project's headless requirement as
# missing; that is expected). The main .venv is not touched.
#
# Idempotent: re-installs only when pyproject.toml, the lock or this script changed; a finished setup takes a second.
# Needs the system's libGL.so.1 (Debian package libgl1; opencv's GUI build links it, mediapipe bundles its own EGL
# and GLES): installed with apt-get when missing and running as root, otherwise the script says what to install.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${SDT_POSE_VENV:-$ROOT/.venv-pose}"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
SYSTEM_LIBS=(libGL.so.1)
DEBIAN_PACKAGES=(libgl1)

_pose_missing_libs() {
    local lib missing=()
    for lib in "${SYSTEM_LIBS[@]}"; do
        ldconfig -p 2>/dev/null | grep -q "[[:space:]]$lib " || missing+=("$lib")
    done
    printf '%s\n' "${missing[@]}"
}

if [ -n "$(_pose_missing_libs)" ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "[pose-env] installing system libraries: ${DEBIAN_PACKAGES[*]}"
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${DEBIAN_PACKAGES[@]}" >/dev/null 2>&1 || {
            apt-get update -qq >/dev/null
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${DEBIAN_PACKAGES[@]}" >/dev/null
        }
    else
        echo "[pose-env] missing system libraries: $(_pose_missing_libs | tr '\n' ' ')" >&2
        echo "[pose-env] install them first: sudo apt-get install ${DEBIAN_PACKAGES[*]}" >&2
        return 1 2>/dev/null || exit 1
    fi
fi

if [ ! -x "$VENV/bin/python" ]; then
    echo "[pose-env] creating virtual environment $VENV ($("$PY" --version))"
    "$PY" -m venv "$VENV"
fi
[ -f "$VENV/.gitignore" ] || echo '*' > "$VENV/.gitignore"  # git never lists the environment

stamp="$VENV/.sdt-pose-installed"
LOCK="$ROOT/requirements/pose.txt"  # the project's `pose` extra + requirements/pose.in, locked (scripts/lock.sh)
want="$( (cat "$ROOT/pyproject.toml" "$LOCK" "${BASH_SOURCE[0]}"; echo "${SDT_POSE_NO_AV:-0}") | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
    rm -f "$stamp"
    echo "[pose-env] installing the locked project with mediapipe into $VENV"
    "$VENV/bin/python" -m pip install --quiet "pip==26.3.1"
    # --require-hashes: exactly the locked set; torch's CPU build lies on this machine's disk (no CUDA download)
    "$VENV/bin/python" -m pip install --quiet --require-hashes -r "$LOCK"
    "$VENV/bin/python" -m pip install --quiet --no-deps --no-build-isolation -e "$ROOT"
    [ "${SDT_POSE_NO_AV:-0}" = 1 ] && "$VENV/bin/python" -m pip uninstall --quiet -y av 2>/dev/null || true
    # Both OpenCV wheels provide cv2/: drop the headless one, then reinstall mediapipe's over what it left.
    installed="$("$VENV/bin/python" -m pip list --format=freeze 2>/dev/null)"
    gui="$(printf '%s\n' "$installed" | sed -n 's/^opencv-contrib-python==//p')"
    if [ -z "$gui" ]; then
        echo "[pose-env] mediapipe did not bring opencv-contrib-python; cannot set up cv2" >&2
        return 1 2>/dev/null || exit 1
    fi
    if printf '%s\n' "$installed" | grep -q '^opencv-contrib-python-headless=='; then
        echo "[pose-env] replacing opencv-contrib-python-headless with mediapipe's opencv-contrib-python $gui"
        "$VENV/bin/python" -m pip uninstall --quiet -y opencv-contrib-python-headless
        "$VENV/bin/python" -m pip install --quiet --force-reinstall --no-deps "opencv-contrib-python==$gui"
    fi
    "$VENV/bin/python" - <<'EOF'
import cv2
import mediapipe as mp

assert hasattr(cv2, "VideoCapture"), "cv2 is broken (two OpenCV wheels fought over it)"
holistic = mp.solutions.holistic  # the legacy solution API this project uses (removed after 0.10.21)
print(f"[pose-env] ok: mediapipe {mp.__version__}, OpenCV {cv2.__version__}")
EOF
    echo "$want" > "$stamp"
fi
export PATH="$VENV/bin:$PATH"
