"""The speech in the sequencer, in sync with the takes: one sound strip per speech and start frame.

A take from a file finds the strip that already plays that file from the take's start frame (an earlier take of
the same speech) and reuses it, or adds one; a take from a strip starts where that strip plays its first sample.
Playback is set to Sync to Audio with scrubbing, so a heavy rig drops frames instead of drifting from the speech.
Muting or soloing takes mutes the strips that only muted takes use, so two takes never play the speech twice.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import bpy

from .. import blender_compat
from ..bake.takes import find_takes, plays


def _same_file(a: str, b: str) -> bool:
    try:
        return Path(bpy.path.abspath(a)).resolve() == Path(bpy.path.abspath(b)).resolve()
    except OSError:
        return False


def sound_strips(scene: bpy.types.Scene) -> list[Any]:
    if scene.sequence_editor is None:
        return []
    return [s for s in blender_compat.sequencer_strips(scene) if getattr(s, "sound", None) is not None]


def strip_start(scene: bpy.types.Scene, strip: Any) -> int:
    """The frame where ``strip`` plays its sound's first sample (where a take of it starts)."""
    render = scene.render
    return round(blender_compat.sound_start_frame(strip, render.fps / render.fps_base))


def find_strip(scene: bpy.types.Scene, audio: str, start_frame: int) -> Any:
    """The sound strip that plays ``audio`` from ``start_frame``, or None."""
    return next((s for s in sound_strips(scene)
                 if _same_file(s.sound.filepath, audio) and strip_start(scene, s) == start_frame), None)


def find_or_add_strip(scene: bpy.types.Scene, audio: str, start_frame: int) -> tuple[Any, bool]:
    """The strip playing ``audio`` from ``start_frame`` (reused) or a new one on a free channel; (strip, added)."""
    strip = find_strip(scene, audio, start_frame)
    if strip is not None:
        return strip, False
    strips = blender_compat.sequencer_strips(scene)
    channel = max([s.channel for s in strips] + [0]) + 1
    return strips.new_sound(Path(audio).stem, audio, channel, start_frame), True


def remove_strip(scene: bpy.types.Scene, name: str) -> None:
    if scene.sequence_editor is None:
        return
    strips = blender_compat.sequencer_strips(scene)
    strip = strips.get(name)
    if strip is not None:
        strips.remove(strip)


def playback_synced(scene: bpy.types.Scene) -> bool:
    return scene.sync_mode == "AUDIO_SYNC" and scene.use_audio_scrub


def sync_playback(scene: bpy.types.Scene) -> bool:
    """Sync to Audio and scrubbing on; True when that changed anything."""
    if playback_synced(scene):
        return False
    scene.sync_mode = "AUDIO_SYNC"
    scene.use_audio_scrub = True
    return True


def strip_users(scene: bpy.types.Scene, name: str) -> list[tuple[bpy.types.Object, bpy.types.NlaTrack]]:
    """Every (armature, take track) whose take plays the sound strip ``name``."""
    return [(obj, take.track) for obj in scene.objects for take in find_takes(obj) if take.record.sound_strip == name]


def update_mutes(scene: bpy.types.Scene) -> None:
    """Each take's sound strip muted exactly when none of the takes that use it plays."""
    names = {take.record.sound_strip for obj in scene.objects for take in find_takes(obj)}
    for strip in sound_strips(scene):
        if strip.name in names:
            mute = not any(plays(o, t) for o, t in strip_users(scene, strip.name))
            if strip.mute != mute:
                strip.mute = mute


__all__ = ["find_or_add_strip", "find_strip", "playback_synced", "remove_strip", "sound_strips", "strip_start",
           "strip_users", "sync_playback", "update_mutes"]
