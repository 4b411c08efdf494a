"""rigs/default_character/ without Blender: the skeleton and the skinned mesh as data (what build.py turns into
Blender objects; blender_tests/test_rigs.py checks the built character and its .blend)."""

from rigs.default_character.mesh import body
from rigs.default_character.skeleton import HEIGHT, skeleton
from rigs.rigmap import builtin_maps


def test_default_skeleton_is_well_formed():
    """Bones are unique, parents come before children, no bone is degenerate, and the head tops out at 1.75 m."""
    seen = set()
    for bone in skeleton():
        assert bone.name not in seen and (bone.parent is None or bone.parent in seen)
        assert bone.length > 0.005
        seen.add(bone.name)
    assert set(builtin_maps()["default"].bones.values()) <= seen
    assert max(b.tail[2] for b in skeleton()) == HEIGHT


def test_default_mesh_weights_are_complete():
    """Every body vertex carries 1-3 weights of real bones summing to 1, and faces index existing vertices."""
    mesh, names = body(), {b.name for b in skeleton()}
    assert len(mesh.weights) == len(mesh.verts) and len(mesh.materials) == len(mesh.faces)
    assert all(1 <= len(w) <= 3 and abs(sum(w.values()) - 1) < 1e-5 and set(w) <= names for w in mesh.weights)
    assert max(i for face in mesh.faces for i in face) < len(mesh.verts)
