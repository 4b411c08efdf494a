"""Video -> raw keypoints for ``sdt prepare``: MediaPipe Holistic, mapped to OpenPose-137 at 15 fps.

``mapping`` (pure numpy: the MediaPipe -> OpenPose-137 tables, a ``.pose`` reader), ``holistic`` (the MediaPipe
wrapper; mediapipe is imported only when an estimator is made, and lives in its own environment made by
``scripts/pose_env.sh``), ``extract`` (video file -> ``<raw>/<video_id>.npz`` + ``.wav``). See
``docs/video_prepare.md``. The names below are imported on first use, so importing the package is cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "ExtractReport": "extract", "extract_raw_video": "extract",
    "BODY25_FROM_POSE33": "mapping", "FACE68_FROM_MESH": "mapping", "HolisticLandmarks": "mapping",
    "read_pose_file": "mapping", "to_openpose137": "mapping",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
