"""What the screenshot scripts (panel_screenshot.py, preferences_screenshot.py) share inside a Blender window: run
their steps from a timer, so that Blender redraws between two steps, and save a cropped window screenshot as PNG.
Runs inside Blender; the scripts import it from their own folder.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import bpy  # noqa: TID251 (runs inside Blender)
import numpy as np


def run_steps(steps: Callable[[], Iterator[None]], interval: float) -> None:
    """Start ``steps()`` 1 s from now and run one of its steps every ``interval`` seconds until it ends."""
    running: list[Iterator[None]] = []

    def tick() -> float | None:
        if not running:
            running.append(steps())
        try:
            next(running[0])
        except StopIteration:
            return None
        return interval

    bpy.app.timers.register(tick, first_interval=1.0, persistent=True)


def save_crop(window, area, box: tuple[int, int, int, int], out: Path, name: str) -> None:
    """Screenshot ``window`` (with ``area`` as the context area) and write the part ``box`` = (x0, x1, y0, y1), in
    window pixels from the bottom left and clipped to the window, to the PNG ``out``."""
    folder = Path(tempfile.mkdtemp(prefix="sdt_shot_"))
    try:
        shot = folder / "window.png"
        with bpy.context.temp_override(window=window, screen=window.screen, area=area):
            bpy.ops.screen.screenshot(filepath=str(shot))
        image = bpy.data.images.load(str(shot))
        w, h = image.size
        px = np.empty(w * h * 4, dtype=np.float32)
        image.pixels.foreach_get(px)
        px = px.reshape(h, w, 4)  # rows bottom-up, window coordinates
        x0, x1, y0, y1 = max(box[0], 0), min(box[1], w), max(box[2], 0), min(box[3], h)
        crop = np.ascontiguousarray(px[y0:y1, x0:x1])
        result = bpy.data.images.new(name, width=x1 - x0, height=y1 - y0, alpha=False)
        result.pixels.foreach_set(crop.ravel())
        result.filepath_raw = str(out)
        result.file_format = "PNG"
        out.parent.mkdir(parents=True, exist_ok=True)
        result.save()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
