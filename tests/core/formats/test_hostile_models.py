"""Model files that lie: every one gives one clear line naming the file, before anything is allocated.

Each case starts from the shipped default model (2.3 MB) and changes its safetensors header, its stored config
or its weights the way a damaged or hostile file would (issue 10, "memory bombs" and "tracebacks" rows).
"""

from __future__ import annotations

import json
import re

import pytest

from sdt_core.cli.commands import main
from sdt_core.data import DEFAULT_MODEL
from sdt_core.errors import CheckpointError
from sdt_core.formats.checkpoint import load_model, read_header
from sdt_core.numpy_engine import model as numpy_model


def _split(raw: bytes) -> tuple[dict, bytes]:
    n = int.from_bytes(raw[:8], "little")
    return json.loads(raw[8:8 + n]), raw[8 + n:]


def _join(header: dict | list | bytes, data: bytes) -> bytes:
    text = header if isinstance(header, bytes) else json.dumps(header).encode()
    return len(text).to_bytes(8, "little") + text + data


def _config_change(change):
    def mutate(header: dict, data: bytes) -> bytes:
        config = json.loads(header["__metadata__"]["config"])
        change(config)
        header["__metadata__"]["config"] = json.dumps(config)
        return _join(header, data)
    return mutate


def _set(section: str | None, key: str, value):
    def change(config: dict) -> None:
        (config[section] if section else config)[key] = value
    return _config_change(change)


def _header_change(change):
    def mutate(header: dict, data: bytes) -> bytes:
        change(header)
        return _join(header, data)
    return mutate


def _first_tensor(header: dict) -> dict:
    return header["generator.audio_encoder.layers.0.conv.weight"]


def _nan_weights(header: dict, data: bytes) -> bytes:
    begin = _first_tensor(header)["data_offsets"][0]
    nan = bytes.fromhex("0000c07f")  # float32 NaN, little-endian
    return _join(header, data[:begin] + nan + data[begin + 4:])


CASES = {
    # the header's structure
    "header is a list": (lambda h, d: _join([1, 2, 3], d), "header is a JSON list, not an object"),
    "__metadata__ is a string": (_header_change(lambda h: h.update(__metadata__="x")),
                                 "__metadata__ must map names to strings"),
    "format_version one": (_header_change(lambda h: h["__metadata__"].update(format_version="one")),
                           "format_version 'one' is not a number"),
    "no dtype": (_header_change(lambda h: _first_tensor(h).pop("dtype")), "has no known dtype"),
    "shape not a list": (_header_change(lambda h: _first_tensor(h).update(shape="64x1x3x3")), "no valid shape"),
    "offsets do not match the shape": (_header_change(lambda h: _first_tensor(h).update(shape=[64, 1, 3, 4])),
                                       r"of shape \(64, 1, 3, 4\) needs 3072 bytes, its offsets give \d+"),
    "deep nesting": (lambda h, d: _join(b'{"a":' + b"[" * 200_000 + b"]" * 200_000 + b"}", d),
                     "nested too deeply"),
    "half truncated": (lambda h, d: _join(h, d[:len(d) // 2]), "is truncated"),
    "F32 weights relabelled I32": (_header_change(lambda h: _first_tensor(h).update(dtype="I32")),
                                   "wrong kind of number; it must be floating-point"),
    # the stored config: types, enums, ranges
    "config is a list": (_header_change(lambda h: h["__metadata__"].update(config="[]")), "must be a mapping"),
    "config nested too deeply": (_header_change(lambda h: h["__metadata__"].update(config="[" * 100_000)),
                                 "nested too deeply"),
    "template_kind zzz": (_set(None, "template_kind", "zzz"), "'template_kind' must be one of 'none', 'bp', 'vae'"),
    "sample_rate 0": (_set("audio", "sample_rate", 0), "'audio.sample_rate' must be between 4000 and 96000"),
    "channels as text": (_set("generator", "channels", "256"), "'generator.channels' must be an integer"),
    "norm unknown": (_set("generator", "norm", "ln"), "'generator.norm' must be one of 'in', 'bn'"),
    "generator a list": (_set(None, "generator", [1]), "section 'generator' must be a mapping"),
    "leaky_slope nan": (_set("generator", "leaky_slope", float("nan")), "must be finite"),
    "speaker unusable": (_set(None, "speaker", {"mean": [1.0]}), "'speaker' is not usable speaker statistics"),
    "num_templates 1e9": (_set(None, "num_templates", 1e9), "'num_templates' must be an integer"),
    # sizes bounded by the tensors in the file, before the model is built (14.4 GB and 128 GB before)
    "channels 60000": (_set("generator", "channels", 60000), "'generator.channels' must be between 4 and 4096"),
    "channels 4096": (_set("generator", "channels", 4096),
                      r"layers.0.conv.weight is \(16, 1, 3, 3\), config expects \(1024, 1, 3, 3\)"),
    "num_templates 1e9 as an integer": (_set(None, "num_templates", 1_000_000_000),
                                        "'num_templates' must be between 0 and 100000000"),
    "num_templates 50_000_000": (_set(None, "num_templates", 50_000_000),
                                 r"templates.table is \(\d+, 32\), config expects \(50000000, 32\)"),
    "template_frames 64": (_set(None, "template_frames", 64), r"config expects \(\d+, 32, 64\)"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_lying_model_file_gives_one_clear_line(tmp_path, capsys, case):
    """load_model and `sdt info` refuse the file with one line that names it and the problem (exit 2); the
    numpy engine's own reader (Blender without torch) refuses it too, naming the file."""
    mutate, message = CASES[case]
    header, data = _split(DEFAULT_MODEL.read_bytes())
    path = tmp_path / "lying.safetensors"
    path.write_bytes(mutate(header, data))
    with pytest.raises(CheckpointError, match=message):
        load_model(path)
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "Traceback" not in err
    with pytest.raises(CheckpointError, match=re.escape(str(path))):
        numpy_model.load_model(path)


def test_non_finite_weights_are_refused(tmp_path):
    """A NaN in a weight passes the header checks (`sdt info` describes the file) but loading it is refused."""
    header, data = _split(DEFAULT_MODEL.read_bytes())
    path = tmp_path / "nan.safetensors"
    path.write_bytes(_nan_weights(header, data))
    assert read_header(path).config == read_header(DEFAULT_MODEL).config
    with pytest.raises(CheckpointError, match=r"layers.0.conv.weight holds 1 non-finite values.*damaged"):
        load_model(path)
    with pytest.raises(CheckpointError, match=r"layers.0.conv.weight holds 1 non-finite values.*damaged"):
        numpy_model.load_model(path)
