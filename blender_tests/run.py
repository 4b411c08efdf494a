"""Run the tests that need Blender: every ``blender_tests/test_*.py``, with unittest, inside real Blender.

    blender -b --factory-startup -noaudio --python-exit-code 1 --python blender_tests/run.py -- [PATTERN ...]
    .venv/bin/python blender_tests/run.py [PATTERN ...]            # the bpy module (Blender 5.0)

A PATTERN keeps the tests whose id (``test_rigs.FixtureRigTest.test_cesium_man``) contains it, or matches it as
an fnmatch pattern when it has a ``*``. The last line printed is ``N passed, M failed``; the exit status is 1 when
a test fails or errors, or when no test ran. ``scripts/blender_tests.sh`` runs both Blenders.
"""

from __future__ import annotations

import sys
import time
import unittest
from pathlib import Path

import bpy

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
for path in (str(HERE), str(REPO)):  # test modules import `helpers` and the repository's `rigs`
    if path not in sys.path:
        sys.path.insert(0, path)


def script_args() -> list[str]:
    """Arguments after ``--`` (Blender binary) or after the script name (plain Python with the bpy module)."""
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1:]
    return sys.argv[1:] if sys.argv and sys.argv[0].endswith(".py") else []


class _TimedResult(unittest.TextTestResult):
    """Records each test's wall time, so the runner can name the slow ones."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.timings: list[tuple[float, str]] = []
        self._started = 0.0

    def startTest(self, test: unittest.TestCase) -> None:
        self._started = time.perf_counter()
        super().startTest(test)

    def stopTest(self, test: unittest.TestCase) -> None:
        super().stopTest(test)
        self.timings.append((time.perf_counter() - self._started, test.id()))


def main(patterns: list[str]) -> int:
    loader = unittest.TestLoader()
    if patterns:
        loader.testNamePatterns = [p if "*" in p else f"*{p}*" for p in patterns]
    suite = loader.discover(str(HERE), pattern="test_*.py", top_level_dir=str(HERE))
    start = time.perf_counter()
    result = unittest.TextTestRunner(stream=sys.stdout, verbosity=2, resultclass=_TimedResult).run(suite)
    failed = len(result.failures) + len(result.errors) + len(result.unexpectedSuccesses)
    passed = result.testsRun - failed - len(result.skipped)
    print(f"Blender {bpy.app.version_string}: {result.testsRun} tests in {time.perf_counter() - start:.1f} s"
          + (f", {len(result.skipped)} skipped" if result.skipped else ""))
    slowest = sorted(result.timings, reverse=True)[:5]
    print("slowest: " + ", ".join(f"{name.rsplit('.', 2)[-2]}.{name.rsplit('.', 1)[-1]} {seconds:.1f} s"
                                  for seconds, name in slowest))
    print(f"{passed} passed, {failed} failed", flush=True)
    return 1 if failed or result.testsRun == 0 else 0


if __name__ == "__main__":
    sys.exit(main(script_args()))
