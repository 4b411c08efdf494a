"""The rows a model's seeded takes draw from: chosen by probe gesture size, stored in the model file, used by
both engines' takes, and refused by name when they do not fit the table."""

import dataclasses
import json

import numpy as np
import pytest

from sdt_core.cli.commands import main
from sdt_core.data import DEFAULT_MODEL
from sdt_core.errors import ConfigError, TemplateError
from sdt_core.evaluation.draw_rows import livelier_rows, row_sizes, upper_share
from sdt_core.formats.checkpoint import load_model, read_header, save_with_config
from sdt_core.inference.generate_file import generate_take
from tests.conftest import SPEECH


def test_upper_share_keeps_the_largest_sizes():
    """The highest third of ten sizes are the three largest; share 1 keeps every row; bad shares are named."""
    sizes = np.array([0.3, 0.9, 0.1, 0.5, 0.8, 0.2, 0.7, 0.4, 0.6, 0.05])
    assert upper_share(sizes, 1 / 3) == [1, 4, 6]
    assert upper_share(sizes, 1.0) == list(range(10))
    with pytest.raises(TemplateError, match=r"within \(0, 1\]"):
        upper_share(sizes, 0.0)
    with pytest.raises(TemplateError, match="too few"):
        upper_share(sizes, 0.05)


def test_the_default_model_draws_from_its_livelier_third():
    """The shipped default names 1,195 of its 3,585 rows, the ones its probe moves most, so a seeded take is a
    broad one; the rows are exactly what livelier_rows chooses again."""
    model = load_model(DEFAULT_MODEL)
    rows = model.config.draw_rows
    assert rows is not None and len(rows) == 1195 and model.num_templates == 3585
    sizes = row_sizes(model)
    others = np.setdiff1d(np.arange(model.num_templates), rows)
    assert sizes[rows].min() > sizes[others].max()
    assert livelier_rows(model) == rows


def test_draw_rows_cli_writes_a_new_file_and_keeps_the_weights(tmp_path, capsys):
    """`sdt draw-rows --all` writes a copy that draws from every row, the tensors unchanged; it refuses to
    replace its source or an existing file."""
    out = tmp_path / "all.safetensors"
    assert main(["draw-rows", str(DEFAULT_MODEL), "-o", str(out), "--all"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["draw_rows"] == "all"
    assert read_header(out).config.draw_rows is None
    ours, theirs = load_model(out).state_dict(), load_model(DEFAULT_MODEL).state_dict()
    assert ours.keys() == theirs.keys() and all(bool((ours[k] == theirs[k]).all()) for k in ours)
    assert main(["draw-rows", str(DEFAULT_MODEL), "-o", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["draw-rows", str(out), "-o", str(out), "--force"]) == 2
    assert "must not replace its source" in capsys.readouterr().err


def test_a_take_of_the_default_draws_its_rows_from_them(tmp_path):
    """A default take's every row is a draw row; the same seed on the whole table starts elsewhere."""
    model = load_model(DEFAULT_MODEL)
    rows = set(model.config.draw_rows or [])
    take = generate_take(model, SPEECH / "arctic" / "arctic_a0007.wav", seed=4)
    assert set(take.template_info["rows"]) <= rows and take.template_info["drawn_from"] == "1195 of 3585 rows"
    whole = dataclasses.replace(model.config, draw_rows=None)
    save_with_config(DEFAULT_MODEL, whole, tmp_path / "whole.safetensors")
    other = generate_take(load_model(tmp_path / "whole.safetensors"), SPEECH / "arctic" / "arctic_a0007.wav", seed=4)
    assert "drawn_from" not in other.template_info and other.template_info["rows"] != take.template_info["rows"]


@pytest.mark.parametrize(("rows", "message"), [([1, 1], "distinct"), ([0, 3585], r"0\.\.3584"), ([5], "at least 2"),
                                               ([0, True], "integers")])
def test_draw_rows_that_do_not_fit_the_table_are_refused(rows, message):
    """A config whose draw rows repeat, leave the table, are too few or are not numbers is refused by name."""
    config = read_header(DEFAULT_MODEL).config
    with pytest.raises(ConfigError, match=message):
        dataclasses.replace(config, draw_rows=rows)
