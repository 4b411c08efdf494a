#!/usr/bin/env bash
# The main job on the embedded default: bundled speech -> default model -> take (.npz/.json) and 2-D preview video,
# then the default character animated in Blender (bpy 5.0 module) -> .blend and .usd. Prints where everything is.
#   bash scripts/demo.sh [OUT_DIR]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh" test
OUT="${1:-$ROOT/out/demo}"
python -m sdt_core demo --out "$OUT"
python "$ROOT/scripts/demo_blender.py" "$OUT" 2>&1 | grep -v '^\(Info\|Read\|Saved\|[0-9:.]\+ \+blend\)' || true
echo "[demo] take, preview video, demo.blend and demo.usd are in $OUT"
