"""What the `sdt` commands write: never over one of their inputs, never half a file, and a clear line when they
cannot (a read-only folder, a full disk, a folder that is a file)."""

from __future__ import annotations

import hashlib
import shutil

import pytest

from sdt_core.cli.commands import main
from sdt_core.data import DEFAULT_MODEL
from tests.conftest import REFERENCE, SPEECH
from tests.faults import full_disk, read_only_folder

OGG = SPEECH / "rhubarb" / "en_male_electricity.ogg"  # 1.07 s: a 15-frame take of ~13 kB


def _digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _inputs(tmp_path):
    talk = shutil.copy(OGG, tmp_path / "talk.ogg")
    model = shutil.copy(DEFAULT_MODEL, tmp_path / "model.safetensors")
    ref = shutil.copy(REFERENCE / "sdt_bp_random.pth", tmp_path / "ref.pth")
    return {"talk": talk, "model": model, "ref": ref}


SAME_AS_INPUT = {
    "generate over its audio": (["generate", "{talk}", "-m", "{model}", "-o", "{talk}"], "talk"),
    "generate over its model": (["generate", "{talk}", "-m", "{model}", "-o", "{model}"], "model"),
    "generate over its audio by another path": (["generate", "{talk}", "-m", "{model}", "-o", "{dir}/x/../talk.ogg"],
                                                "talk"),
    "import-reference over its checkpoint": (["import-reference", "{ref}", "-o", "{ref}"], "ref"),
    "import-reference over its VAE": (["import-reference", "{ref}", "--vae", "{model}", "-o", "{model}"], "model"),
    "preview over its take": (["preview", "{model}", "-o", "{model}"], "model"),
}


@pytest.mark.parametrize("case", list(SAME_AS_INPUT))
def test_an_output_that_is_an_input_is_refused(tmp_path, capsys, case):
    """The command exits 2 saying which input it would have replaced; every input is byte for byte unchanged."""
    args, victim = SAME_AS_INPUT[case]
    files = _inputs(tmp_path)
    (tmp_path / "x").mkdir()
    before = {name: _digest(path) for name, path in files.items()}
    argv = [a.format(dir=tmp_path, **files) for a in args]
    assert main([*argv, "-q"] if argv[0] != "import-reference" else argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"is the input file {files[victim]}" in err
    assert {name: _digest(path) for name, path in files.items()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.safetensors", "ref.pth", "talk.ogg", "x"]


WRITES = {
    "generate": ["generate", str(OGG), "-m", str(DEFAULT_MODEL), "-q", "-o"],
    "import-reference": ["import-reference", str(REFERENCE / "sdt_bp_random.pth"), "-o"],
}
OUT_NAME = {"generate": "take.npz", "import-reference": "ref.safetensors"}


@pytest.mark.parametrize("command", list(WRITES))
def test_a_read_only_folder_is_reported_before_any_work(tmp_path, capsys, command):
    """A read-only output folder gives one line naming the target; nothing appears in it."""
    with read_only_folder(tmp_path / "ro") as folder:
        target = folder / OUT_NAME[command]
        assert main([*WRITES[command], str(target)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"cannot write {target}" in err
        assert list(folder.iterdir()) == []


@pytest.mark.parametrize("command", list(WRITES))
def test_an_output_under_a_regular_file_is_reported(tmp_path, capsys, command):
    """`-o notes.txt/take.npz` names the file in the way and leaves it as it was."""
    (tmp_path / "notes.txt").write_text("mine")
    target = tmp_path / "notes.txt" / OUT_NAME[command]
    assert main([*WRITES[command], str(target)]) == 2
    assert f"{tmp_path / 'notes.txt'} is a file, not a folder" in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("command", list(WRITES))
def test_a_full_disk_leaves_nothing_half_written(tmp_path, capsys, command):
    """On a disk with 8 KiB free the write fails with one line; no temp file or partial output stays."""
    with full_disk(tmp_path / "full") as folder:
        target = folder / OUT_NAME[command]
        assert main([*WRITES[command], str(target)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"cannot write {target}: No space left on device" in err
        assert list(folder.iterdir()) == []
