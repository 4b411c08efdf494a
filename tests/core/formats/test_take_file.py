"""Take files that are damaged or hostile: one clear line each, bounded before anything is allocated.

Each case starts from a real take (the shipped model on real speech) and breaks it the way issue 10's probe did:
empty, truncated, missing fields, NaN or inf keypoints, fps 1e9, no frames, a zip bomb, a header that lies.
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from sdt_core.cli.commands import main
from sdt_core.data import DEFAULT_MODEL
from sdt_core.errors import TakeError
from sdt_core.formats import take_file
from sdt_core.formats.checkpoint import load_model
from sdt_core.formats.take_file import load_take, save_take
from sdt_core.inference.generate_file import generate_take
from sdt_core.render.skeleton_video import render_video
from tests.conftest import SPEECH


@pytest.fixture(scope="module")
def real_take():
    """The default model's take of 1.07 s of real speech: 15 frames."""
    return generate_take(load_model(DEFAULT_MODEL), SPEECH / "rhubarb" / "en_male_electricity.ogg", seed=4)


def _members(take) -> dict[str, np.ndarray]:
    """The arrays save_take stores in an .npz, to change one and write them again."""
    arrays = {k: np.asarray(v) for k, v in take._fields().items()}
    arrays.update(keypoints=take.keypoints, template=take.template,
                  template_info=np.asarray(json.dumps(take.template_info)))
    return arrays


def _npz(change):
    def write(take, path):
        arrays = _members(take)
        change(arrays)
        np.savez_compressed(path, **arrays)
    return write


def _keypoints(value):
    return _npz(lambda a: a.update(keypoints=value(a["keypoints"])))


def _nan(kp):
    kp = kp.copy()
    kp[3, 40, 1] = np.nan
    return kp


def _inf(kp):
    kp = kp.copy()
    kp[0, 0, 0] = np.inf
    return kp


def _bytes(make):
    def write(take, path):
        save_take(take, path)
        path.write_bytes(make(path.read_bytes()))
    return write


def _lying_header(take, path):
    """keypoints.npy declares 10^8 frames but holds 15: numpy would reserve 97 GB before finding out."""
    arrays = _members(take)
    np.savez(path, **{k: v for k, v in arrays.items() if k != "keypoints"})
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f4", "fortran_order": False,
                                                  "shape": (10**8, 121, 2)})
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("keypoints.npy", header.getvalue() + arrays["keypoints"].tobytes())


def _json(change):
    def write(take, path):
        save_take(take, path.with_suffix(".json"))
        doc = json.loads(path.with_suffix(".json").read_text())
        path.with_suffix(".json").write_text(json.dumps(change(doc)))
    return write


def _json_bytes(data: bytes):
    def write(take, path):
        path.with_suffix(".json").write_bytes(data)
    return write


def _huge_json(take, path):
    with path.with_suffix(".json").open("wb") as f:  # sparse: costs no disk
        f.truncate(take_file.MAX_JSON_BYTES + 1)


CASES = {
    "empty": (_bytes(lambda raw: b""), "is empty, not a take file"),
    "half truncated": (_bytes(lambda raw: raw[:len(raw) // 2]), "cannot read take file"),
    "not a zip": (_bytes(lambda raw: b"hello, this is text"), "cannot read take file"),
    "no fps": (_npz(lambda a: a.pop("fps")), "the take file lacks fps"),
    "no keypoints": (_npz(lambda a: a.pop("keypoints")), "the take file lacks keypoints"),
    "NaN keypoints": (_keypoints(_nan), r"keypoints hold 1 non-finite values .*index \(3, 40, 1\)"),
    "inf keypoints": (_keypoints(_inf), "keypoints hold 1 non-finite values"),
    "no frames": (_keypoints(lambda kp: kp[:0]), "a take has 1 to 432000 frames, this one 0"),
    "120 points": (_keypoints(lambda kp: kp[:, :120]), r"must be \(frames, 121, 2\)"),
    "text keypoints": (_keypoints(lambda kp: np.full(kp.shape, "x")), "keypoints are not an array of numbers"),
    "fps 1e9": (_npz(lambda a: a.update(fps=np.asarray(1e9))), "fps must be finite, above 0 and at most 240"),
    "fps 0": (_npz(lambda a: a.update(fps=np.asarray(0.0))), "fps must be finite, above 0"),
    "fps as text": (_npz(lambda a: a.update(fps=np.asarray("15"))), "fps must be a number"),
    "duration NaN": (_npz(lambda a: a.update(duration=np.asarray(np.nan))), "duration must be finite"),
    "not a take": (_npz(lambda a: a.update(format=np.asarray("zip"))), "is not a take file"),
    "version 2": (_npz(lambda a: a.update(format_version=np.asarray(2))), "take format version 2 is not 1"),
    "template_info not JSON": (_npz(lambda a: a.update(template_info=np.asarray("{"))),
                               "template_info is not JSON text"),
    "pickled object": (_npz(lambda a: a.update(model_id=np.asarray([{"x": 1}], dtype=object))),
                       "holds Python objects"),
    "zip bomb": (_keypoints(lambda kp: np.zeros((100_000, 121, 2), np.float32)),
                 r"would unpack to 96.8 MB from a 0.1 MB file \(more than 16x\)"),
    "lying npy header": (_lying_header, r"keypoints member \(float32, shape \(100000000, 121, 2\)\) is out of bounds"),
    "JSON list": (_json_bytes(b"[1, 2]"), r"is not a take file \(a JSON list, not an object\)"),
    "JSON nested too deeply": (_json_bytes(b"[" * 100_000), "nested too deeply"),
    "JSON too large": (_huge_json, "more than a JSON take may hold"),
    "JSON ragged keypoints": (_json(lambda d: {**d, "keypoints": [[1, 2], [3]]}), "not an array of numbers"),
    "JSON without units": (_json(lambda d: {k: v for k, v in d.items() if k != "units"}), "lacks units"),
    "JSON template_info a list": (_json(lambda d: {**d, "template_info": [1]}), "template_info must be a mapping"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_take_file_gives_one_clear_line(tmp_path, capsys, real_take, case):
    """load_take refuses it naming the file; `sdt preview` exits 2 with that one line and writes nothing."""
    write, message = CASES[case]
    write(real_take, tmp_path / "bad.npz")
    path = next(tmp_path.iterdir())
    with pytest.raises(TakeError, match=message) as caught:
        load_take(path)
    assert str(path) in str(caught.value)
    assert main(["preview", str(path), "-o", str(tmp_path / "bad.mp4"), "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_a_real_take_round_trips_in_both_formats(tmp_path, real_take):
    """What save_take writes, load_take reads back with every field (JSON to 1e-3 px)."""
    for name in ("t.npz", "t.json"):
        back = load_take(save_take(real_take, tmp_path / name))
        np.testing.assert_allclose(back.keypoints, real_take.keypoints, atol=1e-3)
        assert (back.fps, back.template_info, back.model_id) == (real_take.fps, real_take.template_info,
                                                                 real_take.model_id)


def test_an_interrupted_preview_leaves_no_partial_video(tmp_path, real_take):
    """Ctrl-C while drawing removes the partial mp4 and leaves no video at the target."""
    def interrupt(done, _total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        render_video(real_take, tmp_path / "t.mp4", progress=interrupt)
    assert list(tmp_path.iterdir()) == []
