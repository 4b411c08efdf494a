#!/usr/bin/env bash
# Regenerate docs/preferences.png: the add-on's preferences after "Check setup", installed from its zip into
# throw-away user folders, in a Blender 3.4.1 window under Xvfb, without the project's environment (a user's view);
# --enable-event-simulate: the script closes the splash screen with a simulated Esc.
#   tools/preferences_screenshot.sh [OUT.png]     (default docs/preferences.png; needs xvfb-run: apt-get install -y xvfb)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"
out="$(realpath -m "${1:-docs/preferences.png}")"
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: apt-get install -y xvfb" >&2; exit 1; }
blender="${BLENDER:-blender}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
zip="$(python3 tools/build_addon.py --out "$work/dist" | tail -n 1)"
source "$ROOT/scripts/plain_env.sh"
BLENDER_USER_RESOURCES="$work/user" BLENDER_USER_SCRIPTS="$work/scripts" BLENDER_USER_CONFIG="$work/config" \
    plain_env timeout 300 xvfb-run -a -s "-screen 0 1400x1000x24" \
    "$blender" --factory-startup --enable-event-simulate -p 0 0 1400 1000 -noaudio --python tools/preferences_screenshot.py -- "$zip" "$out"
test -s "$out" || { echo "no screenshot written to $out" >&2; exit 1; }
echo "$out: $(stat -c %s "$out") bytes"
