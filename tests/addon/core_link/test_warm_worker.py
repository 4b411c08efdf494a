"""addon/core_link/warm_worker.py: one warm worker answers take after take; busy, cancel and crash fall back."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

from addon.core_link import launch, warm_worker
from sdt_core.inference.template_choice import TemplateChoice
from sdt_core.worker.protocol import GenerateRequest
from tests.conftest import SPEECH as SPEECH_DIR

CORE_PYTHON = sys.executable  # the project's environment: what the add-on finds as the core Python
SPEECH = SPEECH_DIR / "arctic" / "arctic_a0007.wav"


@pytest.fixture(autouse=True)
def no_warm_workers():
    warm_worker.close_all()
    yield
    warm_worker.close_all()


def _request(tmp: Path, name: str, audio: Path = SPEECH) -> GenerateRequest:
    return GenerateRequest(audio=str(audio), output=str(tmp / f"{name}.npz"), template=TemplateChoice("row", row=3))


def _group_alive(pid: int) -> bool:
    try:
        os.killpg(pid, 0)
    except OSError:
        return False
    return True


def test_takes_reuse_one_process_busy_falls_back_and_cancel_replaces_it(tmp_path):
    first = launch.start_worker(_request(tmp_path, "a"), CORE_PYTHON, tmp_path / "a.json")
    first.wait(timeout=300)
    assert (first.mode, first.error) == ("subprocess (warm)", None)
    assert Path(first.result).is_file()
    second = launch.start_worker(_request(tmp_path, "b"), CORE_PYTHON, tmp_path / "b.json")
    second.wait(timeout=300)
    assert second.error is None
    assert second.process.pid == first.process.pid  # the same warm process
    assert warm_worker.workers()[CORE_PYTHON].alive
    # a request while it is busy gets a one-shot process instead
    third = launch.start_worker(_request(tmp_path, "c"), CORE_PYTHON, tmp_path / "c.json")
    fourth = launch.start_worker(_request(tmp_path, "d"), CORE_PYTHON, tmp_path / "d.json")
    assert (third.mode, fourth.mode) == ("subprocess (warm)", "subprocess")
    fourth.wait(timeout=300)
    assert fourth.error is None
    # cancelling the warm one ends that process group; the next request starts a fresh worker
    pid = third.process.pid
    third.cancel()
    third.wait(timeout=30)
    assert third.error == "cancelled"
    deadline = time.monotonic() + 10
    while _group_alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _group_alive(pid)
    fifth = launch.start_worker(_request(tmp_path, "e"), CORE_PYTHON, tmp_path / "e.json")
    fifth.wait(timeout=300)
    assert fifth.error is None
    assert fifth.process.pid != pid


def test_an_error_keeps_the_worker_and_a_crash_is_reported(tmp_path):
    bad = launch.start_worker(_request(tmp_path, "x", tmp_path / "missing.wav"), CORE_PYTHON, tmp_path / "x.json")
    bad.wait(timeout=300)
    assert "missing.wav" in bad.error and "crashed" not in bad.error
    good = launch.start_worker(_request(tmp_path, "y"), CORE_PYTHON, tmp_path / "y.json")
    good.wait(timeout=300)
    assert good.error is None
    assert good.process.pid == bad.process.pid
    fake = tmp_path / "fake_python"  # a 'core Python' whose worker reads one request and dies
    fake.write_text('#!/bin/sh\nread line\necho \'{"id": 1, "progress": [0, 1], "stage": "loading model"}\'\n'
                    'echo "boom: out of memory" >&2\nexit 3\n')
    fake.chmod(0o755)
    crashed = launch.start_worker(_request(tmp_path, "z"), str(fake), tmp_path / "z.json")
    crashed.wait(timeout=30)
    assert crashed.mode == "subprocess (warm)"
    assert "exit code 3" in crashed.error and "boom: out of memory" in crashed.error
    assert crashed.progress.stage == "loading model"


def test_the_one_shot_switch(tmp_path, monkeypatch):
    monkeypatch.setenv(launch.ENV_ONESHOT, "1")
    job = launch.start_worker(_request(tmp_path, "o"), CORE_PYTHON, tmp_path / "o.json")
    job.wait(timeout=300)
    assert (job.mode, job.error) == ("subprocess", None)
    assert warm_worker.workers() == {}
