"""`sdt preview`: H.264 + AAC mp4 files with the take's speech in sync, side by side, and clear errors."""

from __future__ import annotations

import json
import shutil

import av
import numpy as np
import pytest
import soundfile as sf

from sdt_core.cli.commands import main
from sdt_core.formats.take_file import load_take
from tests.core.render.conftest import ARCTIC


def _streams(path):
    """(video facts, audio facts) of an mp4, read back with PyAV; the audio's decoded samples too."""
    with av.open(str(path)) as f:
        video, audio = f.streams.video[0], f.streams.audio[0]
        facts = {"codec": video.codec_context.name, "pix_fmt": video.codec_context.pix_fmt,
                 "size": (video.height, video.width), "rate": video.average_rate,
                 "frames": sum(1 for _ in f.decode(video=0))}
        f.seek(0)
        decoded = np.concatenate([frame.to_ndarray()[0] for frame in f.decode(audio=0)])
        sound = {"codec": audio.codec_context.name, "rate": audio.rate, "layout": audio.layout.name,
                 "seconds": float(audio.duration * audio.time_base)}
    return facts, sound, decoded


def _no_partial_files(folder):
    return [p.name for p in folder.iterdir() if p.name.startswith(".")] == []


def test_preview_muxes_the_takes_own_speech_in_sync(takes, tmp_path, capsys):
    """Found by name and hash beside the take: 60 frames at 15 fps, AAC as long as the frames, the speech itself
    (its loudness envelope, frame by frame, with no offset), faststart."""
    take = load_take(takes["talk"])
    out = tmp_path / "p.mp4"
    assert main(["preview", str(takes["talk"]), "-o", str(out), "-q"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["audio"].endswith("talk.wav") and summary["frames"] == take.num_frames == 60
    video, sound, decoded = _streams(out)
    assert video == {"codec": "h264", "pix_fmt": "yuv420p", "size": (720, 1280), "rate": 15, "frames": 60}
    assert sound == {"codec": "aac", "rate": 16000, "layout": "mono", "seconds": pytest.approx(4.0, abs=1e-3)}
    assert len(decoded) / 16000 == pytest.approx(4.0, abs=2 * 1024 / 16000)  # whole AAC frames
    speech, rate = sf.read(ARCTIC, dtype="float32")
    hop = rate // 15
    env = [np.sqrt(np.mean(np.square(x[: 60 * hop].reshape(60, hop)), axis=1)) for x in (speech, decoded)]
    shifts = [np.corrcoef(env[0][2:-2], np.roll(env[1], k)[2:-2])[0, 1] for k in (-1, 0, 1)]
    assert max(shifts) > 0.9 and int(np.argmax(shifts)) == 1  # the best match is no shift at all
    head = out.read_bytes()[:64]
    assert b"moov" in head and b"mdat" not in head  # faststart: the index comes first
    assert _no_partial_files(tmp_path)


def test_side_by_side_labels_each_template(takes, tmp_path, capsys):
    """Two takes of one speech: one video of two 640-wide panels, each with its label box in the corner."""
    out = tmp_path / "sbs.mp4"
    assert main(["preview", str(takes["a"]), "--side-by-side", str(takes["b"]), "-o", str(out), "-q"]) == 0
    video, sound, _ = _streams(out)
    assert video["size"] == (720, 1280) and video["frames"] == 15
    assert sound["rate"] == 44100 and sound["seconds"] == pytest.approx(1.0, abs=1e-3)
    with av.open(str(out)) as f:
        first = next(f.decode(video=0)).to_ndarray(format="rgb24").astype(int)
    for left in (0, 640):  # the box's light grey margin, then the white canvas beside it
        assert np.abs(first[1:3, left + 1 : left + 60] - 235).mean() < 6
        assert np.abs(first[1:3, left + 400 : left + 600] - 255).mean() < 6


def test_bad_inputs_fail_clearly_and_write_nothing(takes, tmp_path, capsys):
    """No audio beside the take, speech of another take, an unreadable audio file: exit 2, no video, no temp."""
    lonely = tmp_path / "lonely.take.npz"
    shutil.copy(takes["a"], lonely)
    out = tmp_path / "p.mp4"
    assert main(["preview", str(lonely), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert "lonely.take.npz" in err and "'short.ogg'" in err and "--audio" in err
    (tmp_path / "short.ogg").write_bytes(b"not audio at all")  # the right name, other bytes
    assert main(["preview", str(lonely), "-o", str(out), "-q"]) == 2
    assert "SHA-256 differs" in capsys.readouterr().err
    assert main(["preview", str(lonely), "-o", str(out), "-q", "--audio", str(tmp_path / "short.ogg")]) == 2
    assert "not a readable audio file" in capsys.readouterr().err
    assert main(["preview", str(takes["a"]), "--side-by-side", str(takes["talk"]), "-o", str(out), "-q"]) == 2
    assert "other speech" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lonely.take.npz", "short.ogg"]


def test_no_audio_writes_a_silent_video(takes, tmp_path, capsys):
    """--no-audio: the same frames, no audio stream."""
    out = tmp_path / "silent.mp4"
    assert main(["preview", str(takes["b"]), "--no-audio", "-o", str(out), "-q"]) == 0
    with av.open(str(out)) as f:
        assert len(f.streams.audio) == 0 and f.streams.video[0].frames == 15
