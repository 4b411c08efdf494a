"""sdt_core/worker/protocol.py: the one request type and its JSON, checked field by field; the reply lines."""

from __future__ import annotations

import json

import pytest

from sdt_core.errors import ProtocolError
from sdt_core.inference.template_choice import TemplateChoice
from sdt_core.worker.protocol import (
    Failure,
    GenerateRequest,
    PreviewRequest,
    Progress,
    Result,
    UsdRequest,
    lifted_path,
    parse_reply,
    parse_request,
    read_request,
    reply_line,
    request_line,
    write_request,
)


def test_a_request_survives_its_json_unchanged(tmp_path):
    """Every field, the template choice included, comes back equal from the file and from a serve line."""
    request = GenerateRequest(audio="a.wav", output="take.npz", model="m.safetensors",
                              template=TemplateChoice("blend", row=2, row_b=5, weight=0.25), seed=7,
                              rig={"neck": [0.0, 0.0, 1.5]}, fps=24.0, smoothing=0.3, strength=1.5,
                              arm_mode="proportional")
    assert read_request(write_request(request, tmp_path / "r.json")) == request
    line = json.loads(request_line(request, 4))
    assert line["id"] == 4 and line["template"] == "blend:2:5:0.25"
    assert parse_request({k: v for k, v in line.items() if k != "id"}, "line") == request
    usd = UsdRequest(scene="s.npz", output="o.usd")
    assert read_request(write_request(usd, tmp_path / "u.json")) == usd
    preview = PreviewRequest(take="t.npz", output="t.mp4", audio="a.wav", renderer="warp", source="me.jpg",
                             source_keypoints="me.npz", weights="r.safetensors")
    assert read_request(write_request(preview, tmp_path / "p.json")) == preview


def test_the_template_holds_what_its_spec_carries():
    """A blend weight of a float32 slider is kept to the spec's 6 digits, in-process as on the wire."""
    request = GenerateRequest(audio="a.wav", output="t.npz",
                              template=TemplateChoice("blend", row=0, row_b=1, weight=0.30000001192092896))
    assert request.template.weight == 0.3
    assert parse_request(request.to_json(), "x") == request


def test_request_kinds_and_defaults(tmp_path):
    """No task is a generation; 'generate' and 'write_usd' pick the kind; the defaults match the add-on's."""
    assert parse_request({"audio": "a.wav", "output": "t.npz"}, "r") == GenerateRequest("a.wav", "t.npz")
    assert parse_request({"task": "generate", "audio": "a.wav", "output": "t.npz", "seed": 3}, "r").seed == 3
    assert parse_request({"task": "write_usd", "scene": "s.npz", "output": "o.usd"}, "r") == UsdRequest("s.npz",
                                                                                                       "o.usd")
    assert GenerateRequest("a.wav", "t.npz").template == TemplateChoice("drift")  # sdt generate's default take


@pytest.mark.parametrize(("data", "message"), [
    ({"task": "write_usd", "scene": "s.npz", "output": "o.usd", "fps": 3}, r"unknown key\(s\) \['fps'\]"),
    ({"audio": "a.wav", "output": "t.npz", "colour": 1}, r"unknown key\(s\) \['colour'\]"),
    ({"task": "render", "output": "x"}, "unknown task 'render'"),
    ({"task": "write_usd", "output": "x.usd"}, "'scene' missing"),
    ({"task": "preview", "output": "x.mp4"}, "'take' missing"),
    ({"task": "preview", "take": "t.npz", "output": "x.mp4", "renderer": "oil"}, "'renderer' must be one of"),
    ({"task": "preview", "take": "t.npz", "output": "x.mp4", "source": None}, "'source' must be a string"),
    ({"output": "t.npz"}, "'audio' missing"),
    ({"audio": "", "output": "t.npz"}, "'audio' must be a non-empty string"),
    ({"audio": "a.wav", "output": 3}, "'output' must be a non-empty string, got 3"),
    ({"audio": "a.wav", "output": "t.npz", "template": "row:x"}, "'template': bad template spec 'row:x'"),
    ({"audio": "a.wav", "output": "t.npz", "seed": "7"}, "'seed' must be an integer or null, got '7'"),
    ({"audio": "a.wav", "output": "t.npz", "seed": True}, "'seed' must be an integer or null"),
    ({"audio": "a.wav", "output": "t.npz", "rig": [1, 2]}, "'rig' must be an object"),
    ({"audio": "a.wav", "output": "t.npz", "fps": "24"}, "'fps' must be a finite number, got '24'"),
    ({"audio": "a.wav", "output": "t.npz", "fps": -1}, "'fps' must be 0 .* or positive, got -1"),
    ({"audio": "a.wav", "output": "t.npz", "strength": float("nan")}, "'strength' must be a finite number"),
    ({"audio": "a.wav", "output": "t.npz", "arm_mode": "ik"}, "'arm_mode' must be one of auto, positions, "
                                                             "proportional, got 'ik'"),
    (["audio"], "expected a JSON object, got list"),
])
def test_a_bad_request_names_where_it_came_from_and_the_field(data, message):
    """Each problem is one ProtocolError naming the request and the field, with what it holds."""
    with pytest.raises(ProtocolError, match=message) as error:
        parse_request(data, "request 9")
    assert str(error.value).startswith("bad worker request request 9: ")


def test_an_unreadable_request_file_is_named(tmp_path):
    (tmp_path / "r.json").write_text("{not json")
    with pytest.raises(ProtocolError, match=r"cannot read worker request .*r\.json"):
        read_request(tmp_path / "r.json")


def test_the_lifted_file_sits_beside_the_take():
    """One rule for the lifted tracks' name; a request without a rig has none."""
    assert lifted_path("/w/take.npz").as_posix() == "/w/take.lifted.npz"
    assert GenerateRequest("a.wav", "/w/take.npz", rig={}).lifted == lifted_path("/w/take.npz")
    assert GenerateRequest("a.wav", "/w/take.npz").lifted is None


def test_reply_lines_round_trip():
    """Progress, result and error lines parse back to their replies, with the request id when tagged."""
    for reply in (Progress("generating", 3, 9), Result("/w/take.npz"), Failure("no such file")):
        assert parse_reply(reply_line(reply, 5)) == (5, reply)
        assert parse_reply(reply_line(reply)) == (None, reply)
    assert json.loads(reply_line(Progress("lifting", 0, 1))) == {"stage": "lifting", "progress": [0, 1]}
    assert parse_reply('{"progress": "half"}') is None  # not a reply: ignored
    assert parse_reply("[1, 2]") is None
    with pytest.raises(ValueError, match="Expecting value"):
        parse_reply("Traceback (most recent call last):")  # a stray print: the reader keeps it for a crash report
    assert Progress("generating", 3, 4).fraction == 0.75 and Progress(total=0).fraction == 0.0
