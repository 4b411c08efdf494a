"""A Blender whose Python has no numpy (Debian's 3.4 without python3-numpy): the add-on borrows the core's numpy,
only numpy, and generates a take. Simulated in a child Blender with the system numpy taken off ``sys.path``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import unittest
from pathlib import Path

import bpy
from helpers import FIXTURES, REPO, BlenderTestCase

SPEECH = FIXTURES / "speech" / "arctic" / "arctic_a0007.wav"
CHILD = r'''
import json, sys
from pathlib import Path
hidden = [p for p in sys.path if (Path(p) / "numpy").is_dir()]
sys.path[:] = [p for p in sys.path if p not in hidden]
for name in [n for n in sys.modules if n == "numpy" or n.startswith("numpy.")]:
    del sys.modules[name]
try:
    import numpy
    had = True
except ImportError:
    had = False
import bpy
repo, audio, out = sys.argv[sys.argv.index("--") + 1:]
sys.path.insert(0, repo)
import addon
addon.register()
import numpy
bpy.ops.wm.open_mainfile(filepath=str(Path(repo) / "rigs" / "default_character" / "character.blend"))
bpy.context.scene.sdt.audio_path = audio
bpy.context.view_layer.objects.active = bpy.data.objects["SDT_Character"]
result = bpy.ops.sdt.generate_gestures()
try:
    import torch
    torch_here = True
except ImportError:
    torch_here = False
from addon.bake.takes import newest_take
obj = bpy.data.objects["SDT_Character"]
strip = newest_take(obj)  # the take is on its own NLA track; the active action stays the user's
Path(out).write_text(json.dumps({"had_numpy": had, "hidden": hidden, "numpy": numpy.__file__,
                                 "result": sorted(result), "action": strip.action.name if strip else None,
                                 "torch": torch_here}))
'''

NO_NUMPY_CHILD = r'''
import sys
from pathlib import Path
sys.path[:] = [p for p in sys.path if not (Path(p) / "numpy").is_dir()]
repo = sys.argv[sys.argv.index("--") + 1]
sys.path.insert(0, repo)
import addon
try:
    addon.register()
except ImportError as exc:
    print("REGISTER FAILED: " + str(exc))
'''


@unittest.skipIf(bpy.app.version >= (4, 0, 0) or not Path(bpy.app.binary_path or "").name.startswith("blender"),
                 "needs the Blender 3.4 binary (the bpy module and official builds bundle numpy)")
class BorrowedNumpyTest(BlenderTestCase):
    def test_generate_without_numpy_of_its_own(self):
        tmp = Path(tempfile.mkdtemp(prefix="sdt_numpy_test_"))
        self.addCleanup(shutil.rmtree, tmp, True)
        script, out = tmp / "child.py", tmp / "out.json"
        script.write_text(CHILD)
        env = {**os.environ, "XDG_CACHE_HOME": str(tmp / "cache")}
        proc = subprocess.run([bpy.app.binary_path, "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1",
                               "--python", str(script), "--", str(REPO), str(SPEECH), str(out)],
                              capture_output=True, text=True, timeout=600, env=env)
        self.assertEqual(proc.returncode, 0, proc.stdout[-3000:] + proc.stderr[-3000:])
        info = json.loads(out.read_text())
        self.assertFalse(info["had_numpy"], info)  # the simulation really hid it
        self.assertTrue(info["numpy"].startswith(str(tmp / "cache" / "sdt_gestures")), info)
        self.assertEqual(info["result"], ["FINISHED"])
        self.assertIn("arctic_a0007", info["action"])
        self.assertFalse(info["torch"], "only numpy is borrowed, not the core's whole environment")

    def test_no_numpy_and_no_core_says_what_to_install(self):
        """No numpy of its own and no core to lend one: enabling fails with the command that installs it."""
        tmp = Path(tempfile.mkdtemp(prefix="sdt_numpy_test_"))
        self.addCleanup(shutil.rmtree, tmp, True)
        script = tmp / "child.py"
        script.write_text(NO_NUMPY_CHILD)
        env = {**os.environ, "XDG_CACHE_HOME": str(tmp / "cache"), "SDT_PYTHON": "/usr/bin/false"}
        proc = subprocess.run([bpy.app.binary_path, "-b", "--factory-startup", "-noaudio", "--python-exit-code", "1",
                               "--python", str(script), "--", str(REPO)], capture_output=True, text=True, timeout=300,
                              env=env)
        failed = [line for line in proc.stdout.splitlines() if line.startswith("REGISTER FAILED: ")]
        self.assertTrue(failed, proc.stdout[-3000:] + proc.stderr[-3000:])
        self.assertIn("has no numpy and the core's Python could not lend one", failed[0])
        self.assertIn("install it with `sudo apt-get install python3-numpy` (Blender runs the system Python 3.11",
                      failed[0])
