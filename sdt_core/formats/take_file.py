"""The take file: generated keypoints plus everything needed to reproduce and place them.

``.npz`` (default) or ``.json``; both hold the same fields (see ``docs/take_format.md``):

=================  ===========================  ==================================================
key                type                         meaning
=================  ===========================  ==================================================
format             str                          ``"sdt-take"``
format_version     int                          1
keypoints          float32 ``(F, 121, 2)``      x right, y down, pixels relative to the neck
fps                float                        frames per second (15)
layout             str                          ``"sdt-121"`` (see ``sdt_core.keypoints``)
units              str                          what one unit is
template           float32 ``(C,)``             the template vector of the take (empty without one)
template_info      JSON str / object            how it was chosen: spec, seed, row
model_id           str                          ``<name>-<sha256 prefix>`` of the model file
audio_sha256       str                          hash of the audio file's bytes
audio_name         str                          the audio file's name
duration           float                        seconds of audio
=================  ===========================  ==================================================

Reading is bounded before anything is allocated (``docs/take_format.md``, "Limits"): at most :data:`MAX_FRAMES`
frames, :data:`MAX_FPS` frames per second, an ``.npz`` that unpacks to at most :data:`MAX_EXPANSION` times its
own size (a zip bomb is refused from its directory), a ``.json`` of at most :data:`MAX_JSON_BYTES`; keypoints,
template, fps and duration must be finite. Every problem is one :class:`~sdt_core.errors.TakeError` naming the file.
"""

from __future__ import annotations

import json
import math
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from ..errors import SdtError, TakeError
from ..keypoints import LAYOUT_NAME, NUM_POINTS
from .atomic import atomic_write, write_npz

FORMAT = "sdt-take"
VERSION = 1
UNITS = "pixels at the reference's common ~316 px shoulder width, neck at the origin, x right, y down"

MAX_FRAMES = 432_000  # 8 hours at 15 fps: 418 MB of float32 keypoints
MAX_FPS = 240.0
MAX_TEMPLATE = 4096  # values of the template vector
MAX_TEXT = 1 << 20  # bytes of one string field of an .npz (UTF-32 in numpy)
MAX_EXPANSION = 16  # an .npz's members may unpack to this many times the file's size (real takes: ~1.1)
MAX_JSON_BYTES = 64 << 20  # a JSON take of ~30 minutes; longer takes are .npz
_SLACK = 1 << 16  # bytes every file may unpack to whatever its size (headers, short strings)

_STRINGS = ("format", "layout", "units", "model_id", "audio_sha256", "audio_name")
_NUMBERS = ("format_version", "fps", "duration")
FIELDS = (*_STRINGS, *_NUMBERS, "keypoints", "template", "template_info")


@dataclass
class Take:
    """One generated performance. Construction checks every bound a take file must keep (:class:`TakeError`)."""

    keypoints: np.ndarray  # (F, 121, 2) float32
    fps: float
    template: np.ndarray  # (C,) float32, empty without a template
    template_info: dict[str, Any]
    model_id: str
    audio_sha256: str
    audio_name: str
    duration: float
    layout: str = LAYOUT_NAME
    units: str = UNITS
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.keypoints = np.asarray(self.keypoints, np.float32)
        if self.keypoints.ndim != 3 or self.keypoints.shape[1:] != (NUM_POINTS, 2):
            raise TakeError(f"take keypoints must be (frames, {NUM_POINTS}, 2), got {self.keypoints.shape}")
        if not 1 <= self.num_frames <= MAX_FRAMES:
            raise TakeError(f"a take has 1 to {MAX_FRAMES} frames, this one {self.num_frames}")
        _check_finite(self.keypoints, "keypoints")
        self.fps = _number(self.fps, "fps", 0.0, MAX_FPS, low_open=True)
        self.duration = _number(self.duration, "duration", 0.0, math.inf)
        self.template = np.asarray(self.template, np.float32).reshape(-1)
        if self.template.size > MAX_TEMPLATE:
            raise TakeError(f"a take's template has at most {MAX_TEMPLATE} values, this one {self.template.size}")
        _check_finite(self.template, "template")
        if not isinstance(self.template_info, dict):
            raise TakeError(f"template_info must be a mapping, got {type(self.template_info).__name__}")
        if self.layout != LAYOUT_NAME:
            raise TakeError(f"take layout {str(self.layout)[:40]!r} is not {LAYOUT_NAME!r}")

    @property
    def num_frames(self) -> int:
        return self.keypoints.shape[0]

    def _fields(self) -> dict[str, Any]:
        return {"format": FORMAT, "format_version": VERSION, "layout": self.layout, "units": self.units,
                "fps": float(self.fps), "model_id": self.model_id, "audio_sha256": self.audio_sha256,
                "audio_name": self.audio_name, "duration": float(self.duration)}


def _check_finite(values: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        raise TakeError(f"take {what} hold {int(bad.sum())} non-finite values (NaN or infinity), the first at "
                        f"index {tuple(int(i) for i in np.argwhere(bad)[0])}")


def _number(value: Any, what: str, lo: float, hi: float, *, low_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TakeError(f"take {what} must be a number, got {type(value).__name__}")
    v = float(value)
    if not (math.isfinite(v) and (v > lo if low_open else v >= lo) and v <= hi):
        bounds = f"above {lo:g}" if low_open else f"at least {lo:g}"
        raise TakeError(f"take {what} must be finite, {bounds}" + (f" and at most {hi:g}" if hi < math.inf else "")
                        + f"; got {v:g}")
    return v


def save_take(take: Take, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``take`` atomically as ``npz`` or ``json`` (from ``fmt`` or the file suffix)."""
    path = Path(path)
    fmt = fmt or ("json" if path.suffix.lower() == ".json" else "npz")
    if fmt == "npz":
        arrays = {k: np.asarray(v) for k, v in take._fields().items()}
        arrays.update(keypoints=take.keypoints, template=take.template,
                      template_info=np.asarray(json.dumps(take.template_info)))
        atomic_write(path, lambda f: write_npz(f, arrays))
    elif fmt == "json":
        doc = {**take._fields(), "frames": take.num_frames, "template": take.template.tolist(),
               "template_info": take.template_info,
               "keypoints": np.round(take.keypoints.astype(np.float64), 3).tolist()}
        data = json.dumps(doc, separators=(",", ":")).encode()
        if len(data) > MAX_JSON_BYTES:
            raise TakeError(f"a take of {take.num_frames} frames is {len(data) >> 20} MiB as JSON, more than a JSON "
                            f"take may hold ({MAX_JSON_BYTES >> 20} MiB); write it as .npz")
        atomic_write(path, lambda f: f.write(data))
    else:
        raise SdtError(f"unknown take format {fmt!r}; expected 'npz' or 'json'")
    return path


def load_take(path: str | Path) -> Take:
    """Read a take written by :func:`save_take` (either format), checking every bound before allocating."""
    path = Path(path)
    if not path.is_file():
        raise TakeError(f"take file not found: {path}")
    size = path.stat().st_size
    if size == 0:
        raise TakeError(f"{path} is empty, not a take file")
    doc = _read_json(path, size) if path.suffix.lower() == ".json" else _read_npz(path, size)
    if doc.get("format") != FORMAT:
        raise TakeError(f"{path} is not a take file (format {str(doc.get('format'))[:40]!r})")
    if doc.get("format_version") != VERSION:
        raise TakeError(f"{path}: take format version {str(doc.get('format_version'))[:20]} is not {VERSION}")
    missing = [k for k in FIELDS if k not in doc]
    if missing:
        raise TakeError(f"{path}: the take file lacks {', '.join(missing)}")
    wrong = [k for k in _STRINGS if not isinstance(doc[k], str)]
    if wrong:
        raise TakeError(f"{path}: {', '.join(wrong)} must be text")
    try:
        return Take(keypoints=_array(doc["keypoints"], "keypoints"), fps=doc["fps"],
                    template=_array(doc["template"], "template"), template_info=doc["template_info"],
                    model_id=doc["model_id"], audio_sha256=doc["audio_sha256"], audio_name=doc["audio_name"],
                    duration=doc["duration"], layout=doc["layout"], units=doc["units"])
    except TakeError as exc:
        raise TakeError(f"{path}: {exc}") from exc


def _array(value: Any, what: str) -> np.ndarray:
    """A numeric array from an npz member or a JSON list (a ragged or non-numeric one is a TakeError)."""
    try:
        arr = np.asarray(value, dtype=np.float32)
    except (TypeError, ValueError) as exc:
        raise TakeError(f"take {what} are not an array of numbers") from exc
    return arr


def _read_json(path: Path, size: int) -> dict[str, Any]:
    if size > MAX_JSON_BYTES:
        raise TakeError(f"{path} is {size >> 20} MiB, more than a JSON take may hold ({MAX_JSON_BYTES >> 20} MiB)")
    try:
        doc = json.loads(path.read_bytes())
    except RecursionError as exc:
        raise TakeError(f"cannot read take file {path}: nested too deeply") from exc
    except (OSError, ValueError) as exc:
        raise TakeError(f"cannot read take file {path}: {exc}") from exc
    if not isinstance(doc, dict):
        raise TakeError(f"{path} is not a take file (a JSON {type(doc).__name__}, not an object)")
    return doc


def _read_npz(path: Path, size: int) -> dict[str, Any]:
    """The known members of a take ``.npz``, each bounded from the zip directory and its npy header first."""
    try:
        with zipfile.ZipFile(path) as zf:
            members = {info.filename.removesuffix(".npy"): info for info in zf.infolist()}
            _check_unpacked_size(members, size, path)
            doc = {name: _read_member(zf, members[name], path) for name in FIELDS if name in members}
    except TakeError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise TakeError(f"cannot read take file {path}: {exc}") from exc
    if "template_info" in doc:
        try:
            doc["template_info"] = json.loads(doc["template_info"])
        except (TypeError, ValueError, RecursionError) as exc:
            raise TakeError(f"{path}: template_info is not JSON text") from exc
    return doc


def _check_unpacked_size(members: dict[str, zipfile.ZipInfo], size: int, path: Path) -> None:
    known = [info for name, info in members.items() if name in FIELDS]
    unpacked = sum(info.file_size for info in known)
    if unpacked > MAX_EXPANSION * size + _SLACK:
        raise TakeError(f"{path} would unpack to {unpacked / 1e6:.1f} MB from a {size / 1e6:.1f} MB file (more than "
                        f"{MAX_EXPANSION}x): a damaged or hostile file, not a take")


def _member_limit(name: str) -> int:
    if name == "keypoints":
        return MAX_FRAMES * NUM_POINTS * 2 * 8  # float64 allowed
    if name == "template":
        return MAX_TEMPLATE * 8
    return MAX_TEXT


_NpyHeader = Callable[[IO[bytes]], tuple[tuple[int, ...], bool, np.dtype]]  # (shape, fortran order, dtype)
_NPY_HEADERS: dict[tuple[int, int], _NpyHeader] = {(1, 0): np.lib.format.read_array_header_1_0,
                                                  (2, 0): np.lib.format.read_array_header_2_0}


def _read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path) -> Any:
    """One npy member: its header's shape and dtype are checked against the zip directory before reading."""
    name = info.filename.removesuffix(".npy")
    with zf.open(info) as f:
        read_header = _NPY_HEADERS.get(np.lib.format.read_magic(f))
        if read_header is None:
            raise TakeError(f"{path}: its {name} member is in an npy version this reader does not know")
        shape, _fortran_order, dtype = read_header(f)
        if dtype.hasobject:
            raise TakeError(f"{path}: its {name} member holds Python objects (a pickle), which a take never does")
        nbytes = math.prod(shape) * dtype.itemsize
        if nbytes > min(info.file_size, _member_limit(name)):
            raise TakeError(f"{path}: its {name} member ({dtype}, shape {shape}) is out of bounds for a take")
    with zf.open(info) as f:
        arr = np.lib.format.read_array(f, allow_pickle=False)
    if name in FIELDS and name not in ("keypoints", "template"):
        return arr.item() if arr.ndim == 0 else None
    return arr
