"""The warm worker's answers to bad request lines: labelled by what is wrong, and never a huge echo."""

from __future__ import annotations

import json

import pytest

from sdt_core.worker import serve

HUGE = "a" * 50_000_000  # a 50 MB path


@pytest.mark.parametrize(("line", "message"), [
    ("this is not json", "bad request line: not JSON"),
    (json.dumps({"id": 1, "audio": 5, "output": "t.npz"}), "'audio' must be a non-empty string, got 5"),
    (json.dumps({"id": 2, "audio": "a.wav", "output": "t.npz", "fps": "fast"}), "'fps' must be a finite number"),
    (json.dumps({"id": 3, "audio": HUGE, "output": "t.npz"}), "'audio' is 50000000 characters long; a path has at "
                                                              "most 4096"),
    (json.dumps({"id": 4, HUGE: 1, "audio": "a.wav", "output": "t.npz"}), "unknown key(s) ['aaaa"),
    (json.dumps({"id": "x", "audio": "a.wav", "output": "t.npz"}), "bad request line: 'id' must be an integer"),
])
def test_a_bad_request_line_gets_a_short_answer_that_names_the_problem(capsys, line, message):
    """Each line gets one error reply (with its id when it has one) under 2.1 kB, and the worker keeps serving."""
    assert serve.serve([line]) == 0
    (reply,) = [json.loads(out) for out in capsys.readouterr().out.splitlines()]
    assert message in reply["error"], reply["error"]
    assert len(reply["error"]) < 2100
    if '"id": 1' in line:
        assert reply["id"] == 1 and "bad request line" not in reply["error"]
