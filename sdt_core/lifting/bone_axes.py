"""Which way a bone turns to do its job, measured from the rest geometry: fingers curl toward the palm, a jaw opens,
an upper lid shuts, a brow rises.

A rotation about the unit axis ``a`` moves a point at offset ``p`` from the pivot with velocity ``a × p``. The axis
that moves it straight toward a direction ``t`` is therefore ``a = p̂ × t̂`` (normalised): ``(p × t) × p`` is
``|p|²`` times the part of ``t`` perpendicular to ``p``. The Blender side takes ``p`` from the rest heads (the next
joint's head, or a jaw's chin), ``t`` from the character's frame and the palm, and expresses ``a`` in the keyed
bone's own rest frame; a rig map's ``axes`` still overrides it (docs/rigs.md §2). Pure numpy.
"""

from __future__ import annotations

import numpy as np

from ..errors import KeypointError


def turn_axis(offset: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """``(3,)`` unit axis whose positive rotation moves the point at ``offset`` (from the pivot) toward ``toward``.

    Raises KeypointError when the point sits on the pivot or already points along ``toward`` (no turn moves it
    there, so the axis is undefined).
    """
    p = np.asarray(offset, np.float64)
    t = np.asarray(toward, np.float64)
    a = np.cross(p, t)
    n = np.linalg.norm(a)
    if n < 1e-9 * max(float(np.linalg.norm(p) * np.linalg.norm(t)), 1e-300):
        raise KeypointError(f"no turn axis: the point {p.round(4).tolist()} lies along {t.round(4).tolist()}")
    return a / n


def palm_normal(wrist: np.ndarray, index: np.ndarray, pinky: np.ndarray, left: bool) -> np.ndarray:
    """``(3,)`` unit normal out of the palm, from the wrist and the index and pinky knuckles (rest heads).

    For the right hand ``(index − wrist) × (pinky − wrist)`` points out of the palm; the left hand is its mirror.
    """
    wrist = np.asarray(wrist, np.float64)
    n = np.cross(np.asarray(index, np.float64) - wrist, np.asarray(pinky, np.float64) - wrist)
    norm = np.linalg.norm(n)
    if norm < 1e-12:
        raise KeypointError("no palm normal: the wrist and the index and pinky knuckles are on one line")
    return -n / norm if left else n / norm


__all__ = ["palm_normal", "turn_axis"]
