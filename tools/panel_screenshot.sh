#!/usr/bin/env bash
# Regenerate docs/panel.png: the add-on's SDT sidebar panel in a real Blender window (Blender 3.4.1 under Xvfb).
#   tools/panel_screenshot.sh [OUT.png]          (default docs/panel.png; needs xvfb-run: apt-get install -y xvfb)
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-docs/panel.png}"
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: apt-get install -y xvfb" >&2; exit 1; }
blender="${BLENDER:-blender}"
# -p: window position and size; --enable-event-simulate: the script picks the sidebar tab with simulated events
timeout 300 xvfb-run -a -s "-screen 0 1600x1000x24" \
    "$blender" --factory-startup --enable-event-simulate -p 0 0 1600 1000 -noaudio \
    --python tools/panel_screenshot.py -- "$out"
test -s "$out" || { echo "no screenshot written to $out" >&2; exit 1; }
echo "$out: $(stat -c %s "$out") bytes"
