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
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SdtError
from ..keypoints import LAYOUT_NAME, NUM_POINTS
from .atomic import atomic_write

FORMAT = "sdt-take"
VERSION = 1
UNITS = "pixels at the reference's common ~316 px shoulder width, neck at the origin, x right, y down"


@dataclass
class Take:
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
            raise SdtError(f"take keypoints must be (frames, {NUM_POINTS}, 2), got {self.keypoints.shape}")
        self.template = np.asarray(self.template, np.float32).reshape(-1)

    @property
    def num_frames(self) -> int:
        return self.keypoints.shape[0]

    def _fields(self) -> dict[str, Any]:
        return {"format": FORMAT, "format_version": VERSION, "layout": self.layout, "units": self.units,
                "fps": float(self.fps), "model_id": self.model_id, "audio_sha256": self.audio_sha256,
                "audio_name": self.audio_name, "duration": float(self.duration)}


def save_take(take: Take, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``take`` atomically as ``npz`` or ``json`` (from ``fmt`` or the file suffix)."""
    path = Path(path)
    fmt = fmt or ("json" if path.suffix.lower() == ".json" else "npz")
    if fmt == "npz":
        arrays = {k: np.asarray(v) for k, v in take._fields().items()}
        arrays.update(keypoints=take.keypoints, template=take.template,
                      template_info=np.asarray(json.dumps(take.template_info)))
        atomic_write(path, lambda f: np.savez_compressed(f, **arrays))
    elif fmt == "json":
        doc = {**take._fields(), "frames": take.num_frames, "template": take.template.tolist(),
               "template_info": take.template_info,
               "keypoints": np.round(take.keypoints.astype(np.float64), 3).tolist()}
        atomic_write(path, lambda f: f.write(json.dumps(doc, separators=(",", ":")).encode()))
    else:
        raise SdtError(f"unknown take format {fmt!r}; expected 'npz' or 'json'")
    return path


def load_take(path: str | Path) -> Take:
    """Read a take written by :func:`save_take` (either format)."""
    path = Path(path)
    try:
        if path.suffix.lower() == ".json":
            doc = json.loads(path.read_text())
        else:
            with np.load(path, allow_pickle=False) as z:
                doc = {k: z[k] for k in z.files}
            doc = {k: (v.item() if v.ndim == 0 else v) for k, v in doc.items()}
            doc["template_info"] = json.loads(doc["template_info"])
    except (OSError, ValueError, KeyError) as exc:
        raise SdtError(f"cannot read take file {path}: {exc}") from exc
    if doc.get("format") != FORMAT:
        raise SdtError(f"{path} is not a take file (format {doc.get('format')!r})")
    if int(doc.get("format_version", 0)) != VERSION:
        raise SdtError(f"{path}: take format version {doc.get('format_version')} is not {VERSION}")
    return Take(keypoints=np.asarray(doc["keypoints"], np.float32), fps=float(doc["fps"]),
                template=np.asarray(doc["template"], np.float32), template_info=doc["template_info"],
                model_id=str(doc["model_id"]), audio_sha256=str(doc["audio_sha256"]),
                audio_name=str(doc["audio_name"]), duration=float(doc["duration"]), layout=str(doc["layout"]),
                units=str(doc["units"]))
