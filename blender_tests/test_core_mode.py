"""Each Blender takes the expected path to the core: the 3.4 binary (no torch in its Python) the worker process,
the bpy module in the project's environment in-process. (core_link itself is tested with plain pytest in
tests/addon/core_link/.)"""

from __future__ import annotations

import os

from helpers import BlenderTestCase

from addon.core_link import launch


class CoreModeTest(BlenderTestCase):
    def test_the_expected_core_mode(self):
        """scripts/blender_tests.sh says which path each Blender must take (SDT_EXPECT_CORE_MODE)."""
        expected = os.environ.get("SDT_EXPECT_CORE_MODE")
        if not expected:
            self.skipTest("SDT_EXPECT_CORE_MODE not set (run through scripts/blender_tests.sh)")
        self.assertEqual("in-process" if launch.in_process_available() else "subprocess", expected)
