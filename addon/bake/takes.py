"""Takes on the NLA: each baked take is an action in its own strip, on a track named for the take.

A take is layered over the user's animation: its track sits on top of the armature's NLA stack, its strip blends
(Replace or Combine) only the channels the take keys (the mapped upper-body bones), and the user's active action
stays the active action, so a leg key keeps playing. An active action that animates bones the take drives (a
glTF's clip on the arms) would play over the take there: it is pushed down onto an NLA track of its own, just
below the take's, as Blender's Push Down does (:func:`push_down`), so the take plays and the clip keeps the rest.
The take's action carries a JSON record of the take (:data:`TAKE_KEY`: audio, start frame, template, sound strip,
the pushed-down track), which is how the take list finds takes again.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from typing import Any, NamedTuple

import bpy

from .. import blender_compat
from ..core_link.core_path import ensure_importable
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
        pushed_down: the NLA track the user's active action was pushed down onto to let the take play ("" when
            the active action was left as it was).
    """

    audio: str
    start_frame: int
    frames: int
    template: dict = field(default_factory=dict)
    sound_strip: str = ""
    sound_added: bool = False
    pushed_down: str = ""

    @property
    def row(self) -> int | None:
        """The template row the take was made with (the row a random take drew), or None (a blend, a vector)."""
        row = self.template.get("row")
        if isinstance(row, int):
            return row
        spec = str(self.template.get("spec", ""))
        return int(spec[4:]) if spec.startswith("row:") and spec[4:].isdigit() else None

    def row_at(self, frame: float, fps: float) -> int | None:
        """The template row the take holds at scene ``frame``: a shifting style's row at that time (the rows and
        change times kept in its record), else :attr:`row`."""
        if "changes_s" in self.template:
            ensure_importable()
            from sdt_core.inference.template_drift import drift_row_at

            return drift_row_at(self.template, max(0.0, (frame - self.start_frame) / fps))
        return self.row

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


def _bones_and_paths(action: bpy.types.Action) -> set[str]:
    """What an action animates: the bone of each pose-bone curve, the path of any other curve."""
    out = set()
    for curve in blender_compat.fcurves(action):
        path = curve.data_path
        out.add(path.split('"')[1] if path.startswith('pose.bones["') else path)
    return out


def plays_over(previous: bpy.types.Action | None, take: bpy.types.Action) -> bool:
    """Whether the active action ``previous`` animates a bone (or any channel) the take keys: evaluated over the NLA
    stack, it would override the take there."""
    return previous is not None and bool(_bones_and_paths(previous) & _bones_and_paths(take))


def push_down(obj: bpy.types.Object) -> bpy.types.NlaTrack:
    """The active action onto a new NLA track on top of the stack (the take's track goes above it), as Blender's
    Push Down does: one strip over the action's frames, blending, extrapolating and weighing as the active action
    did (Hold becomes Hold Forward above other tracks), the track named for the action; no active action after.
    """
    anim = obj.animation_data
    action, slot = anim.action, blender_compat.active_slot(obj)
    if action is None:
        raise BridgeError(f"{obj.name!r} has no active action to push down")
    below = len(anim.nla_tracks)
    track = anim.nla_tracks.new()
    try:
        track.name = _unique_track_name(obj, action.name)
        strip = track.strips.new(action.name, round(action.frame_range[0]), action)
        blender_compat.strip_action_slot(strip, action, slot)
        strip.blend_type = anim.action_blend_type
        extrapolation = anim.action_extrapolation
        strip.extrapolation = "HOLD_FORWARD" if extrapolation == "HOLD" and below else extrapolation
        if anim.action_influence < 1.0:
            strip.use_animated_influence = True
            strip.influence = anim.action_influence
        track.select = False
    except BaseException:
        anim.nla_tracks.remove(track)
        raise
    anim.action = None
    return track


def layer_take(obj: bpy.types.Object, take: bpy.types.Action, previous: bpy.types.Action | None,
               had_fake_user: bool, *, start_frame: int, blend_type: str,
               record: TakeRecord) -> bpy.types.NlaTrack:
    """Move the baked ``take`` (the active action after the bake) onto a new NLA track on top of the stack.

    ``previous`` (the active action before the bake, or None) gets its fake-user flag back and becomes the active
    action again, so the user's animation plays as before. Blender evaluates the active action over the NLA stack
    on the channels it keys: a leg action keeps the legs, the take drives the upper body. When ``previous``
    animates bones the take drives (:func:`plays_over`), it is pushed down onto its own track below the take's
    instead (:func:`push_down`), and the record saved on the take says which. The strip holds nothing outside the
    take's frames (extrapolation Nothing), so the rest of the timeline is the user's.
    """
    if blend_type not in BLEND_TYPES:
        raise BridgeError(f"unknown blend type {blend_type!r}: one of {', '.join(BLEND_TYPES)}")
    anim = obj.animation_data or obj.animation_data_create()
    if previous is not None:
        blender_compat.assign_action(obj, previous)
        previous.use_fake_user = had_fake_user
    else:
        anim.action = None
    pushed = push_down(obj) if plays_over(previous, take) else None
    take[TAKE_KEY] = replace(record, pushed_down=pushed.name if pushed is not None else "").to_json()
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
        undo_push_down(obj, take, previous)
        raise
    return track


def undo_push_down(obj: bpy.types.Object, take: bpy.types.Action, previous: bpy.types.Action | None) -> None:
    """Put back what :func:`layer_take` pushed down for ``take``: the track removed, ``previous`` active again."""
    record = TakeRecord.of(take)
    anim = obj.animation_data
    track = anim.nla_tracks.get(record.pushed_down) if record is not None and record.pushed_down else None
    if track is None:
        return
    anim.nla_tracks.remove(track)
    if previous is not None:
        blender_compat.assign_action(obj, previous)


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
           "plays_over", "push_down", "remove_take", "take_of", "take_strip", "undo_push_down"]
