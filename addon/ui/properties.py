"""The scene's generator settings (one PointerProperty, ``Scene.sdt``) and the frozen ``GenerateSettings``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import bpy

from ..core_link.core_path import ensure_importable

if TYPE_CHECKING:
    from sdt_core.inference.template_choice import TemplateChoice
    from sdt_core.lifting.controls import LiftControls

_BUILTIN_ITEMS: list = []


def _builtin_map_items(_self, _context):
    """Enum items of the built-in rig maps (kept in a module list: Blender needs the strings to stay alive)."""
    if not _BUILTIN_ITEMS:
        ensure_importable()
        from rigs.rigmap import builtin_maps

        for name, rigmap in sorted(builtin_maps().items()):
            _BUILTIN_ITEMS.append((name, name, rigmap.description or name))
    return _BUILTIN_ITEMS


def _go_to_row(self: SDT_SceneSettings, context: bpy.types.Context) -> None:
    from .style_browser import go_to_row  # the browser imports these settings

    go_to_row(self, context)


def _is_armature(_self, obj: bpy.types.Object) -> bool:
    return obj.type == "ARMATURE"


class SDT_StyleFavourite(bpy.types.PropertyGroup):
    """A template row kept under a name of the user's (saved in the .blend with the scene)."""

    name: bpy.props.StringProperty(name="Name", default="", description="Your name for this style")
    row: bpy.props.IntProperty(name="Row", default=0, min=0, description="The template row of the model's table")


class SDT_SceneSettings(bpy.types.PropertyGroup):
    audio_source: bpy.props.EnumProperty(
        name="Audio", description="Where the speech comes from",
        items=[("FILE", "File", "A speech audio file on disk; it is added to the sequencer at the start frame"),
               ("STRIP", "Sound strip", "A sound strip already in the scene's sequencer (it is left where it is)")],
        default="FILE")
    audio_path: bpy.props.StringProperty(
        name="Audio file", subtype="FILE_PATH", default="",
        description="Speech recording (wav, flac, mp3...); longer files take longer to generate")
    sound_strip: bpy.props.StringProperty(
        name="Sound strip", default="",
        description="Name of the sequencer sound strip whose sound file is used")
    armature: bpy.props.PointerProperty(
        name="Armature", type=bpy.types.Object, poll=_is_armature,
        description="The character to animate; empty: the active object")
    rigmap_mode: bpy.props.EnumProperty(
        name="Rig map", description="How bones are matched to body roles",
        items=[("AUTO", "Auto-detect", "Pick the best built-in map from the bone names"),
               ("BUILTIN", "Built-in", "A built-in map chosen by name"),
               ("FILE", "File", "A rig-map JSON file of your own (docs/rigs.md)")],
        default="AUTO")
    rigmap_builtin: bpy.props.EnumProperty(
        name="Built-in map", items=_builtin_map_items,
        description="Built-in rig map to use when the rig map is 'Built-in'")
    rigmap_file: bpy.props.StringProperty(
        name="Map file", subtype="FILE_PATH", default="",
        description="Rig-map JSON file to use when the rig map is 'File'")
    model_path: bpy.props.StringProperty(
        name="Model", subtype="FILE_PATH", default="",
        description="Gesture model (.safetensors); empty: the preference's default, then the core's default model")
    take_mode: bpy.props.EnumProperty(
        name="Take", description="How the gesture style (template) is chosen",
        items=[("RANDOM", "Random", "Templates drawn from the seed (one, or a shifting style); the same seed gives "
                "the same take"),
               ("TEMPLATE", "Template", "One template of the model's table, by index"),
               ("BLEND", "Blend", "A mix of two templates")],
        default="RANDOM")
    style_drift: bpy.props.BoolProperty(
        name="Shifting style", default=True,
        description="The style shifts to another template every few seconds, as a speaker's posture does (the "
                    "templates are drawn from the seed); off: one template for the whole take")
    drift_hold: bpy.props.FloatProperty(
        name="Every (s)", default=2.0, min=1.0, max=10.0, precision=1, step=50,
        description="Mean time in seconds the shifting style holds each template (each hold varies by ±30 %)")
    seed: bpy.props.IntProperty(
        name="Seed", default=0, min=0, max=2**31 - 1,
        description="Random seed: the same seed and audio give the same take; change it for a different one")
    template_index: bpy.props.IntProperty(
        name="Template", default=0, min=0, max=2**31 - 1,
        description="Template row of the model (the model's table size is the upper bound)")
    template_b: bpy.props.IntProperty(
        name="Second template", default=1, min=0, max=2**31 - 1,
        description="The other template row of a blend")
    blend: bpy.props.FloatProperty(
        name="Blend", default=0.5, min=0.0, max=1.0, subtype="FACTOR",
        description="Share of the second template: 0 = the first only, 1 = the second only")
    strength: bpy.props.FloatProperty(
        name="Motion strength", default=1.0, min=0.0, max=3.0,
        description="Motion amplitude about the mean pose: 1 = as generated, 0 = held still, > 1 exaggerated")
    # The controls (sub-panel "Controls"; sdt_core.lifting.controls): strength per part, offsets, silence
    arms_strength: bpy.props.FloatProperty(
        name="Arms", default=1.0, min=0.0, max=2.0, subtype="FACTOR",
        description="Strength of the arms and the upper body's lean (times Strength): 0 holds them still")
    hands_strength: bpy.props.FloatProperty(
        name="Fingers", default=1.0, min=0.0, max=2.0, subtype="FACTOR",
        description="Strength of the finger curls (times Strength): 0 holds the fingers at their mean curl")
    head_strength: bpy.props.FloatProperty(
        name="Head", default=1.0, min=0.0, max=2.0, subtype="FACTOR",
        description="Strength of the head's turns and nods (times Strength): 0 holds the head neutral")
    face_strength: bpy.props.FloatProperty(
        name="Face", default=1.0, min=0.0, max=2.0, subtype="FACTOR",
        description="Strength of the jaw, eyelids and brows (times Strength): 0 holds them at their means")
    hand_height: bpy.props.FloatProperty(
        name="Hands height", default=0.0, min=-1.0, max=1.0,
        description="Raise (+) or lower (-) both hands, in shoulder widths (the elbows move half as much)")
    hand_spread: bpy.props.FloatProperty(
        name="Hands spread", default=0.0, min=-1.0, max=1.0,
        description="Move both hands outward (+) or inward (-), in shoulder widths")
    head_pitch: bpy.props.FloatProperty(
        name="Head pitch", default=0.0, min=-0.5235987756, max=0.5235987756, subtype="ANGLE",
        description="Added to the head's pitch: + tips the head down, - up")
    silence: bpy.props.EnumProperty(
        name="In silence", description="What the character does where the speech is quiet for over 0.5 s",
        items=[("OFF", "As generated", "The model's motion, pauses included"),
               ("REST", "Rest", "Ease into the rest pose: arms hanging, head neutral, jaw closed"),
               ("KEEP", "Keep pose", "Hold the pose the character had when the pause began")],
        default="OFF")
    reduce_keys: bpy.props.BoolProperty(
        name="Reduce keys", default=False,
        description="After the bake, remove the keys that linear interpolation reproduces within the tolerances, "
                    "so the take is easier to edit by hand")
    reduce_rotation: bpy.props.FloatProperty(
        name="Rotation tolerance", default=0.5, min=0.001, max=10.0, precision=3,
        description="Largest rotation error the removed keys may leave, in degrees")
    reduce_location: bpy.props.FloatProperty(
        name="Location tolerance", default=0.01, min=0.0001, max=0.5, precision=4,
        description="Largest location error the removed keys may leave, as a share of the bone's length")
    regen_first: bpy.props.IntProperty(
        name="From frame", default=1, min=-1048574, max=1048574,
        description="First frame of the selected take to make again (with the panel's take settings)")
    regen_last: bpy.props.IntProperty(
        name="To frame", default=24, min=-1048574, max=1048574,
        description="Last frame of the selected take to make again")
    regen_crossfade: bpy.props.IntProperty(
        name="Crossfade", default=6, min=0, max=240,
        description="Frames on each side of the range over which the new motion blends into the take's")
    smoothing: bpy.props.FloatProperty(
        name="Smoothing", default=0.5, min=0.0, max=1.0, subtype="FACTOR",
        description="Zero-phase smoothing of the keypoints: more is calmer but loses quick accents")
    arm_mode: bpy.props.EnumProperty(
        name="Arms", description="How the speaker's 2-D arms are fitted to the rig's arm lengths",
        items=[("AUTO", "Auto", "Proportional when the rig's arm proportions differ from the speaker's (nearly "
                                "every rig), else the take's hand positions"),
               ("PROPORTIONAL", "Proportional", "Keep the speaker's arm angles: hanging arms hang, forearms that "
                                                "point at the camera point forward, on any rig"),
               ("POSITIONS", "Positions", "Keep the take's hand positions on the image plane; a rig with longer "
                                          "arms than the speaker's holds them forward")],
        default="AUTO")
    start_frame: bpy.props.IntProperty(
        name="Start frame", default=1, min=-1048574, max=1048574,
        description="Frame where the speech and the gestures start (a sound strip source starts at the strip)")
    layer_blend: bpy.props.EnumProperty(
        name="Layer", description="How each take's NLA strip mixes with the animation under it",
        items=[("REPLACE", "Replace", "The take's bones follow the take; every other bone keeps its animation"),
               ("COMBINE", "Combine", "The take is added on top of the animation under it (rotations compose)")],
        default="REPLACE")
    fit_frame_range: bpy.props.BoolProperty(
        name="Fit frame range to take", default=False,
        description="Set the scene's frame range to the take's frames; off: only extend it to hold the take")
    sync_audio: bpy.props.BoolProperty(
        name="Sync playback to audio", default=True,
        description="Turn on Sync to Audio and audio scrubbing with each take, so playback keeps to the speech")
    favourites: bpy.props.CollectionProperty(
        type=SDT_StyleFavourite, name="Favourite styles",
        description="Template rows you kept, by name (stored in the .blend)")
    favourite_index: bpy.props.IntProperty(name="Favourite", default=0, min=0)
    style_page: bpy.props.IntProperty(name="Page", default=0, min=0, description="The style browser's page")
    style_sort: bpy.props.EnumProperty(
        name="Order", description="The style browser's order",
        items=[("ROW", "By row", "Template rows in order"),
               ("HEIGHT", "Hands high first", "Highest mean hand height first"),
               ("SIZE", "Broad first", "Largest gestures first"),
               ("RIGHT", "Right hand first", "Styles that move the right hand most first"),
               ("LEFT", "Left hand first", "Styles that move the left hand most first")],
        default="ROW")
    style_filter: bpy.props.StringProperty(
        name="Filter", default="", options={"TEXTEDIT_UPDATE"},
        description="Words of the style's name (high, left, broad...), or the start of a row number")
    style_goto: bpy.props.IntProperty(
        name="Go to row", default=0, min=0, update=_go_to_row,
        description="Show the page with this template row")
    compare_with: bpy.props.StringProperty(
        name="Compare with", default="",
        description="The take (B) that A/B compares with the take selected in the list (A)")
    compare_saved: bpy.props.StringProperty(
        name="Mutes before comparing", default="", options={"HIDDEN"},
        description="While comparing: the takes that were muted before it (restored by End compare)")
    take_index: bpy.props.IntProperty(
        name="Take", default=0, min=0, description="The take selected in the take list (an NLA track index)")
    action_name: bpy.props.StringProperty(
        name="Action name", default="",
        description="Name of the new action; empty: named after the audio and the take (a suffix is added when "
                    "taken; existing actions are never replaced)")
    # The 2-D preview (preview_operator.py): the take and its speech are set by Generate, the rest by the user
    preview_take: bpy.props.StringProperty(
        name="Take", subtype="FILE_PATH", default="",
        description="The take to preview (2-D keypoints, .npz): Generate sets its latest take here; any take file "
                    "that sdt generate wrote works too")
    preview_audio: bpy.props.StringProperty(
        name="Speech", subtype="FILE_PATH", default="",
        description="The speech muxed into the preview; empty: the take's own file, found beside the take")
    preview_renderer: bpy.props.EnumProperty(
        name="Draw", description="How the preview draws the take",
        items=[("SKELETON", "Skeleton", "The take's keypoints as lines on white"),
               ("WARP", "Photo", "A photo of a person moved by the take, part by part (the image-warp renderer)")],
        default="SKELETON")
    preview_photo: bpy.props.StringProperty(
        name="Photo", subtype="FILE_PATH", default="",
        description="A photo of the person to animate (upper body, facing the camera), for 'Photo'")
    preview_photo_keypoints: bpy.props.StringProperty(
        name="Photo keypoints", subtype="FILE_PATH", default="",
        description="The photo's keypoints (.npz, as sdt prepare-video writes them in .venv-pose); empty: found "
                    "with MediaPipe, which only a core Python that has it can do")
    preview_weights: bpy.props.StringProperty(
        name="Renderer", subtype="FILE_PATH", default="",
        description="A trained warp renderer of this person (.safetensors, sdt train-renderer); empty: the "
                    "coarse warp, which needs no training")
    preview_folder: bpy.props.StringProperty(
        name="Folder", subtype="DIR_PATH", default="",
        description="Where the preview videos go (a new file each time); empty: sdt_previews in the system's "
                    "temporary folder")
    preview_open: bpy.props.BoolProperty(
        name="Open when written", default=False,
        description="Open the preview with the system's video player once it is written")
    preview_video: bpy.props.StringProperty(
        name="Last preview", subtype="FILE_PATH", default="",
        description="The preview video written last")


def get_scene_settings(scene: bpy.types.Scene) -> SDT_SceneSettings:
    return scene.sdt


@dataclass(frozen=True)
class GenerateSettings:
    """Everything one generation needs, resolved from the scene and the preferences."""

    audio: str
    add_sound: bool  # False when the audio came from an existing strip
    armature: str
    model: str
    template: TemplateChoice  # parsed once: from the panel's take, or the operator's template spec
    seed: int | None
    strength: float
    controls: LiftControls  # strength per part, offsets, behaviour in silence
    reduce_rotation_deg: float  # key reduction after the bake: rotation tolerance, degrees; 0 = off
    reduce_location: float  # key reduction: location tolerance, share of the bone's length
    smoothing: float
    arm_mode: str  # "auto", "proportional" or "positions" (the lifting's arm mode)
    start_frame: int
    fps: float
    action_name: str
    sound_strip: str  # the source strip's name ("" for a file)
    blend_type: str  # the take strip's NLA blend: "REPLACE" or "COMBINE"
    fit_frame_range: bool
    sync_audio: bool
    python: str


def lift_controls(settings: SDT_SceneSettings) -> LiftControls:
    """The panel's controls (strength per part, offsets, silence) as the lifting's ``LiftControls``."""
    import math

    from sdt_core.lifting.controls import LiftControls

    return LiftControls(arms=settings.arms_strength, hands=settings.hands_strength, head=settings.head_strength,
                        face=settings.face_strength, hand_height=settings.hand_height,
                        hand_spread=settings.hand_spread, head_pitch_deg=round(math.degrees(settings.head_pitch), 6),
                        silence=settings.silence.lower())


def template_choice(settings: SDT_SceneSettings) -> TemplateChoice:
    """The panel's take as a ``TemplateChoice``: a shifting style or a random row from the seed, one row, or a blend
    of two."""
    from sdt_core.inference.template_choice import TemplateChoice

    if settings.take_mode == "TEMPLATE":
        return TemplateChoice("row", row=settings.template_index)
    if settings.take_mode == "BLEND":
        return TemplateChoice("blend", row=settings.template_index, row_b=settings.template_b, weight=settings.blend)
    if settings.style_drift:
        return TemplateChoice("drift", hold_s=round(float(settings.drift_hold), 3))
    return TemplateChoice("random")
