#!/usr/bin/env bash
# The main job on the embedded default: bundled speech -> default model -> take (.npz/.json) and 2-D preview video,
# then the default character animated in Blender (bpy 5.0 module) by the headless batch (addon/batch.py, the add-on's
# own operator) -> .blend and .usd with the speech beside it (--overwrite: a rerun replaces its own outputs). Prints
# where everything is.
#   bash scripts/demo.sh [OUT_DIR]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh" test
OUT="${1:-$ROOT/out/demo}"
python -m sdt_core demo --out "$OUT"
python -m addon.batch --audio "$ROOT/sdt_core/data/demo_speech.wav" --rig default --out "$OUT" --fps 24 \
    --usd --copy-audio --blend --overwrite 2>&1 | grep -v '^\(Info\|Read\|Saved\|[0-9:.]\+ \+blend\|#\)' || true
test -s "$OUT/demo_speech.usd" && test -s "$OUT/demo_speech.blend"
echo "[demo] take, preview video, demo_speech.blend, demo_speech.usd and summary.json are in $OUT"
