"""Rig maps (role -> bone name), read from ``rigs/maps/*.json``, and detection of the map that fits a rig.

A rig map is a small JSON file (format in docs/rigs.md); ``load_map`` validates it and names the file in every
error. ``detect_map`` scores each built-in map against a rig's bone names, falls back to name patterns
(``rigs.names``) for unknown rigs, and reports exactly which roles were mapped and which are missing.
Pure Python: runs in Blender 3.4's bundled interpreter without extra packages (its errors are in the core's one
family, ``sdt_core.errors``, which the add-on vendors beside ``rigs``).
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final

from sdt_core.errors import SdtError

from .names import guess_roles, match_key, strip_prefix
from .roles import (
    AMOUNTS,
    ARM_L,
    ARM_R,
    AXES,
    AXIS_DEFAULTS,
    AXIS_GROUPS,
    FINGER_JOINTS,
    FINGERS,
    ROLE_SET,
    ROLES,
    SIDES,
    TORSO,
    axis_group,
    missing_required,
    side_of,
)

FORMAT: Final = "sdt-rigmap"
VERSION: Final = 1
MAPS_DIR: Final = Path(__file__).resolve().parent / "maps"
MAX_BONE_NAME: Final = 63  # bytes: Blender truncates longer bone names (MAXBONENAME - 1)
_KEYS: Final = frozenset({"format", "version", "name", "description", "notes", "bones", "controls", "axes",
                          "amounts"})
_AXIS_KEYS: Final = (*(f"{group}{suffix}" for group in AXIS_GROUPS for suffix in ("", *(f".{s}" for s in SIDES))),
                     *(role for role in ROLES if axis_group(role) and not role.startswith("eyelid_lower")))
_REQUIRED_KEYS: Final = ("format", "version", "name", "bones")

# Detection weights per resolved role: the map names the bone exactly, the map matches once prefixes and case are
# ignored, or the role was only guessed from name patterns.
EXACT: Final = 1.0
TOLERANT: Final = 0.9
PATTERN: Final = 0.8
HEURISTIC: Final = "heuristic"


class RigMapError(SdtError):
    """A rig map that cannot be used: unreadable, not JSON, wrong format or version, or invalid roles/bones."""


@dataclass(frozen=True)
class RigMap:
    """One validated rig map. ``bones`` and ``controls`` are read-only and ordered like ``roles.ROLES``."""

    name: str
    description: str
    bones: Mapping[str, str]
    controls: Mapping[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    source: str = "<data>"
    axes: Mapping[str, str] = field(default_factory=dict)
    amounts: Mapping[str, float] = field(default_factory=dict)

    def amount(self, channel: str) -> float:
        """How far a fully driven ``channel`` (``roles.AMOUNTS``: eyelid, brow, jaw) moves this rig."""
        return role_amount(self.amounts, channel)

    def control(self, role: str) -> str | None:
        """The bone to pose for a role: its control when the map names one, else the mapped bone (None if unmapped)."""
        return self.controls.get(role, self.bones.get(role))

    def axis(self, role: str) -> tuple[int, float]:
        """``(axis index 0/1/2 for X/Y/Z, sign ±1.0)`` a role rotates (or slides) about when driven positively."""
        return role_axis(self.axes, role)

    def explicit_axis(self, role: str) -> tuple[int, float] | None:
        """The axis the map's ``axes`` sets for a role, or None (then the bake measures it)."""
        return explicit_axis(self.axes, role)

    def to_json(self) -> dict[str, Any]:
        """The map as the JSON object ``load_map`` reads back."""
        data: dict[str, Any] = {"format": FORMAT, "version": VERSION, "name": self.name,
                                "description": self.description}
        if self.notes:
            data["notes"] = list(self.notes)
        data["bones"] = dict(self.bones)
        if self.controls:
            data["controls"] = dict(self.controls)
        if self.axes:
            data["axes"] = dict(self.axes)
        if self.amounts:
            data["amounts"] = dict(self.amounts)
        return data


def role_amount(amounts: Mapping[str, float], channel: str) -> float:
    """The map's amount for ``channel``, else the default in ``roles.AMOUNTS``."""
    if channel not in AMOUNTS:
        raise KeyError(f"no amount {channel!r}; amounts: {', '.join(AMOUNTS)}")
    return float(amounts.get(channel, AMOUNTS[channel][0]))


def explicit_axis(axes: Mapping[str, str], role: str) -> tuple[int, float] | None:
    """The axis an ``axes`` table sets for ``role`` (the role's key, else the side's, else the group's), or None
    when it sets none (the bake then measures the axis from the rest pose)."""
    group = axis_group(role)
    if group is None:
        raise KeyError(f"role {role!r} has no rotation axis group; groups: {', '.join(AXIS_GROUPS)}")
    side = side_of(role)
    text = axes.get(role) or (axes.get(f"{group}.{side}") if side else None) or axes.get(group)
    if text is None:
        return None
    return "XYZ".index(text[-1]), -1.0 if text.startswith("-") else 1.0


def role_axis(axes: Mapping[str, str], role: str) -> tuple[int, float]:
    """The local axis of ``role`` in an ``axes`` table: the side's key, else the group's, else the default."""
    found = explicit_axis(axes, role)
    if found is not None:
        return found
    text = AXIS_DEFAULTS[str(axis_group(role))]  # explicit_axis raised for a role without a group
    return "XYZ".index(text[-1]), -1.0 if text.startswith("-") else 1.0


def _fail(source: str, problem: str) -> RigMapError:
    return RigMapError(f"rig map {source}: {problem}")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    seen: dict[str, Any] = {}
    for key, value in pairs:
        if key in seen:
            raise ValueError(f"key {key!r} appears twice")
        seen[key] = value
    return seen


def _suggest(role: str) -> str | None:
    """The real role closest to a misspelt one: same letters in another case first, then difflib's best match."""
    folded = {known.casefold(): known for known in ROLES}
    if role.casefold() in folded:
        return folded[role.casefold()]
    close = difflib.get_close_matches(role.casefold(), list(folded), n=1)
    return folded[close[0]] if close else None


def _role_table(data: Mapping[str, Any], key: str, source: str) -> dict[str, str]:
    table = data.get(key, {})
    if not isinstance(table, dict):
        raise _fail(source, f"{key!r} must be an object of role -> bone name, got {type(table).__name__}")
    unknown = [role for role in table if role not in ROLE_SET]
    if unknown:
        hints = [f"{role!r}" + (f" (did you mean {hint!r}?)" if (hint := _suggest(role)) else "") for role in unknown]
        raise _fail(source, f"unknown role(s) in {key!r}: {', '.join(hints)}; roles are listed in rigs/roles.py")
    for role, bone in table.items():
        if not isinstance(bone, str) or not bone.strip():
            raise _fail(source, f"{key}[{role!r}] must be a non-empty bone name, got {bone!r}")
        if len(bone.encode()) > MAX_BONE_NAME:
            raise _fail(source, f"{key}[{role!r}] = {bone!r} is longer than Blender's {MAX_BONE_NAME}-byte limit")
    by_bone: dict[str, list[str]] = {}
    for role in ROLES:
        if role in table:
            by_bone.setdefault(table[role], []).append(role)
    shared = [f"{bone!r} for {' and '.join(roles)}" for bone, roles in by_bone.items() if len(roles) > 1]
    if shared:
        raise _fail(source, f"the same bone is mapped to two roles in {key!r}: {'; '.join(shared)}")
    return {role: table[role] for role in ROLES if role in table}


def _keyed_table(data: Mapping[str, Any], source: str, name: str, what: str, allowed: Iterable[str],
                 allowed_text: str) -> dict[str, Any]:
    """The optional object ``data[name]`` (empty if absent), after checking it is an object of allowed keys."""
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise _fail(source, f"{name!r} must be an object of {what}, got {type(table).__name__}")
    allowed = set(allowed)
    unknown = [key for key in table if key not in allowed]
    if unknown:
        raise _fail(source, f"unknown key(s) in {name!r}: {', '.join(repr(k) for k in unknown)}; "
                                     f"allowed: {allowed_text}")
    return table


def _axes_table(data: Mapping[str, Any], source: str) -> dict[str, str]:
    table = _keyed_table(data, source, "axes", "group -> axis", _AXIS_KEYS,
                         f"{', '.join(AXIS_GROUPS)}, each optionally with .L or .R, or one of their roles")
    bad = [f"{key!r}: {value!r}" for key, value in table.items() if value not in AXES]
    if bad:
        raise _fail(source, f"bad axis value(s) in 'axes': {', '.join(bad)}; an axis is one of "
                                     f"{', '.join(AXES)}")
    return {key: table[key] for key in _AXIS_KEYS if key in table}


def _amounts_table(data: Mapping[str, Any], source: str) -> dict[str, float]:
    table = _keyed_table(data, source, "amounts", "channel -> number", AMOUNTS, ", ".join(AMOUNTS))
    bad = []
    for key, value in table.items():
        _, low, high = AMOUNTS[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not low <= value <= high:
            bad.append(f"{key!r}: {value!r} (a number from {low:g} to {high:g})")
    if bad:
        raise _fail(source, f"bad value(s) in 'amounts': {', '.join(bad)}")
    return {key: float(table[key]) for key in AMOUNTS if key in table}


def _check_header(data: Any, source: str) -> None:
    if not isinstance(data, dict):
        raise _fail(source, f"the top level must be a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise _fail(source, f"'format' must be {FORMAT!r}, got {data.get('format')!r}")
    if data.get("version") != VERSION:
        raise _fail(source, f"unsupported 'version' {data.get('version')!r}; this reader knows version {VERSION}")
    absent = [key for key in _REQUIRED_KEYS if key not in data]
    if absent:
        raise _fail(source, f"missing key(s): {', '.join(absent)}")
    extra = sorted(set(data) - _KEYS)
    if extra:
        raise _fail(source, f"unknown key(s): {', '.join(extra)}; allowed: {', '.join(sorted(_KEYS))}")
    if not isinstance(data["name"], str) or not data["name"].strip():
        raise _fail(source, f"'name' must be a non-empty string, got {data['name']!r}")
    if not isinstance(data.get("description", ""), str):
        raise _fail(source, "'description' must be a string")


def parse_map(data: Any, source: str = "<data>") -> RigMap:
    """Validate a decoded rig-map JSON object; ``source`` names it in errors (a path, or ``<data>``)."""
    _check_header(data, source)
    bones = _role_table(data, "bones", source)
    unmet = missing_required(bones)
    if unmet:
        raise _fail(source, f"required role(s) not mapped: {', '.join(unmet)}")
    controls = _role_table(data, "controls", source)
    stray = [role for role in controls if role not in bones]
    if stray:
        raise _fail(source, f"'controls' names role(s) that 'bones' does not map: {', '.join(stray)}")
    notes = data.get("notes", ())
    notes = (notes,) if isinstance(notes, str) else notes
    if not isinstance(notes, list | tuple) or not all(isinstance(note, str) for note in notes):
        raise _fail(source, "'notes' must be a string or a list of strings")
    axes = _axes_table(data, source)
    amounts = _amounts_table(data, source)
    return RigMap(name=data["name"], description=data.get("description", ""), bones=MappingProxyType(bones),
                  controls=MappingProxyType(controls), notes=tuple(notes), source=source,
                  axes=MappingProxyType(axes), amounts=MappingProxyType(amounts))


def load_map(path: str | Path) -> RigMap:
    """Read and validate one rig-map file; every problem raises RigMapError naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(str(path), f"cannot be read ({exc})") from exc
    try:
        data = json.loads(text, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as exc:
        raise _fail(str(path), f"is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from exc
    except ValueError as exc:
        raise _fail(str(path), f"is not a valid rig map: {exc}") from exc
    return parse_map(data, str(path))


def dumps(rigmap: RigMap) -> str:
    """The map as JSON text in the layout of the built-in maps (two-space indent, trailing newline)."""
    return json.dumps(rigmap.to_json(), indent=2, ensure_ascii=False) + "\n"


@cache
def _builtin() -> Mapping[str, RigMap]:
    maps = {path.stem: load_map(path) for path in sorted(MAPS_DIR.glob("*.json"))}
    return MappingProxyType(maps)


def builtin_maps() -> Mapping[str, RigMap]:
    """Every map shipped in ``rigs/maps``, by file name without ``.json`` (read once, read-only)."""
    return _builtin()


@dataclass(frozen=True)
class Detection:
    """How a map fits a rig: the roles it resolves to real bones, and the ones it cannot.

    ``name`` is the built-in map's name, or ``"heuristic"`` when name patterns alone did best; ``rigmap`` is that
    map (None for the heuristic). ``mapped`` holds the rig's actual bone names (a map's ``b_l_arm`` can resolve
    to ``BVH:b_l_arm``); ``by_pattern`` lists the roles that came from name patterns, not from the map.
    ``score`` is the detection score (see ``detect_map``); ``fit`` the share of the map's own bones the rig has
    (1.0: every one; 0.0 for the heuristic). ``scores`` ranks every candidate, best first.
    """

    name: str
    rigmap: RigMap | None
    mapped: Mapping[str, str]
    by_pattern: frozenset[str]
    missing: tuple[str, ...]
    missing_required: tuple[str, ...]
    score: float
    fit: float
    scores: tuple[tuple[str, float], ...] = ()
    absent: tuple[str, ...] = ()  # roles the map names a bone for that the rig does not have

    @property
    def warnings(self) -> tuple[str, ...]:
        """What the user should hear before baking: bones the chosen map expects and the rig lacks."""
        if not self.absent or self.rigmap is None:
            return ()
        shown = ", ".join(f"{role} ({self.rigmap.bones[role]!r})" for role in self.absent[:6])
        more = f" and {len(self.absent) - 6} more" if len(self.absent) > 6 else ""
        return (f"rig map {self.name!r} names {len(self.absent)} bone(s) the armature does not have: {shown}{more}; "
                "those parts will not move",)

    @property
    def ok(self) -> bool:
        """Whether every required role resolved, so the lifting can run."""
        return not self.missing_required

    def axis(self, role: str) -> tuple[int, float]:
        """``(axis index, sign)`` of a role from the map's ``axes`` (the defaults for the heuristic)."""
        return role_axis(self.rigmap.axes if self.rigmap is not None else {}, role)

    def explicit_axis(self, role: str) -> tuple[int, float] | None:
        """The axis the map's ``axes`` sets for a role, or None (the heuristic sets none)."""
        return explicit_axis(self.rigmap.axes if self.rigmap is not None else {}, role)

    def amount(self, channel: str) -> float:
        """How far a fully driven channel moves the rig: the map's ``amounts`` (the defaults for the heuristic)."""
        return role_amount(self.rigmap.amounts if self.rigmap is not None else {}, channel)

    def control(self, role: str) -> str | None:
        """The rig's bone to pose for a role (the map's control if any), or None when the role is not mapped."""
        if role not in self.mapped:
            return None
        if self.rigmap is not None and role in self.rigmap.controls:
            return self.rigmap.controls[role]
        return self.mapped[role]

    def summary(self) -> dict[str, Any]:
        """What the detection mapped, as JSON-ready data (the batch summary's ``rig_map``): the map, its score and
        fit, every resolved role with its bone, the roles that came from name patterns and the ones left out."""
        return {"name": self.name, "score": round(self.score, 3), "fit": round(self.fit, 3),
                "mapped": dict(sorted(self.mapped.items())), "by_pattern": sorted(self.by_pattern),
                "missing": list(self.missing), "missing_required": list(self.missing_required)}

    def to_rigmap(self, name: str, description: str = "") -> RigMap:
        """The resolved roles as a new map (to save with ``dumps`` and edit); RigMapError if required roles lack."""
        notes = (f"detected from map {self.name!r}",) if self.rigmap else ("guessed from bone-name patterns",)
        data = {"format": FORMAT, "version": VERSION, "name": name, "description": description,
                "notes": list(notes), "bones": dict(self.mapped)}
        if self.rigmap is not None and self.rigmap.axes:
            data["axes"] = dict(self.rigmap.axes)
        if self.rigmap is not None and self.rigmap.amounts:
            data["amounts"] = dict(self.rigmap.amounts)
        return parse_map(data)


def _resolve(rigmap: RigMap, names: list[str]) -> tuple[dict[str, str], float]:
    """Role -> actual bone for every role of the map found in ``names``, and the weighted count of those roles."""
    exact = set(names)
    tolerant: dict[str, str] = {}
    for name in sorted(names, key=lambda n: (strip_prefix(n)[1], n)):
        tolerant.setdefault(match_key(name), name)
    mapped = {role: bone for role, bone in rigmap.bones.items() if bone in exact}
    score = EXACT * len(mapped)
    used = set(mapped.values())
    for role, bone in rigmap.bones.items():  # second pass, so an exact match always keeps its bone
        hit = tolerant.get(match_key(bone))
        if role not in mapped and hit is not None and hit not in used:
            mapped[role], score = hit, score + TOLERANT
            used.add(hit)
    return mapped, score


def _detection(name: str, rigmap: RigMap | None, mapped: dict[str, str], by_pattern: set[str], score: float,
               scores: tuple[tuple[str, float], ...] = ()) -> Detection:
    ordered = {role: mapped[role] for role in ROLES if role in mapped}
    fit = (len(ordered) - len(by_pattern)) / len(rigmap.bones) if rigmap else 0.0
    absent = tuple(role for role in rigmap.bones if role not in ordered) if rigmap else ()
    return Detection(name=name, rigmap=rigmap, mapped=MappingProxyType(ordered), by_pattern=frozenset(by_pattern),
                     missing=tuple(role for role in ROLES if role not in ordered),
                     missing_required=missing_required(ordered), score=round(score, 3), fit=round(fit, 3),
                     scores=scores, absent=absent)


def _fill(mapped: dict[str, str], guessed: Mapping[str, str]) -> set[str]:
    used = set(mapped.values())
    filled = {role for role, bone in guessed.items() if role not in mapped and bone not in used}
    mapped.update({role: guessed[role] for role in filled})
    return filled


def match_map(rigmap: RigMap, bone_names: Iterable[str], fill: bool = False) -> Detection:
    """Resolve one given map (e.g. chosen in the UI) against a rig; ``fill`` adds name-pattern guesses."""
    names = list(bone_names)
    mapped, score = _resolve(rigmap, names)
    filled = _fill(mapped, guess_roles(names)) if fill else set()
    return _detection(rigmap.name, rigmap, mapped, filled, score + PATTERN * len(filled))


def detect_map(bone_names: Iterable[str], maps: Mapping[str, RigMap] | None = None) -> Detection:
    """Pick the map that resolves the most roles of a rig, then fill roles it misses from name patterns.

    ``maps`` defaults to ``builtin_maps()``; pass ``{**builtin_maps(), **user_maps}`` to include one's own.
    Each candidate scores 1.0 per role whose bone name is in the rig exactly, 0.9 per role that matches once
    namespaces/prefixes (``mixamorig:``, ``BVH:``, ``DEF-``) and case are ignored. The name-pattern heuristic is one
    more candidate at 0.8 per role. Ties go to the map with the better fit, then to the name; when nothing
    matches, the result is the empty heuristic with every role missing.
    """
    names = list(bone_names)
    maps = builtin_maps() if maps is None else maps
    guessed = guess_roles(names)
    candidates: list[tuple[float, float, str, RigMap | None, dict[str, str]]] = []
    for key, rigmap in maps.items():
        mapped, score = _resolve(rigmap, names)
        candidates.append((score, len(mapped) / len(rigmap.bones), key, rigmap, mapped))
    candidates.append((PATTERN * len(guessed), 1.0 if guessed else 0.0, HEURISTIC, None, dict(guessed)))
    candidates.sort(key=lambda c: (-c[0], -c[1], c[2]))
    scores = tuple((c[2], round(c[0], 3)) for c in candidates)
    if candidates[0][0] == 0:  # nothing matched at all: report the (empty) heuristic rather than an arbitrary map
        candidates.sort(key=lambda c: c[2] != HEURISTIC)
    score, _, key, best, mapped = candidates[0]
    if best is None:
        return _detection(key, None, mapped, set(mapped), score, scores)
    filled = _fill(mapped, guessed)
    return _detection(key, best, mapped, filled, score + PATTERN * len(filled), scores)


# Role chains from the torso outwards: in each, a later role's bone must not be an ancestor of an earlier one's.
_CHAINS: Final = (
    TORSO, ("neck", "head"), ARM_L, ARM_R,
    *((f"hand.{side}", *(f"{finger}.{joint}.{side}" for joint in FINGER_JOINTS))
      for side in SIDES for finger in FINGERS),
)


def _ancestors(bone: str, parents: Mapping[str, str | None]) -> set[str]:
    seen: set[str] = set()
    parent = parents.get(bone)
    while parent is not None and parent not in seen:
        seen.add(parent)
        parent = parents.get(parent)
    return seen


def check_order(mapped: Mapping[str, str], parents: Mapping[str, str | None], source: str) -> None:
    """Raise :class:`RigMapError` when the rig's hierarchy contradicts the roles: a forearm above its upper arm.

    ``mapped`` is role -> the rig's bone (``Detection.mapped``), ``parents`` bone -> its parent's name (None at
    the root). A map with two roles swapped would bake every frame onto the wrong bones without any error; a
    rig whose chain bones are merely unrelated (a flat hierarchy) is accepted.
    """
    for chain in _CHAINS:
        present = [role for role in chain if role in mapped]
        for i, upper in enumerate(present):
            for lower in present[i + 1:]:
                if mapped[lower] in _ancestors(mapped[upper], parents):
                    raise _fail(source, f"{upper} ({mapped[upper]!r}) hangs below {lower} ({mapped[lower]!r}) in "
                                        "the armature: the map has the two swapped or names the wrong bones")
