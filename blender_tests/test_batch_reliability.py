"""The batch keeps what the user has and answers every fault clearly (issue 10), in both Blenders, as a user runs
it: never replacing what is in OUT, one batch per OUT, SIGINT/SIGTERM rolled back, one file's failure its own,
and one line (exit 2) for an OUT, rig, scene, map or model it cannot use. docs/reliability.md lists the rows."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import bpy
from helpers import FIXTURES, REPO, BlenderTestCase, tmpfs
from test_batch import batch_command, run_batch

from addon.batch_outputs import LOCK_NAME, OutLock
from rigs.default_character import BLEND

OGG = FIXTURES / "speech" / "rhubarb" / "en_male_electricity.ogg"  # 1.07 s: the quickest real take


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class _Folders(BlenderTestCase):
    def setUp(self) -> None:
        super().setUp()
        self.tmp = Path(tempfile.mkdtemp(prefix="sdt_batch_reliability_"))
        self.addCleanup(shutil.rmtree, self.tmp, True)
        self.out = self.tmp / "out"

    def speech(self, *names: str) -> list[str]:
        """Copies of the short speech file under the given relative names."""
        paths = []
        for name in names:
            path = self.tmp / "speech" / name
            path.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(OGG, path)
            paths.append(str(path))
        return paths

    def assert_listed_outputs_are_what_exists(self, summary: dict, *extra: str) -> None:
        """The summary's outputs are exactly the files in OUT (plus ``extra``); no hidden or temp file is left."""
        listed = {Path(p).name for take in summary["takes"] for p in take.get("outputs", {}).values()}
        present = {p.name for p in self.out.iterdir()}
        summaries = {p for p in present if p.startswith("summary")}
        self.assertEqual(present - summaries, listed | set(extra), summary)
        self.assertFalse([p for p in present if p.startswith(".")], present)


class OutputsTest(_Folders):
    def test_nothing_in_out_is_replaced_and_names_never_collide(self):
        """Three speech files whose stems collide (d1/x, d2/x, x_2) into an OUT holding the user's x.usd and
        summary.json: both kept, the run writes x_1, x_3, x_2 and summary_1.json; a map naming a bone the rig
        lacks is a warning. Then --overwrite replaces x.usd and summary.json."""
        self.out.mkdir()
        (self.out / "x.usd").write_text("mine")
        (self.out / "summary.json").write_text("mine too")
        rig_map = json.loads((REPO / "rigs" / "maps" / "default.json").read_text())
        rig_map["bones"]["jaw"] = "no_such_jaw"
        (self.tmp / "map.json").write_text(json.dumps(rig_map))
        audio = self.speech("d1/x.ogg", "d2/x.ogg", "x_2.ogg")
        proc = run_batch(["--audio", *audio, "--out", str(self.out), "--usd", "--takes",
                          "--map", str(self.tmp / "map.json")])
        self.assertEqual(proc.returncode, 0, proc.stdout + proc.stderr)
        self.assertEqual((self.out / "x.usd").read_text(), "mine")
        self.assertEqual((self.out / "summary.json").read_text(), "mine too")
        summary = json.loads((self.out / "summary_1.json").read_text())
        self.assertEqual([t["name"] for t in summary["takes"]], ["x_1", "x_3", "x_2"])
        self.assert_listed_outputs_are_what_exists(summary, "x.usd")
        self.assertIn("jaw ('no_such_jaw')", summary["warnings"][0])
        self.assertIn("those parts will not move", proc.stderr)
        proc = run_batch(["--audio", audio[0], "--out", str(self.out), "--usd", "--overwrite"])
        self.assertEqual(proc.returncode, 0, proc.stdout + proc.stderr)
        self.assertNotEqual((self.out / "x.usd").read_text(errors="replace"), "mine")
        self.assertEqual([t["name"] for t in json.loads((self.out / "summary.json").read_text())["takes"]], ["x"])

    def test_a_second_batch_into_the_same_out_is_refused(self):
        """While another batch (here this process) holds OUT, a batch into it exits 2 naming the holder."""
        self.out.mkdir()
        lock = OutLock(self.out)
        lock.acquire()
        self.addCleanup(lock.release)
        proc = run_batch(["--audio", *self.speech("a.ogg"), "--out", str(self.out)])
        self.assertEqual(proc.returncode, 2, proc.stdout + proc.stderr)
        self.assertIn(f"is in use by another batch (pid {os.getpid()} on ", proc.stderr)
        self.assertEqual([p.name for p in self.out.iterdir()], [LOCK_NAME])

    def test_an_unusable_out_is_refused_before_any_work(self):
        """OUT under a regular file, or on a read-only disk: exit 2 with one line, before the first file."""
        (self.tmp / "notes.txt").write_text("mine")
        proc = run_batch(["--audio", *self.speech("a.ogg"), "--out", str(self.tmp / "notes.txt" / "out")])
        self.assertEqual(proc.returncode, 2, proc.stdout + proc.stderr)
        self.assertIn("notes.txt is a file, not a folder", proc.stderr)
        self.assertNotIn("[1/1]", proc.stdout)
        self.assertEqual((self.tmp / "notes.txt").read_text(), "mine")
        with tmpfs(self.tmp / "ro", "ro,size=64k") as folder:
            proc = run_batch(["--audio", *self.speech("b.ogg"), "--out", str(folder)])
            self.assertEqual(proc.returncode, 2, proc.stdout + proc.stderr)
            self.assertIn(f"--out {folder} is not writable: Read-only file system", proc.stderr)
            self.assertNotIn("[1/1]", proc.stdout)


class InterruptTest(_Folders):
    def _start(self, args: list[str]) -> subprocess.Popen:
        """The batch in its own process group, its temporary files in a folder of the test's."""
        self.temp = self.tmp / "temp"
        self.temp.mkdir(exist_ok=True)
        env = {**os.environ, "TMPDIR": str(self.temp)}
        return subprocess.Popen(batch_command(args), cwd=str(REPO), env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)

    def assert_nothing_temporary_remains(self) -> None:
        left = [p.name for p in self.temp.iterdir() if p.name.startswith(("sdt_", "blender_"))]
        self.assertEqual(left, [])

    def test_sigint_stops_at_once_and_resume_finishes_the_run(self):
        """Ctrl-C (SIGINT to the process group) during the second of three files: exit 130, that file rolled
        back, the summary interrupted and true to OUT; --resume then keeps the first take and does the rest."""
        audio = self.speech("a.ogg", "b.ogg", "c.ogg")
        args = ["--audio", *audio, "--out", str(self.out), "--usd", "--blend", "--takes"]
        proc = self._start(args)
        for line in proc.stdout:
            if line.startswith("[1/3]"):
                os.killpg(proc.pid, signal.SIGINT)
                break
        _, err = proc.communicate(timeout=600)
        self.assertEqual(proc.returncode, 130, err)
        self.assertNotIn("Traceback", err)
        summary = json.loads((self.out / "summary.json").read_text())
        self.assertEqual((summary["interrupted"], summary["signal"], summary["ok"]), (True, "SIGINT", 1), summary)
        self.assertEqual(summary["takes"][0]["name"], "a")
        self.assertIn(audio[2], summary["skipped"])
        self.assert_listed_outputs_are_what_exists(summary)
        self.assert_nothing_temporary_remains()
        first = {kind: _digest(Path(p)) for kind, p in summary["takes"][0]["outputs"].items()}
        proc = run_batch([*args, "--resume"])
        self.assertEqual(proc.returncode, 0, proc.stdout + proc.stderr)
        resumed = json.loads((self.out / "summary_1.json").read_text())
        self.assertEqual([(t["name"], t["ok"], t.get("resumed", False)) for t in resumed["takes"]],
                         [("a", True, True), ("b", True, False), ("c", True, False)])
        self.assertEqual({kind: _digest(Path(p)) for kind, p in resumed["takes"][0]["outputs"].items()}, first)
        self.assert_listed_outputs_are_what_exists(resumed)

    def test_sigterm_while_saving_leaves_no_temporary_file(self):
        """SIGTERM the moment a temp file appears in OUT (Blender saving a .blend, or a take being copied): exit
        143, no temp file left, the summary lists exactly what exists."""
        proc = self._start(["--audio", *self.speech("a.ogg", "b.ogg"), "--out", str(self.out), "--blend"])
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
        reader.start()
        while proc.poll() is None:
            if self.out.is_dir() and any(p.name.startswith(".") and p.name != LOCK_NAME for p in self.out.iterdir()):
                break
            if any(line.startswith("[1/2]") for line in lines):
                break  # the first save was too quick to see: stop during the second file instead
            time.sleep(0.002)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=600)
        reader.join(timeout=10)
        self.assertEqual(proc.returncode, 143, err)
        summary = json.loads((self.out / "summary.json").read_text())
        self.assertEqual((summary["interrupted"], summary["signal"]), (True, "SIGTERM"), summary)
        self.assert_listed_outputs_are_what_exists(summary)
        self.assert_nothing_temporary_remains()


class FailureTest(_Folders):
    def test_a_full_disk_fails_each_file_and_leaves_nothing_half_written(self):
        """OUT on a 200 kB disk: each .usd (about 280 kB) fails to be written; both files fail with the reason,
        their outputs are rolled back, and the summary, written in the space that frees, says so."""
        with tmpfs(self.out, "size=200k"):
            proc = run_batch(["--audio", *self.speech("a.ogg", "b.ogg"), "--out", str(self.out), "--usd",
                              "--blend"])
            self.assertEqual(proc.returncode, 1, proc.stdout + proc.stderr)
            summary = json.loads((self.out / "summary.json").read_text())
            self.assertEqual((summary["ok"], summary["failed"]), (0, 2), summary)
            for take in summary["takes"]:
                self.assertRegex(take["error"], "No space left on device|the disk is full")
            self.assertEqual([p.name for p in self.out.iterdir()], ["summary.json"])

    def _one_line(self, proc: subprocess.CompletedProcess, *expected: str) -> None:
        self.assertEqual(proc.returncode, 2, proc.stdout + proc.stderr)
        lines = [line for line in proc.stderr.splitlines() if line.startswith("sdt-batch:")]
        self.assertEqual(len(lines), 1, proc.stderr)
        for text in expected:
            self.assertIn(text, lines[0])
        self.assertNotIn("Traceback", proc.stdout + proc.stderr)

    def test_an_unreadable_rig_scene_or_map_is_one_line_and_exit_2(self):
        """A corrupt .blend, an .fbx that is not one, a .blend with a good header and garbage, a truncated
        --scene, a --scene saved by a newer Blender and a map with arm and forearm swapped."""
        audio = self.speech("a.ogg")
        bad = self.tmp / "bad"
        bad.mkdir()
        (bad / "corrupt.blend").write_bytes(os.urandom(4096))
        (bad / "character.fbx").write_text("; FBX 7.4.0 project file, ASCII, which Blender cannot import\n")
        (bad / "garbage.blend").write_bytes(b"BLENDER-v304" + os.urandom(4096))
        whole = BLEND.read_bytes()
        (bad / "truncated.blend").write_bytes(whole[:len(whole) // 2])
        rig_map = json.loads((REPO / "rigs" / "maps" / "default.json").read_text())
        rig_map["bones"]["upper_arm.L"], rig_map["bones"]["forearm.L"] = "forearm.L", "upper_arm.L"
        (bad / "swapped.json").write_text(json.dumps(rig_map))
        cases = [
            (["--rig", str(bad / "corrupt.blend")], "corrupt.blend is not a .blend file"),
            (["--rig", str(bad / "character.fbx")], "character.fbx is not a binary FBX file"),
            (["--rig", str(bad / "garbage.blend")], "garbage.blend cannot be read"),
            (["--scene", str(bad / "truncated.blend")], "truncated.blend cannot be opened"),
            (["--scene", str(self._newer_blend(bad))], "newer"),
            (["--map", str(bad / "swapped.json")], "upper_arm.L ('forearm.L') hangs below forearm.L"),
        ]
        for args, expected in cases:
            with self.subTest(args[0], file=Path(args[1]).name):
                out = self.tmp / f"out_{Path(args[1]).stem}"
                self._one_line(run_batch(["--audio", *audio, *args, "--out", str(out)]), expected)
                self.assertEqual(sorted(p.name for p in out.iterdir()), ["summary.json"])

    def _newer_blend(self, folder: Path) -> Path:
        """A .blend from a newer Blender: one saved by the bpy 5.0 module for the 3.4 binary, and for 5.0 one whose
        header says 9.0 (as Blender writes it, decompressed, the version patched)."""
        path = folder / "newer.blend"
        if bpy.app.version < (5, 0, 0):
            python = REPO / ".venv" / "bin" / "python"
            if not python.is_file():
                self.skipTest("no .venv with the bpy 5.0 module to save a newer .blend")
            code = ("import bpy; bpy.ops.wm.read_factory_settings(use_empty=True); "
                    f"bpy.ops.wm.save_as_mainfile(filepath={str(path)!r})")
            subprocess.run([str(python), "-c", code], check=True, capture_output=True, timeout=300)
            return path
        import io

        import zstandard

        bpy.ops.wm.save_as_mainfile(filepath=str(folder / "now.blend"), copy=True)
        raw = (folder / "now.blend").read_bytes()
        if raw.startswith(b"\x28\xb5\x2f\xfd"):
            raw = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(raw)).read()
        version = f"v{bpy.app.version[0]:02d}{bpy.app.version[1]:02d}".encode()
        path.write_bytes(raw.replace(version, b"v0900", 1))
        return path

    def test_a_broken_model_fails_its_files_and_nothing_is_exported(self):
        """A model with a NaN weight, and one whose weights are float32 bits read as integers (finite, ~1e9): each
        file fails with the model's problem (not lifting advice) and OUT holds no .usd."""
        for change, expected in ((_nan_weight, "non-finite values"), (_bits_as_integers, "speaker's extent")):
            with self.subTest(expected):
                model = change(self.tmp / f"{change.__name__}.safetensors")
                out = self.tmp / f"out{change.__name__}"
                proc = run_batch(["--audio", *self.speech("a.ogg"), "--out", str(out), "--model", str(model),
                                  "--usd"])
                self.assertEqual(proc.returncode, 1, proc.stdout + proc.stderr)
                take = json.loads((out / "summary.json").read_text())["takes"][0]
                self.assertIn(expected, take["error"])
                self.assertNotIn("valid", take["error"])
                self.assertEqual(sorted(p.name for p in out.iterdir()), ["summary.json"])


def _model_parts() -> tuple[dict, bytes, int]:
    raw = (REPO / "sdt_core" / "data" / "default_model.safetensors").read_bytes()
    n = int.from_bytes(raw[:8], "little")
    return json.loads(raw[8:8 + n]), raw, 8 + n


def _nan_weight(path: Path) -> Path:
    header, raw, start = _model_parts()
    begin = start + header["generator.head.out.weight"]["data_offsets"][0]
    path.write_bytes(raw[:begin] + bytes.fromhex("0000c07f") + raw[begin + 4:])
    return path


def _bits_as_integers(path: Path) -> Path:
    import numpy as np

    header, raw, start = _model_parts()
    begin, end = (start + o for o in header["generator.head.out.weight"]["data_offsets"])
    values = np.frombuffer(raw[begin:end], "<f4").view("<i4").astype("<f4")
    path.write_bytes(raw[:begin] + values.tobytes() + raw[end:])
    return path
