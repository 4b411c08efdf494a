"""Takes on the NLA: each baked take is an action in its own strip, on a track named for the take.

A take is layered over the user's animation: its track sits on top of the armature's NLA stack, its strip blends
(Replace or Combine) only the channels the take keys (the mapped upper-body bones), and the user's active action
stays the active action, so a leg key keeps playing. The take's action carries a JSON record of the take
(:data:`TAKE_KEY`: audio, start frame, template, sound strip), which is how the take list finds takes again.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import bpy

from .. import blender_compat
from .rig_access import BridgeError

TAKE_KEY = "sdt_take"  # custom property of a take's action: the TakeRecord as JSON
BLEND_TYPES = ("REPLACE", "COMBINE")


@dataclass(frozen=True)
class TakeRecord:
    """What a take was made from, kept on its action.

    Attributes:
        audio: the speech file. start_frame: the frame of the speech's first sample. frames: frames keyed.
        template: the take's template record (the row a random choice drew, the seed...).
        sound_strip: the sequencer strip that plays the speech ("" when none).
        sound_added: whether the add-on added that strip (only then may deleting the take remove it).
    """

    audio: str
    start_frame: int
    frames: int
    template: dict = field(default_factory=dict)
    sound_strip: str = ""
    sound_added: bool = False

    @property
    def row(self) -> int | None:
        """The template row the take was made with (the row a random take drew), or None (a blend, a vector)."""
        row = self.template.get("row")
        if isinstance(row, int):
            return row
        spec = str(self.template.get("spec", ""))
        return int(spec[4:]) if spec.startswith("row:") and spec[4:].isdigit() else None

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def of(cls, action: bpy.types.Action | None) -> TakeRecord | None:
        """The record of a take's action; None for any other action (or a record this version cannot read)."""
        if action is None or TAKE_KEY not in action:
            return None
        try:
            data = json.loads(action[TAKE_KEY])
            return cls(**{k: data[k] for k in cls.__dataclass_fields__ if k in data})
        except (TypeError, ValueError, KeyError):
            return None


class Take(NamedTuple):
    """One take of an armature: its NLA track (and that track's index), its strip, and its record."""

    index: int
    track: Any  # bpy.types.NlaTrack
    strip: Any  # bpy.types.NlaStrip, holding the take's action
    record: TakeRecord


def take_strip(track: bpy.types.NlaTrack) -> bpy.types.NlaStrip | None:
    """The take's strip of a take track (its first strip holding a take's action), or None."""
    return next((s for s in track.strips if TakeRecord.of(s.action) is not None), None)


def find_takes(obj: bpy.types.Object | None) -> list[Take]:
    """Every take of ``obj``, bottom to top of its NLA stack (the newest last, unless tracks were moved)."""
    anim = obj.animation_data if obj is not None else None
    out: list[Take] = []
    for i, track in enumerate(anim.nla_tracks if anim is not None else ()):
        for strip in track.strips:
            record = TakeRecord.of(strip.action)
            if record is not None:
                out.append(Take(i, track, strip, record))
                break
    return out


def take_of(obj: bpy.types.Object, track: bpy.types.NlaTrack) -> Take | None:
    return next((t for t in find_takes(obj) if t.track == track), None)


def newest_take(obj: bpy.types.Object | None) -> bpy.types.NlaStrip | None:
    """The strip of the topmost take track of ``obj`` (the latest take, unless tracks were moved), or None."""
    found = find_takes(obj)
    return found[-1].strip if found else None


def _unique_track_name(obj: bpy.types.Object, name: str) -> str:
    taken = {t.name for t in obj.animation_data.nla_tracks}
    if name not in taken:
        return name
    for i in range(1, 10000):
        candidate = f"{name}.{i:03d}"
        if candidate not in taken:
            return candidate
    raise BridgeError(f"too many NLA tracks named {name!r}")


def layer_take(obj: bpy.types.Object, take: bpy.types.Action, previous: bpy.types.Action | None,
               had_fake_user: bool, *, start_frame: int, blend_type: str,
               record: TakeRecord) -> bpy.types.NlaTrack:
    """Move the baked ``take`` (the active action after the bake) onto a new NLA track on top of the stack.

    ``previous`` (the active action before the bake, or None) becomes the active action again with its fake-user
    flag as it was, so the user's animation plays as before. Blender evaluates the active action over the NLA
    stack on the channels it keys: a leg action keeps the legs, the take drives the upper body. The strip holds
    nothing outside the take's frames (extrapolation Nothing), so the rest of the timeline is the user's.
    """
    if blend_type not in BLEND_TYPES:
        raise BridgeError(f"unknown blend type {blend_type!r}: one of {', '.join(BLEND_TYPES)}")
    anim = obj.animation_data or obj.animation_data_create()
    if previous is not None:
        blender_compat.assign_action(obj, previous)
        previous.use_fake_user = had_fake_user
    else:
        anim.action = None
    take[TAKE_KEY] = record.to_json()
    track = anim.nla_tracks.new()  # appended on top of the stack
    try:
        track.name = _unique_track_name(obj, take.name)
        strip = track.strips.new(take.name, start_frame, take)
        blender_compat.strip_action_slot(strip, take)
        strip.blend_type = blend_type
        strip.extrapolation = "NOTHING"
        track.select = False
    except BaseException:
        anim.nla_tracks.remove(track)
        raise
    return track


def plays(obj: bpy.types.Object, track: bpy.types.NlaTrack) -> bool:
    """Whether a take is heard and seen: its track soloed, or (no track soloed) its track not muted or its action
    made the active action."""
    anim = obj.animation_data
    soloed = [t for t in anim.nla_tracks if t.is_solo]
    if soloed:
        return track in soloed
    strip = take_strip(track)
    return not track.mute or (strip is not None and anim.action == strip.action)


def remove_take(obj: bpy.types.Object, track: bpy.types.NlaTrack) -> None:
    """Remove a take's track, and its action when nothing else uses it (the add-on made it)."""
    anim = obj.animation_data
    actions = [s.action for s in track.strips if TakeRecord.of(s.action) is not None]
    if anim.action in actions:  # a take made the active action goes with its track
        anim.action = None
    anim.nla_tracks.remove(track)
    for action in actions:
        if action.users == 0 or (action.users == 1 and action.use_fake_user):
            blender_compat.remove_action(action)


__all__ = ["BLEND_TYPES", "TAKE_KEY", "Take", "TakeRecord", "find_takes", "layer_take", "newest_take", "plays",
           "remove_take", "take_of", "take_strip"]
