import numpy as np
import pytest

from sdt_core.errors import TemplateError
from sdt_core.inference.template_choice import TemplateChoice, resolve_template

TABLE = np.arange(8 * 4, dtype=np.float32).reshape(8, 4)


@pytest.mark.parametrize("spec", ["random", "normal", "row:3", "blend:1:6:0.25", "vector:x.npy", "drift",
                                  "drift:4:0.5"])
def test_specs_round_trip(spec):
    """A template spec parses and prints back the same."""
    assert str(TemplateChoice.parse(spec)) == spec


@pytest.mark.parametrize("spec", ["", "row", "row:x", "blend:1:2", "blend:a:b:c", "vector:", "gaussian"])
def test_bad_specs_are_named(spec):
    """A malformed spec lists the accepted forms."""
    with pytest.raises(TemplateError, match="expected one of"):
        TemplateChoice.parse(spec)


def test_each_kind_resolves_to_the_right_vector(tmp_path):
    """row, blend, vector and normal give the row, the weighted mix, the file's values and a seeded draw."""
    np.testing.assert_array_equal(resolve_template(TemplateChoice.parse("row:2"), TABLE, 4, 0).vector, TABLE[2])
    blend = resolve_template(TemplateChoice.parse("blend:1:5:0.25"), TABLE, 4, 0).vector
    np.testing.assert_allclose(blend, 0.75 * TABLE[1] + 0.25 * TABLE[5])
    np.save(tmp_path / "v.npy", np.array([1, 2, 3, 4], np.float32))
    np.testing.assert_array_equal(resolve_template(TemplateChoice.parse(f"vector:{tmp_path / 'v.npy'}"), TABLE, 4,
                                                   0).vector, [1, 2, 3, 4])
    (tmp_path / "v.txt").write_text("0.5 0.5 0.5 0.5\n")
    assert resolve_template(TemplateChoice.parse(f"vector:{tmp_path / 'v.txt'}"), TABLE, 4, 0).vector.sum() == 2.0
    normal = resolve_template(TemplateChoice.parse("normal"), None, 4, 7).vector
    np.testing.assert_array_equal(normal, resolve_template(TemplateChoice.parse("normal"), None, 4, 7).vector)
    assert not np.array_equal(normal, resolve_template(TemplateChoice.parse("normal"), None, 4, 8).vector)


def test_random_row_is_seeded_and_recorded():
    """A random row depends only on the seed, is recorded in the description, and varies across seeds."""
    rows = {resolve_template(TemplateChoice("random"), TABLE, 4, seed).description["row"] for seed in range(40)}
    assert len(rows) > 4
    a = resolve_template(TemplateChoice("random"), TABLE, 4, 11)
    b = resolve_template(TemplateChoice("random"), TABLE, 4, 11)
    assert a.description == b.description
    np.testing.assert_array_equal(a.vector, TABLE[a.description["row"]])


def test_impossible_requests_are_named(tmp_path):
    """Out-of-range rows, bad weights, wrong vector sizes and a missing table raise TemplateError."""
    with pytest.raises(TemplateError, match=r"row 8 is out of range.*0\.\.7"):
        resolve_template(TemplateChoice.parse("row:8"), TABLE, 4, 0)
    with pytest.raises(TemplateError, match=r"\[0, 1\]"):
        resolve_template(TemplateChoice.parse("blend:0:1:1.5"), TABLE, 4, 0)
    np.save(tmp_path / "v.npy", np.zeros(3, np.float32))
    with pytest.raises(TemplateError, match="3 values; this model takes 4"):
        resolve_template(TemplateChoice.parse(f"vector:{tmp_path / 'v.npy'}"), TABLE, 4, 0)
    with pytest.raises(TemplateError, match="cannot read"):
        resolve_template(TemplateChoice.parse(f"vector:{tmp_path / 'none.npy'}"), TABLE, 4, 0)
    with pytest.raises(TemplateError, match="has none"):
        resolve_template(TemplateChoice.parse("row:0"), None, 4, 0)
    assert resolve_template(TemplateChoice.parse("row:0"), None, 0, 0).vector is None


def test_random_draws_only_from_the_draw_rows_and_named_rows_stay_free():
    """A random take draws from the draw rows alone and says so; row and blend may still name any row."""
    pool = [2, 5, 7]
    rows = {resolve_template(TemplateChoice("random"), TABLE, 4, seed, pool).description["row"] for seed in range(60)}
    assert rows == set(pool)
    assert resolve_template(TemplateChoice("random"), TABLE, 4, 0, pool).description["drawn_from"] == "3 of 8 rows"
    np.testing.assert_array_equal(resolve_template(TemplateChoice.parse("row:0"), TABLE, 4, 0, pool).vector, TABLE[0])
    assert "drawn_from" not in resolve_template(TemplateChoice.parse("row:0"), TABLE, 4, 0, pool).description
    plain = [resolve_template(TemplateChoice("random"), TABLE, 4, s).description["row"] for s in range(20)]
    every = [resolve_template(TemplateChoice("random"), TABLE, 4, s, range(8)).description["row"] for s in range(20)]
    assert plain == every  # naming every row draws what no draw rows draw
