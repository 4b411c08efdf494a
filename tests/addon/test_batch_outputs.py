"""addon/batch_outputs.py (bpy-free): the batch's output folder checked, locked, named, rolled back and resumed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from addon.batch_outputs import (
    LOCK_NAME,
    OutFolderError,
    OutLock,
    Rollback,
    check_out_folder,
    checksums,
    first_free,
    resumable,
    unique_names,
)
from tests.conftest import REPO
from tests.faults import read_only_folder


def test_names_stay_unique_within_a_run_and_beside_earlier_outputs():
    """d1/x, d2/x and x_2 never share a name; with x already in OUT, the run takes x_1, x_3 and x_2."""
    assert unique_names(["x", "x", "x_2"], lambda name: False) == ["x", "x_1", "x_2"]
    assert unique_names(["x", "x", "x_2"], lambda name: name == "x") == ["x_1", "x_3", "x_2"]
    assert unique_names(["a", "b"], lambda name: False) == ["a", "b"]


def test_first_free_keeps_what_is_there(tmp_path):
    """summary.json in OUT makes the next one summary_1.json, unless overwriting."""
    (tmp_path / "summary.json").write_text("mine")
    assert first_free(tmp_path, "summary", ".json").name == "summary_1.json"
    assert first_free(tmp_path, "summary", ".json", overwrite=True).name == "summary.json"


def test_an_unusable_out_folder_is_refused_before_any_work(tmp_path):
    """A file, a folder under a file and a read-only folder each give one line naming OUT."""
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(OutFolderError, match=r"notes\.txt is a file, not a folder"):
        check_out_folder(tmp_path / "notes.txt")
    with pytest.raises(OutFolderError, match=r"notes\.txt/out: .*notes\.txt is a file, not a folder"):
        check_out_folder(tmp_path / "notes.txt" / "out")
    with read_only_folder(tmp_path / "ro") as folder, pytest.raises(OutFolderError, match="is not writable"):
        check_out_folder(folder / "out")
    assert check_out_folder(tmp_path / "new" / "out").is_dir()
    assert list((tmp_path / "new" / "out").iterdir()) == []  # the probe is gone


_HOLD = ("import sys, time; from pathlib import Path; from addon.batch_outputs import OutLock; "
         "lock = OutLock(Path(sys.argv[1])); lock.acquire(); print('held', flush=True); time.sleep(60)")


def test_a_second_batch_into_the_same_out_is_refused(tmp_path):
    """While another process holds OUT, acquiring says who holds it; once that process dies, OUT is free again."""
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(tmp_path)], stdout=subprocess.PIPE, text=True,
                              cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(OutFolderError, match=rf"in use by another batch \(pid {holder.pid} on .*, since "):
            OutLock(tmp_path).acquire()
    finally:
        holder.send_signal(signal.SIGKILL)  # dies without releasing: the system drops its lock
        holder.wait()
        holder.stdout.close()
    lock = OutLock(tmp_path)
    lock.acquire()
    assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == os.getpid()
    lock.release()
    assert list(tmp_path.iterdir()) == []


def test_rollback_removes_exactly_what_the_file_added(tmp_path):
    """Outputs, a temp file and Blender's @ file added after mark() go; what was there and the kept names stay."""
    (tmp_path / "mine.usd").write_text("mine")
    rollback = Rollback(tmp_path, keep={"summary.json"})
    rollback.mark()
    for name in ("a.usd", ".a.4242.tmp.blend@", "summary.json"):
        (tmp_path / name).write_text("new")
    (tmp_path / "a_textures").mkdir()
    assert rollback.undo() == [".a.4242.tmp.blend@", "a.usd", "a_textures"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.usd", "summary.json"]


def test_resume_keeps_only_complete_takes_of_the_same_request(tmp_path):
    """A take is kept when its summary's request matches and its outputs still have their recorded hashes."""
    outputs = {kind: str(tmp_path / f"a.{kind}") for kind in ("usd", "blend")}
    for path in outputs.values():
        Path(path).write_text("take a")
    entry = {"audio": "/x/a.wav", "audio_sha256": "aa", "name": "a", "ok": True, "outputs": outputs,
             "sha256": checksums(outputs)}
    broken = {**entry, "audio_sha256": "bb", "outputs": {"usd": str(tmp_path / "gone.usd")}, "sha256": {"usd": "0"}}
    request = {"rig": "default", "seed": 0}
    (tmp_path / "summary.json").write_text(json.dumps({"request": request, "takes": [entry, broken]}))
    assert list(resumable(tmp_path, request)) == [("/x/a.wav", "aa")]  # path and content: copies are two takes
    assert resumable(tmp_path, {**request, "seed": 1}) == {}
    Path(outputs["blend"]).write_text("changed since")
    assert resumable(tmp_path, request) == {}
