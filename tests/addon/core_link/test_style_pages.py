"""The style browser's pages over every row of the default model, measured rows first when sorted by a measure."""

from __future__ import annotations

import pytest

from addon.core_link.style_pages import ordered_rows, page_of, page_with
from sdt_core.cli.styles import build_styles
from sdt_core.data import DEFAULT_MODEL
from sdt_core.formats.checkpoint import read_header
from sdt_core.formats.style_table import read_table

ROWS = read_header(DEFAULT_MODEL).config.num_templates
MEASURED = [0, 5, 1024, 2000, 3526, ROWS - 1]


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return read_table(build_styles(DEFAULT_MODEL, MEASURED, folder=tmp_path_factory.mktemp("styles")))


@pytest.mark.slow
def test_every_row_is_on_a_page(table):
    rows = ordered_rows(table.num_templates, table.by_row())
    assert rows == list(range(ROWS))
    last = page_of(rows, 10_000, 6)  # past the end: the last page
    pages = -(-ROWS // 6)
    assert last.pages == pages and last.page == pages - 1 and last.rows == tuple(range(6 * (pages - 1), ROWS))
    page = page_with(rows, 3526, 6)
    assert 3526 in page_of(rows, page, 6).rows and page_of(rows, page, 6).rows[0] > 1023


@pytest.mark.slow
def test_sorted_and_filtered(table):
    by_row = table.by_row()
    high = ordered_rows(table.num_templates, by_row, "HEIGHT")
    assert len(high) == ROWS and sorted(high[:6]) == MEASURED  # measured rows first, highest hands first
    assert [by_row[r].height for r in high[:6]] == sorted((by_row[r].height for r in MEASURED), reverse=True)
    assert high[6:] == [r for r in range(ROWS) if r not in MEASURED]
    word = by_row[3526].name.split()[0]  # "low", "mid" or "high"
    found = ordered_rows(table.num_templates, by_row, "ROW", word)
    assert 3526 in found and all(word in by_row[r].name for r in found)
    assert ordered_rows(table.num_templates, by_row, "ROW", "352") == [352, *range(3520, 3530)]
    assert page_with(found, 1, 6) is None  # row 1 is not measured: no name to match
