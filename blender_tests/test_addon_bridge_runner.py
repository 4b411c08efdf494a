"""addon/core_link/runner.py (errors, cancel, polling) and addon/bake/bridge.py (measuring, rollback on failure),
without a model."""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import bpy
import numpy as np
from helpers import REPO, BlenderTestCase

from addon import blender_compat
from addon.bake import bridge
from addon.core_link import runner

CHARACTER = REPO / "rigs" / "default_character.blend"
CORE_PYTHON = REPO / ".venv" / "bin" / "python"


def _script(tmp: Path, body: str) -> str:
    """A fake 'core Python': a shell script that ignores its arguments and runs ``body``."""
    path = tmp / "fake_python"
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)
    return str(path)


class RunnerTest(BlenderTestCase):
    def setUp(self) -> None:
        super().setUp()
        self.tmp = Path(tempfile.mkdtemp(prefix="sdt_runner_test_"))
        self.addCleanup(shutil.rmtree, self.tmp, True)
        self.request = runner.Request(audio="a.wav", output=str(self.tmp / "take.npz"))

    def test_crash_reports_exit_code_and_last_output(self):
        python = _script(self.tmp, 'echo \'{"progress": [1, 4], "stage": "generating"}\'\n'
                                   'echo "boom: out of memory" >&2\nexit 3')
        job = runner.start_subprocess(self.request, python, self.tmp / "request.json")
        job.wait(timeout=30)
        assert job.result is None
        assert "exit code 3" in job.error, job.error
        assert "boom: out of memory" in job.error, job.error
        assert job.progress.stage == "generating"
        assert job.progress.done == 1

    def test_worker_error_message_is_passed_on(self):
        python = _script(self.tmp, 'echo \'{"error": "no model given and no default model"}\'\nexit 2')
        job = runner.start_subprocess(self.request, python, self.tmp / "request.json")
        job.wait(timeout=30)
        assert job.error == "no model given and no default model"

    def test_real_worker_reports_a_missing_audio_file(self):
        """The repository's worker, run by the core Python, answers with an error line (no model is loaded)."""
        request = runner.Request(audio=str(self.tmp / "missing.wav"), output=str(self.tmp / "take.npz"),
                                 model=str(self.tmp / "missing.safetensors"))
        job = runner.start_subprocess(request, str(CORE_PYTHON), self.tmp / "request.json")
        job.wait(timeout=120)
        assert job.result is None
        assert job.error
        assert "crashed" not in job.error, job.error

    def test_poll_does_not_block_and_cancel_stops_the_process(self):
        python = _script(self.tmp, 'echo \'{"progress": [0, 1], "stage": "loading model"}\'\nsleep 30')
        job = runner.start_subprocess(self.request, python, self.tmp / "request.json")
        start = time.perf_counter()
        assert job.poll() is False
        assert time.perf_counter() - start < 0.5
        job.cancel()
        job.wait(timeout=10)
        assert job.cancelled
        assert job.error == "cancelled"

    def test_a_bad_preference_is_a_clear_error(self):
        try:
            runner.find_core_python("/nonexistent/bin/python")
        except runner.RunnerError as exc:
            message = str(exc)
        else:
            message = ""
        assert "/nonexistent/bin/python" in message, message
        assert "preferences" in message, message

    def test_discovery_finds_the_repository_venv(self):
        origins = [origin for origin, _ in runner.python_candidates()]
        assert "the .venv beside the add-on" in origins
        assert runner.in_process_available() == ("torch" in sys.modules or _has_torch())


def _has_torch() -> bool:
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


def _fake_lifted(obj, rigmap, frames: int = 6):
    """A small LiftedTake on the rig: elbows bent forward, the jaw opening, a nod; enough to exercise the bake."""
    from sdt_core.lifting import LiftedTake

    rig = bridge.measure_rig(obj, rigmap)
    sh = np.array(rig.shoulders)  # (2, 3)
    t = np.linspace(0.0, 1.0, frames)[:, None, None]
    elbow = sh + np.array([0.0, 0.0, -rig.upper_arms[0]])
    wrist = elbow + rig.forearms[0] * np.array([0.0, -np.cos(0.3), np.sin(0.3)]) * (1 - 0.1 * t)
    pole = elbow + np.array([0.0, 0.3, 0.0])
    head_q = np.tile([1.0, 0.0, 0.0, 0.0], (frames, 1))
    return LiftedTake(fps=24.0, rig=rig, shoulder=np.broadcast_to(sh, (frames, 2, 3)).copy(),
                      elbow=np.broadcast_to(elbow, (frames, 2, 3)).copy(), wrist=wrist,
                      elbow_pole=np.broadcast_to(pole, (frames, 2, 3)).copy(), head_rotation=np.zeros((frames, 3)),
                      head_quaternion=head_q, jaw=np.linspace(0.0, 0.3, frames),
                      finger_curl=np.zeros((frames, 2, 5, 3)), eyelids=None, brows=None,
                      arm_depth_sign=np.ones((frames, 2, 2), dtype=np.int8))


class BridgeTest(BlenderTestCase):
    def load(self):
        bpy.ops.wm.open_mainfile(filepath=str(CHARACTER))
        obj = bpy.data.objects["SDT_Character"]
        return obj, bridge.resolve_rigmap(obj)

    def test_measure_rig_reads_rest_bone_heads(self):
        obj, rigmap = self.load()
        rig = bridge.measure_rig(obj, rigmap)
        assert abs(rig.upper_arm_left - 0.30) < 1e-4
        assert abs(rig.forearm_right - 0.26) < 1e-4
        assert abs(rig.shoulder_left[0] - 0.175) < 1e-4
        assert rig.head[2] > rig.neck[2]

    def test_a_failing_bake_leaves_the_rig_as_it_was(self):
        obj, rigmap = self.load()
        prior = blender_compat.new_action("user animation", obj)
        blender_compat.assign_action(obj, prior)
        bpy.context.view_layer.objects.active = obj
        bpy.ops.object.mode_set(mode="POSE")
        bpy.context.scene.frame_set(7)
        before = (len(bpy.data.objects), sorted(a.name for a in bpy.data.actions),
                  sum(len(pb.constraints) for pb in obj.pose.bones))

        def broken(*_args, **_kwargs):
            raise RuntimeError("bake failed on purpose")

        original, bridge.bake_visual = bridge.bake_visual, broken
        try:
            bridge.apply_lifted(obj, rigmap, _fake_lifted(obj, rigmap), start_frame=1, action_name="take")
        except RuntimeError as exc:
            message = str(exc)
        else:
            message = ""
        finally:
            bridge.bake_visual = original
        assert message == "bake failed on purpose"
        after = (len(bpy.data.objects), sorted(a.name for a in bpy.data.actions),
                 sum(len(pb.constraints) for pb in obj.pose.bones))
        assert after == before
        assert obj.animation_data.action == prior
        assert obj.mode == "POSE"
        assert bpy.context.scene.frame_current == 7

    def test_apply_keeps_names_unique_and_the_old_action(self):
        obj, rigmap = self.load()
        bpy.data.actions.new("take")  # someone else's action with the wanted name
        first = bridge.apply_lifted(obj, rigmap, _fake_lifted(obj, rigmap), start_frame=1, action_name="take")
        second = bridge.apply_lifted(obj, rigmap, _fake_lifted(obj, rigmap), start_frame=1, action_name="take")
        assert (first.name, second.name) == ("take.001", "take.002")
        assert first.use_fake_user
        assert obj.animation_data.action == second
        assert not any(o.name.startswith(bridge.HELPER_PREFIX) for o in bpy.data.objects)
        assert not any(a.name.startswith(bridge.HELPER_PREFIX) for a in bpy.data.actions)
