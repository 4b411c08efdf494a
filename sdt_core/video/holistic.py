"""MediaPipe Holistic (the legacy ``mp.solutions.holistic`` API of mediapipe 0.10.21) as numpy arrays.

mediapipe is an optional dependency that lives in its own environment (``scripts/pose_env.sh`` makes
``.venv-pose``): its ``opencv-contrib-python`` and the project's headless OpenCV both provide ``cv2``. It is imported
only when an estimator is created, so importing this module never needs it. Holistic runs offline: its models are
inside the mediapipe wheel (Apache License 2.0, like the library).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from types import ModuleType
from typing import Any, Final

import numpy as np

from ..errors import SdtError
from .mapping import HolisticLandmarks

MEDIAPIPE_VERSION: Final = "0.10.21"
INSTALL_HINT: Final = ("mediapipe is not installed: run scripts/pose_env.sh and use .venv-pose/bin/sdt or "
                       f".venv-pose/bin/python (or pip install mediapipe=={MEDIAPIPE_VERSION} in an environment of "
                       "its own)")


class MediaPipeUnavailable(SdtError, ImportError):
    """mediapipe (or its legacy Holistic solution) cannot be imported here."""


def import_mediapipe() -> ModuleType:
    """Import mediapipe and check that it still has the legacy ``solutions.holistic`` API."""
    # The C++ side logs INFO and WARNING lines for every graph it builds; keep only errors unless the user chose.
    os.environ.setdefault("GLOG_minloglevel", "2")
    try:
        import mediapipe as mp
    except ImportError as exc:
        raise MediaPipeUnavailable(f"{INSTALL_HINT} ({exc})") from exc
    if not hasattr(getattr(mp, "solutions", None), "holistic"):
        raise MediaPipeUnavailable(f"mediapipe {getattr(mp, '__version__', '?')} has no legacy solutions.holistic "
                                   f"API; install mediapipe=={MEDIAPIPE_VERSION} (scripts/pose_env.sh)")
    return mp


def mediapipe_available() -> bool:
    """True if :func:`import_mediapipe` would succeed."""
    try:
        import_mediapipe()
    except MediaPipeUnavailable:
        return False
    return True


def _array(landmark_list: Any, columns: Sequence[str]) -> np.ndarray | None:
    if landmark_list is None:
        return None
    return np.array([[getattr(lm, c) for c in columns] for lm in landmark_list.landmark], dtype=np.float64)


class HolisticEstimator:
    """One MediaPipe Holistic graph; feed it a video's frames in order (it tracks between them).

    Args:
        model_complexity: pose model 0 (lite), 1 (full, the default) or 2 (heavy). Only 1 ships inside the mediapipe
            wheel; mediapipe downloads 0 and 2 into its package folder on first use (network needed).
        refine_face_landmarks: add the 10 iris points (478-point mesh), used for the pupils 68/69.
        static_image_mode: detect afresh in every frame instead of tracking (slower, no temporal smoothing).
        min_detection_confidence, min_tracking_confidence: MediaPipe's thresholds.
    """

    def __init__(self, *, model_complexity: int = 1, refine_face_landmarks: bool = True,
                 static_image_mode: bool = False, smooth_landmarks: bool = True,
                 min_detection_confidence: float = 0.5, min_tracking_confidence: float = 0.5) -> None:
        if model_complexity not in (0, 1, 2):
            raise SdtError(f"model_complexity must be 0, 1 or 2, got {model_complexity!r}")
        mp = import_mediapipe()
        self.model_complexity = model_complexity
        self.refine_face_landmarks = refine_face_landmarks
        try:
            self._graph = mp.solutions.holistic.Holistic(
                static_image_mode=static_image_mode, model_complexity=model_complexity,
                smooth_landmarks=smooth_landmarks, refine_face_landmarks=refine_face_landmarks,
                min_detection_confidence=min_detection_confidence, min_tracking_confidence=min_tracking_confidence)
        except OSError as exc:  # urllib's URLError: the lite (0) and heavy (2) pose models are not in the wheel
            raise SdtError(f"MediaPipe Holistic with model_complexity={model_complexity} needs a pose model that "
                           f"mediapipe downloads on first use, and the download failed ({exc}); only "
                           "model_complexity=1 works offline (its model ships inside the wheel)") from exc

    def process(self, rgb: np.ndarray) -> HolisticLandmarks:
        """Landmarks of one ``(height, width, 3)`` uint8 RGB frame."""
        rgb = np.ascontiguousarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise SdtError(f"Holistic needs an RGB uint8 image (height, width, 3), got {rgb.shape} {rgb.dtype}")
        result = self._graph.process(rgb)
        return HolisticLandmarks(pose=_array(result.pose_landmarks, ("x", "y", "z", "visibility")),
                                 face=_array(result.face_landmarks, "xyz"),
                                 left_hand=_array(result.left_hand_landmarks, "xyz"),
                                 right_hand=_array(result.right_hand_landmarks, "xyz"))

    def close(self) -> None:
        self._graph.close()

    def __enter__(self) -> HolisticEstimator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
