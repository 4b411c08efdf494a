"""The core Python's discovery is remembered: a second "Generate" does not re-run the 1.5 s import check."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from helpers import BlenderTestCase

from addon.core_link import runner


class DiscoveryCacheTest(BlenderTestCase):
    def setUp(self) -> None:
        super().setUp()
        self._saved = (dict(runner._VERIFIED), runner._can_import_core)
        runner._VERIFIED.clear()
        self.addCleanup(self._restore)

    def _restore(self) -> None:
        verified, check = self._saved
        runner._VERIFIED.clear()
        runner._VERIFIED.update(verified)
        runner._can_import_core = check

    def test_a_verified_python_is_not_checked_again_while_it_exists(self):
        tmp = Path(tempfile.mkdtemp(prefix="sdt_discovery_"))
        self.addCleanup(shutil.rmtree, tmp, True)
        python = tmp / "python"
        python.write_text("#!/bin/sh\n")
        checks: list[str] = []

        def check(path: str) -> bool:
            checks.append(path)
            return path == str(python) and Path(path).is_file()

        runner._can_import_core = check
        self.assertEqual(runner.find_core_python(str(python)), str(python))
        self.assertEqual(runner.find_core_python(str(python)), str(python))
        self.assertEqual(checks, [str(python)])  # the second call used the remembered answer
        python.unlink()  # gone: checked again, and an unusable preference is still a clear error
        with self.assertRaisesRegex(runner.RunnerError, "preferences"):
            runner.find_core_python(str(python))
        self.assertEqual(checks, [str(python), str(python)])


class CoreModeTest(BlenderTestCase):
    def test_the_expected_core_mode(self):
        """scripts/blender_tests.sh says which path each Blender must take: the 3.4 binary (no torch in its Python)
        the worker process, the bpy module in the project's environment in-process."""
        expected = os.environ.get("SDT_EXPECT_CORE_MODE")
        if not expected:
            self.skipTest("SDT_EXPECT_CORE_MODE not set (run through scripts/blender_tests.sh)")
        self.assertEqual("in-process" if runner.in_process_available() else "subprocess", expected)
