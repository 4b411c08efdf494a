#!/usr/bin/env bash
# The add-on's interactive path (modal run, progress, one-step undo, Esc-cancel, a failing run) in a real Blender
# 3.4 window under Xvfb: blender_tests/ui_driver.py drives it from timers (docs/addon.md, "The interactive test").
#   bash scripts/ui_tests.sh                   (BLENDER=... picks the binary; needs the project's .venv for the core)
# Installs xvfb (xvfb-run, xauth) with apt-get when missing and running as root; otherwise fails with a message.
# Prints the driver's PASS/FAIL lines and a summary; exits non-zero when a check fails or Blender does not finish.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
blender="${BLENDER:-blender}"

if ! command -v xvfb-run >/dev/null 2>&1 || ! command -v xauth >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "[ui-tests] installing xvfb and xauth with apt-get"
        apt-get update -q
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q xvfb xauth
    else
        echo "[ui-tests] FAILED: xvfb-run (package xvfb) and xauth are needed: apt-get install -y xvfb xauth" >&2
        exit 1
    fi
fi
command -v "$blender" >/dev/null 2>&1 || {
    echo "[ui-tests] FAILED: no '$blender' binary (scripts/blender_tests.sh installs it as root)" >&2; exit 1; }
[ -x .venv/bin/python ] || { echo "[ui-tests] FAILED: no .venv (run scripts/test.sh or source scripts/env.sh)" >&2
                              exit 1; }

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
result="$work/result.json"
echo "[ui-tests] $("$blender" --version 2>/dev/null | head -n 1) in a window under Xvfb"
status=0
# --enable-event-simulate: the driver presses Esc with Window.event_simulate (real input is then ignored).
# Outer timeout: the driver quits Blender itself (its watchdog at 480 s); this catches a hang before that.
# TMPDIR: Blender's temporary files (quit.blend), the driver's clip and the operator's work folders go to $work.
# plain_env: Blender's Python as a user has it (no torch), so the core runs as a worker process, as it does for users.
source "$ROOT/scripts/plain_env.sh"
TMPDIR="$work" plain_env timeout -k 10 560 xvfb-run -a -s "-screen 0 1600x900x24" \
    "$blender" --factory-startup --enable-event-simulate -noaudio -p 0 0 1600 900 \
    --python blender_tests/ui_driver.py -- "$result" || status=$?
if [ ! -s "$result" ]; then
    echo "[ui-tests] FAILED: Blender exited with status $status and wrote no result (timeout: 124/137)" >&2
    exit 1
fi
summary="$(.venv/bin/python -c 'import json, sys; r = json.load(open(sys.argv[1])); print(r["summary"])' "$result")"
failed="$(.venv/bin/python -c 'import json, sys; print(json.load(open(sys.argv[1]))["failed"])' "$result")"
echo "[ui-tests] $summary"
if [ "$failed" != 0 ] || [ "$status" != 0 ]; then
    echo "[ui-tests] FAILED ($failed failed checks, Blender exit status $status)" >&2
    exit 1
fi
