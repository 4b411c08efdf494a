"""``python -m sdt_core worker --serve``: one warm process answers many requests, by id, and survives bad ones."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import av
import numpy as np

from sdt_core.formats.take_file import load_take
from tests.conftest import REPO
from tests.conftest import SPEECH as SPEECH_DIR

SPEECH = SPEECH_DIR / "arctic" / "arctic_a0007.wav"


def _serve(lines: list[dict | str], *extra: str) -> tuple[list[dict], subprocess.CompletedProcess]:
    text = "".join((line if isinstance(line, str) else json.dumps(line)) + "\n" for line in lines)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run([sys.executable, "-m", "sdt_core", "worker", "--serve", *extra], input=text,
                          capture_output=True, text=True, timeout=300, env=env, cwd=str(REPO))
    return [json.loads(line) for line in proc.stdout.splitlines() if line.strip()], proc


def test_one_process_answers_several_requests_and_survives_bad_ones(tmp_path):
    requests = [
        {"id": 1, "audio": str(SPEECH), "output": str(tmp_path / "a.npz"), "template": "row:3"},
        {"id": 2, "audio": str(tmp_path / "missing.wav"), "output": str(tmp_path / "b.npz")},
        "this is not json",
        {"id": 4, "task": "write_usd", "output": str(tmp_path / "x.usda")},  # 'scene' missing
        {"id": 5, "audio": str(SPEECH), "output": str(tmp_path / "c.npz"), "template": "row:3"},
        {"id": 6, "task": "preview", "take": str(tmp_path / "a.npz"), "output": str(tmp_path / "a.mp4"),
         "audio": str(SPEECH)},
    ]
    replies, proc = _serve(requests)
    assert proc.returncode == 0, proc.stderr
    ends = {r.get("id"): r for r in replies if "result" in r or "error" in r}
    assert ends[1]["result"] == str(tmp_path / "a.npz")
    assert "missing.wav" in ends[2]["error"]
    assert "bad request line" in ends[None]["error"]
    assert "'scene'" in ends[4]["error"]
    assert ends[5]["result"] == str(tmp_path / "c.npz")
    progress = [r for r in replies if "progress" in r]
    assert ends[6]["result"] == str(tmp_path / "a.mp4")  # the take's 2-D preview with its speech
    with av.open(str(tmp_path / "a.mp4")) as video:
        assert video.streams.video[0].frames == 60 and video.streams.audio[0].codec_context.name == "aac"
    assert {r["id"] for r in progress} == {1, 2, 5, 6}  # progress lines carry their request's id
    assert all(r["stage"] for r in progress)
    a, c = load_take(tmp_path / "a.npz"), load_take(tmp_path / "c.npz")
    np.testing.assert_array_equal(a.keypoints, c.keypoints)  # the same request twice gives the same take


def test_usage_errors():
    replies, proc = _serve([], "--idle-exit", "soon")
    assert proc.returncode == 2
    assert "usage" in replies[0]["error"]
