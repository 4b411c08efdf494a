"""rigs/roles.py: the 52 bone roles, their body parts and sides, and which are required."""

from rigs import roles


def test_roles_are_unique_and_grouped():
    """Every role appears in exactly one body part, 30 of them are finger joints, and required roles are real roles."""
    assert len(roles.ROLES) == len(roles.ROLE_SET) == 52
    assert len(roles.FINGERS_L) == len(roles.FINGERS_R) == 15
    assert roles.REQUIRED_ROLES <= roles.ROLE_SET
    assert {roles.part_of(r) for r in roles.FINGERS_R} == {"fingers.R"}
    assert set(roles.OPTIONAL_ROLES) | roles.REQUIRED_ROLES == roles.ROLE_SET


def test_role_sides_mirror():
    """Sided roles mirror L <-> R and midline roles have no side."""
    assert roles.mirrored("thumb.02.L") == "thumb.02.R"
    assert roles.mirrored("jaw") == "jaw"
    assert [roles.side_of(r) for r in ("hand.R", "eye.L", "chest")] == ["R", "L", None]


def test_missing_required_names_alternatives():
    """A mapping without spine and chest reports 'spine or chest'; one side's hand missing reports that hand."""
    mapped = set(roles.REQUIRED_ROLES) - {"spine", "chest", "hand.R"}
    assert roles.missing_required(mapped) == ("spine or chest", "hand.R")
    assert roles.missing_required(roles.REQUIRED_ROLES - {"spine"}) == ()
