#!/usr/bin/env bash
# The main job on the embedded default: bundled speech -> keypoints (and, as the add-on lands, the animated
# default character, .blend, .usd and a preview video). Prints where everything is.
#   bash scripts/demo.sh [OUT_DIR]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
exec python -m sdt_core demo --out "${1:-$ROOT/out/demo}"
