#!/usr/bin/env bash
# The whole test suite, from nothing: virtual environment, dependencies (espeak-ng too, with apt when missing and
# root), lint, the type check (mypy's error count per package may only go down: tools/typecheck.py), the Python tests
# (slow ones included), the Blender tests under Blender 3.4 (Debian's binary, installed with apt when missing and
# root) and under the bpy 5.0 module, the add-on's interactive path in a Blender 3.4 window under Xvfb
# (scripts/ui_tests.sh; xvfb likewise installed with apt), then the video-extraction and photo-keypoint tests in
# their own environment (MediaPipe's OpenCV clashes with the headless one of the main environment).
#   bash scripts/test.sh [PYTEST ARGS ...]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh" test
cd "$ROOT"
if ! command -v espeak-ng >/dev/null 2>&1 && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    # the default model's card is measured on speech synthesised by espeak-ng (tests/core/data)
    echo "[test] installing espeak-ng with apt-get"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q espeak-ng >/dev/null 2>&1 || {
        apt-get update -q >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q espeak-ng >/dev/null
    }
fi
echo "[test] ruff"
ruff check .
echo "[test] mypy: error counts against tools/typecheck_baseline.json"
python tools/typecheck.py
echo "[test] pytest"
python -m pytest "$@"
echo "[test] blender tests"
bash scripts/blender_tests.sh
echo "[test] UI tests: the add-on's modal path in a Blender 3.4 window under Xvfb"
bash scripts/ui_tests.sh
echo "[test] video extraction and photo keypoints (MediaPipe, .venv-pose)"
bash scripts/pose_env.sh
.venv-pose/bin/python -m pytest tests/core/video/test_extract.py tests/core/video/test_mapping.py \
    tests/core/render/test_photo_mediapipe.py -q -p no:cacheprovider
