#!/usr/bin/env bash
# The whole test suite, from nothing: virtual environment, dependencies, lint, tests (slow ones included).
#   bash scripts/test.sh [PYTEST ARGS ...]
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/env.sh" test
cd "$ROOT"
echo "[test] ruff"
ruff check .
echo "[test] pytest"
python -m pytest "$@"
