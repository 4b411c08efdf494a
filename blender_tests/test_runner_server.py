"""addon/core_link/warm_worker.py: the warm worker answers take after take in one process; cancel, crash and busy
fall back."""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

from helpers import FIXTURES, REPO, BlenderTestCase

from addon.core_link import runner, warm_worker

CORE_PYTHON = str(REPO / ".venv" / "bin" / "python")
SPEECH = FIXTURES / "speech" / "arctic" / "arctic_a0007.wav"


def _group_alive(pid: int) -> bool:
    try:
        os.killpg(pid, 0)
    except OSError:
        return False
    return True


class WarmWorkerTest(BlenderTestCase):
    def setUp(self) -> None:
        super().setUp()
        warm_worker.close_all()
        self.tmp = Path(tempfile.mkdtemp(prefix="sdt_server_test_"))
        self.addCleanup(shutil.rmtree, self.tmp, True)
        self.addCleanup(warm_worker.close_all)

    def request(self, name: str, audio: Path = SPEECH) -> runner.Request:
        return runner.Request(audio=str(audio), output=str(self.tmp / f"{name}.npz"), template="row:3")

    def test_takes_reuse_one_process_and_cancel_replaces_it(self):
        first = runner._start_worker(self.request("a"), CORE_PYTHON, self.tmp / "a.json")
        first.wait(timeout=300)
        self.assertEqual((first.mode, first.error), ("subprocess (warm)", None))
        self.assertTrue(Path(first.result).is_file())
        second = runner._start_worker(self.request("b"), CORE_PYTHON, self.tmp / "b.json")
        second.wait(timeout=300)
        self.assertIsNone(second.error)
        self.assertEqual(second._proc.pid, first._proc.pid)  # the same warm process
        self.assertTrue(warm_worker.servers()[CORE_PYTHON].alive)
        # a request while it is busy gets a one-shot process instead
        third = runner._start_worker(self.request("c"), CORE_PYTHON, self.tmp / "c.json")
        fourth = runner._start_worker(self.request("d"), CORE_PYTHON, self.tmp / "d.json")
        self.assertEqual((third.mode, fourth.mode), ("subprocess (warm)", "subprocess"))
        fourth.wait(timeout=300)
        self.assertIsNone(fourth.error)
        # cancelling the warm one ends that process group; the next request starts a fresh worker
        pid = third._proc.pid
        third.cancel()
        third.wait(timeout=30)
        self.assertEqual(third.error, "cancelled")
        deadline = time.monotonic() + 10
        while _group_alive(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        self.assertFalse(_group_alive(pid))
        fifth = runner._start_worker(self.request("e"), CORE_PYTHON, self.tmp / "e.json")
        fifth.wait(timeout=300)
        self.assertIsNone(fifth.error)
        self.assertNotEqual(fifth._proc.pid, pid)

    def test_an_error_keeps_the_worker_and_a_crash_is_reported(self):
        bad = runner._start_worker(self.request("x", self.tmp / "missing.wav"), CORE_PYTHON, self.tmp / "x.json")
        bad.wait(timeout=300)
        self.assertIn("missing.wav", bad.error)
        self.assertNotIn("crashed", bad.error)
        good = runner._start_worker(self.request("y"), CORE_PYTHON, self.tmp / "y.json")
        good.wait(timeout=300)
        self.assertIsNone(good.error)
        self.assertEqual(good._proc.pid, bad._proc.pid)
        fake = self.tmp / "fake_python"  # a 'core Python' whose worker reads one request and dies
        fake.write_text('#!/bin/sh\nread line\necho \'{"id": 1, "progress": [0, 1], "stage": "loading model"}\'\n'
                        'echo "boom: out of memory" >&2\nexit 3\n')
        fake.chmod(0o755)
        crashed = runner._start_worker(self.request("z"), str(fake), self.tmp / "z.json")
        crashed.wait(timeout=30)
        self.assertEqual(crashed.mode, "subprocess (warm)")
        self.assertIn("exit code 3", crashed.error)
        self.assertIn("boom: out of memory", crashed.error)
        self.assertEqual(crashed.progress.stage, "loading model")

    def test_the_one_shot_switch(self):
        os.environ[runner.ENV_ONESHOT] = "1"
        try:
            job = runner._start_worker(self.request("o"), CORE_PYTHON, self.tmp / "o.json")
            job.wait(timeout=300)
        finally:
            del os.environ[runner.ENV_ONESHOT]
        self.assertEqual((job.mode, job.error), ("subprocess", None))
        self.assertEqual(warm_worker.servers(), {})
