"""The `sdt` command line, run in-process on real speech files."""

import json
import subprocess
import sys

import numpy as np
import pytest

from sdt_core.cli.commands import main
from sdt_core.data import DEMO_SPEECH
from sdt_core.formats.take_file import load_take
from tests.conftest import REFERENCE, SPEECH

OGG = SPEECH / "rhubarb" / "en_male_electricity.ogg"  # 1.07 s, Vorbis, 44.1 kHz


def _generate(capsys, *args) -> dict:
    assert main(["generate", *map(str, args), "-q"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_generate_writes_a_documented_take(tmp_path, capsys, reference_model_file):
    """generate writes (F, 121, 2) pixel keypoints with fps, layout, template, model id and audio hash."""
    out = tmp_path / "take.npz"
    summary = _generate(capsys, DEMO_SPEECH, "-m", reference_model_file, "-o", out, "-s", "5")
    take = load_take(out)
    assert take.keypoints.shape == (180, 121, 2) and summary["frames"] == 180
    assert take.fps == 15.0 and take.layout == "sdt-121" and take.template.shape == (32,)
    assert take.template_info["seed"] == 5 and take.template_info["spec"] == "drift"  # the default take
    assert take.template_info["rows"][0] in range(8) and len(take.template_info["rows"]) >= 3
    assert take.audio_sha256 == "8887f749dd6706cad6409f3e1f62656de824bb2b13649c57c9a9e3b085f50724"
    assert take.model_id.startswith("sdt_bp_random-")
    # pixels at the reference's scale: shoulders ~316 px apart on average, neck at the origin
    width = np.linalg.norm(take.keypoints[:, 1] - take.keypoints[:, 4], axis=-1).mean()
    assert 150 < width < 600


def test_same_seed_same_take_other_template_other_take(tmp_path, capsys, reference_model_file):
    """The same audio, model and seed reproduce a take exactly; another template gives another take."""
    paths = [tmp_path / f"{name}.npz" for name in ("a", "b", "c", "d")]
    _generate(capsys, OGG, "-m", reference_model_file, "-o", paths[0], "-s", "3")
    _generate(capsys, OGG, "-m", reference_model_file, "-o", paths[1], "-s", "3")
    _generate(capsys, OGG, "-m", reference_model_file, "-o", paths[2], "-t", "row:1")
    _generate(capsys, OGG, "-m", reference_model_file, "-o", paths[3], "-t", "blend:1:5:0.5")
    a, b, c, d = (load_take(p).keypoints for p in paths)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (15, 121, 2)  # 47023 samples at 44.1 kHz = 1.066 s: 15 whole frames
    assert np.abs(c - d).mean() > 1.0


def test_json_format_carries_the_same_take(tmp_path, capsys, reference_model_file):
    """--format json writes the same keypoints (to 1e-3 px) and metadata as npz."""
    speech = SPEECH / "arctic" / "arctic_a0007.wav"
    _generate(capsys, speech, "-m", reference_model_file, "-o", tmp_path / "t.npz", "-s", "1")
    _generate(capsys, speech, "-m", reference_model_file, "-o", tmp_path / "t.json", "--format", "json", "-s", "1")
    a, b = load_take(tmp_path / "t.npz"), load_take(tmp_path / "t.json")
    np.testing.assert_allclose(a.keypoints, b.keypoints, atol=1e-3)
    assert a.template_info == b.template_info and a.audio_sha256 == b.audio_sha256
    doc = json.loads((tmp_path / "t.json").read_text())
    assert doc["format"] == "sdt-take" and doc["frames"] == 60 and len(doc["keypoints"][0]) == 121


@pytest.mark.parametrize(("content", "message"), [
    (b"", "not a readable audio file"),
    (b"hello, this is text", "not a readable audio file"),
])
def test_bad_audio_fails_with_a_clear_message(tmp_path, capsys, reference_model_file, content, message):
    """Unreadable audio exits with status 2 and a message naming the file, writing no take."""
    bad = tmp_path / "bad.wav"
    bad.write_bytes(content)
    assert main(["generate", str(bad), "-m", str(reference_model_file), "-o", str(tmp_path / "t.npz"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "bad.wav" in err and message in err
    assert not (tmp_path / "t.npz").exists()


def test_missing_model_and_bad_template_fail_clearly(tmp_path, capsys, reference_model_file):
    """A missing model file and an out-of-range template row exit with status 2 and say why."""
    assert main(["generate", str(OGG), "-m", str(tmp_path / "none.safetensors"), "-q"]) == 2
    assert "model file not found" in capsys.readouterr().err
    assert main(["generate", str(OGG), "-m", str(reference_model_file), "-t", "row:99", "-q"]) == 2
    assert "row 99 is out of range" in capsys.readouterr().err


def test_info_and_import_reference(tmp_path, capsys):
    """import-reference converts the reference checkpoints; info describes both the .pth and our file."""
    out = tmp_path / "ref.safetensors"
    assert main(["import-reference", str(REFERENCE / "sdt_bp_random.pth"), "--vae",
                 str(REFERENCE / "pose2pose_random.pth"), "--speaker", "oliver", "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["templates"] == 8 and info["speaker"] == "oliver" and info["pose_decoder"] is True
    assert main(["info", str(REFERENCE / "sdt_bp_random.pth"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["template_kind"] == "bp"


def test_console_script_runs_as_a_module():
    """`python -m sdt_core --help` works (the same entry point as the `sdt` script)."""
    result = subprocess.run([sys.executable, "-m", "sdt_core", "--help"], capture_output=True, text=True, check=True)
    assert "generate" in result.stdout and "import-reference" in result.stdout


def test_preview_draws_every_frame(tmp_path, capsys, reference_model_file):
    """preview writes an mp4 with one frame per take frame at the take's rate, with the skeleton drawn."""
    import cv2

    take_path = tmp_path / "t.npz"
    _generate(capsys, OGG, "-m", reference_model_file, "-o", take_path, "-s", "2")
    assert main(["preview", str(take_path), "-o", str(tmp_path / "t.mp4"), "--audio", str(OGG), "-q"]) == 0
    video = cv2.VideoCapture(str(tmp_path / "t.mp4"))
    assert video.get(cv2.CAP_PROP_FRAME_COUNT) == 15 and video.get(cv2.CAP_PROP_FPS) == 15
    ok, frame = video.read()
    assert ok and frame.shape == (720, 1280, 3)
    green = (frame[..., 1] > 150) & (frame[..., 0] < 80) & (frame[..., 2] < 80)
    assert green.sum() > 500  # the body lines
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_demo_writes_every_promised_file(tmp_path, capsys):
    """demo turns the bundled speech into a take (.npz, .json) and a preview video and says where they are."""
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("take_npz", "take_json", "preview_video"):
        assert (tmp_path / "demo" / summary[key].split("/")[-1]).stat().st_size > 0
    assert summary["frames"] == 180 and load_take(summary["take_npz"]).num_frames == 180
