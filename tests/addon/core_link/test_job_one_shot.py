"""addon/core_link/job.py and launch.py's one-shot worker: replies, crash reports, polling and cancel.

The 'core Pythons' here are small shell scripts that write what a worker writes (or crash like one); one test runs
the repository's real worker.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from addon.core_link import launch
from sdt_core.worker.protocol import GenerateRequest


def _script(tmp: Path, body: str) -> str:
    """A fake 'core Python': a shell script that ignores its arguments and runs ``body``."""
    path = tmp / "fake_python"
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)
    return str(path)


def _request(tmp: Path, **fields) -> GenerateRequest:
    return GenerateRequest(**{"audio": "a.wav", "output": str(tmp / "take.npz"), **fields})


def test_a_crash_reports_the_exit_code_and_the_last_output(tmp_path):
    python = _script(tmp_path, 'echo \'{"progress": [1, 4], "stage": "generating"}\'\necho "stray print"\n'
                               'echo "boom: out of memory" >&2\nexit 3')
    job = launch.start_one_shot(_request(tmp_path), python, tmp_path / "request.json")
    job.wait(timeout=30)
    assert job.result is None and job.finished
    assert "crashed (exit code 3)" in job.error
    assert "boom: out of memory" in job.error and "stray print" in job.error
    assert (job.progress.stage, job.progress.done) == ("generating", 1)
    assert (tmp_path / "request.json").is_file()  # the request went to the worker as a file


def test_the_worker_error_message_is_passed_on(tmp_path):
    python = _script(tmp_path, 'echo \'{"error": "no model given and no default model"}\'\nexit 2')
    job = launch.start_one_shot(_request(tmp_path), python, tmp_path / "request.json")
    job.wait(timeout=30)
    assert job.error == "no model given and no default model"


def test_the_real_worker_reports_a_missing_audio_file(tmp_path):
    """The repository's worker, run by the core Python, answers with an error line (no model is loaded)."""
    request = _request(tmp_path, audio=str(tmp_path / "missing.wav"), model=str(tmp_path / "missing.safetensors"))
    job = launch.start_one_shot(request, sys.executable, tmp_path / "request.json")
    job.wait(timeout=120)
    assert job.result is None
    assert "missing.safetensors" in job.error
    assert "crashed" not in job.error


def test_poll_does_not_block_and_cancel_stops_the_process(tmp_path):
    python = _script(tmp_path, 'echo \'{"progress": [0, 1], "stage": "loading model"}\'\nsleep 30')
    job = launch.start_one_shot(_request(tmp_path), python, tmp_path / "request.json")
    start = time.perf_counter()
    assert job.poll() is False
    assert time.perf_counter() - start < 0.5
    job.cancel()
    job.wait(timeout=10)
    assert job.cancelled and job.error == "cancelled"
    assert job.process.poll() is not None
