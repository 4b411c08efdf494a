"""Run mypy on the packages and hold their error counts to ``tools/typecheck_baseline.json``: a count may only go down.

    python tools/typecheck.py            # fails when a package has more errors than recorded
    python tools/typecheck.py --lower    # after fixing errors: write the lower counts into the baseline

The settings are in ``pyproject.toml`` (``[tool.mypy]``); the baseline maps each checked package to its error
count. A count above the record fails and lists that package's errors; a count below it passes and says to lower
the record, so that the number only ever goes down. ``--lower`` never raises a recorded number.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BASELINE = REPO / "tools" / "typecheck_baseline.json"
ERROR = re.compile(r"^(?P<path>[^:\s]+\.py):\d+(:\d+)?: error: ")


def run_mypy(packages: list[str]) -> list[str]:
    """mypy's error lines for ``packages`` (a fatal mypy failure, exit status 2, stops the script)."""
    cmd = [sys.executable, "-m", "mypy", "--no-color-output", "--no-pretty", "--no-error-summary", *packages]
    result = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, check=False)
    if result.returncode not in (0, 1):
        sys.exit(f"[typecheck] mypy failed (exit {result.returncode}):\n{result.stderr}{result.stdout}")
    return [line for line in result.stdout.splitlines() if ERROR.match(line)]


def package_of(line: str) -> str:
    return Path(ERROR.match(line)["path"]).parts[0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lower", action="store_true", help="write counts that went down into the baseline")
    args = parser.parse_args(argv)
    baseline: dict[str, int] = json.loads(BASELINE.read_text())
    errors = run_mypy(sorted(baseline))
    counts = Counter(package_of(line) for line in errors)
    worse = [pkg for pkg in sorted(baseline) if counts[pkg] > baseline[pkg]]
    better = [pkg for pkg in sorted(baseline) if counts[pkg] < baseline[pkg]]
    for pkg in sorted(baseline):
        print(f"[typecheck] {pkg}: {counts[pkg]} mypy errors (recorded {baseline[pkg]})")
    for pkg in worse:
        print(f"[typecheck] {pkg} has more errors than recorded; fix the new ones:")
        print("\n".join(line for line in errors if package_of(line) == pkg))
    if better and args.lower:
        baseline.update({pkg: counts[pkg] for pkg in better})
        BASELINE.write_text(json.dumps(baseline, indent=2, sort_keys=True) + "\n")
        print(f"[typecheck] lowered the record in {BASELINE.relative_to(REPO)}: {', '.join(better)}")
    elif better:
        print(f"[typecheck] fewer errors than recorded in {', '.join(better)}: lower the numbers in "
              f"{BASELINE.relative_to(REPO)} (python tools/typecheck.py --lower)")
    return 1 if worse else 0


if __name__ == "__main__":
    sys.exit(main())
