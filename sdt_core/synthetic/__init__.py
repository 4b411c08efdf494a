"""A procedural benchmark speaker driven by real speech (no real gesture dataset can be downloaded here).

* :mod:`.prosody`: per-frame (15 fps) speech features: energy, syllable envelope and nuclei, YIN pitch, pauses.
* :mod:`.style`: the hidden per-segment :class:`~.style.Style` (hand, amplitude, rest pose, tilt, rate, preferred
  stroke form, energy) and its distributions.
* :mod:`.gestures`: Kendon's gesture units and phrases in McNeill's gesture space, strokes timed to prosody.
* :mod:`.kinematics`: minimum-jerk tracks, constant-length arm chains, the 3-D hand and head.
* :mod:`.speaker`: the assembled upper-body speaker around a real mean pose; OpenPose-137 keypoints in 1280x720
  pixels.
* :mod:`.calibration`: the speaker's motion statistics against the targets and the real speakers' ranges.
* :mod:`.build`: LibriSpeech utterances -> raw videos (``<id>.npz`` keypoints + ``<id>.wav`` speech) for the
  prepare step; ``python -m sdt_core.synthetic.build OUT_DIR --fixtures DIR`` builds the whole benchmark.

The generative model is described in ``docs/benchmark_dataset.md``.
"""

from __future__ import annotations

import importlib
from typing import Any

# Names are loaded on first use, so that ``python -m sdt_core.synthetic.build`` does not import the module twice.
_EXPORTS = {
    "build": ("ATTRIBUTION_CREDIT", "BenchmarkBuild", "RawVideo", "VideoPlan", "VideoRecord", "build_benchmark",
              "default_speech_files", "plan_videos", "read_raw_video", "render_video"),
    "prosody": ("Prosody", "extract_prosody", "frame_bounds", "num_frames", "yin"),
    "speaker": ("HeadMotion", "SpeakerRig", "SyntheticTake", "default_rig", "synthesize_pose", "synthesize_speaker"),
    "style": ("FORMS", "HANDS", "REST_POSES", "Style", "StyleSegment", "sample_style"),
    "gestures": ("FORM_SPECS", "GesturePlan", "plan_gestures"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
