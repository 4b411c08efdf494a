"""Files in, files out: lift a take file (or :class:`~sdt_core.formats.take_file.Take`) onto a rig and write the
tracks.

This is the call the worker process makes (``sdt_core.worker``): the add-on sends a rig as
:meth:`RigMeasurements.to_dict`, and reads back ``<take>.lifted.npz`` with :meth:`LiftedTake.from_npz`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import KeypointError
from ..formats.take_file import Take, load_take
from .resample import resample
from .rig import RigMeasurements
from .take import LiftedTake, lift_take


def lift_take_file(take: Take | str | Path, rig: RigMeasurements | dict[str, Any], out: str | Path, *,
                   fps: float | None = None, smoothing: float = 0.5, strength: float = 1.0,
                   **options: Any) -> Path:
    """Lift a take onto a rig, resample to ``fps`` (the scene's rate; None keeps the take's) and write an ``.npz``.

    Args:
        take: a :class:`Take` or the path of a take file.
        rig: the rig's measurements, or their :meth:`RigMeasurements.to_dict`.
        out: where to write (atomically).
        fps: the frame rate of the written tracks.
        smoothing, strength: as in :func:`~.take.lift_take`; ``options`` passes its other keywords.

    Returns:
        ``out`` as a :class:`Path`.
    """
    if not isinstance(take, Take):
        take = load_take(take)
    if isinstance(rig, dict):
        rig = RigMeasurements.from_dict(rig)
    if not isinstance(rig, RigMeasurements):
        raise KeypointError(f"rig must be RigMeasurements or its dict, got {type(rig).__name__}")
    lifted = lift_take(take.keypoints, take.fps, rig, smoothing=smoothing, strength=strength, **options)
    if fps is not None and abs(float(fps) - lifted.fps) > 1e-9 * lifted.fps:
        lifted = resample(lifted, lifted.fps, float(fps))
    lifted.info["audio_name"] = take.audio_name
    lifted.info["model_id"] = take.model_id
    return lifted.to_npz(out)


def load_lifted(path: str | Path) -> LiftedTake:
    """Read what :func:`lift_take_file` wrote."""
    return LiftedTake.from_npz(path)


__all__ = ["lift_take_file", "load_lifted"]
