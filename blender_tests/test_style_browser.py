"""The style browser on the default model's 3,585 rows: every row on a page (beyond 1023 too), measured rows with
their names and thumbnails (``sdt styles`` run by the add-on in the core's Python), picked and kept as favourites.

The style table goes to a temporary cache folder ($SDT_CACHE_DIR), never the user's; four rows are measured, which
is what a test can afford (all rows take minutes on this machine).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import bpy
from test_addon import AddonTestCase

from addon.ui import style_browser, styles

ROWS = (0, 1024, 3526, 3584)


def temporary_cache(test) -> Path:
    """An empty $SDT_CACHE_DIR for the test, restored after it."""
    folder = Path(tempfile.mkdtemp(prefix="sdt_cache_"))
    before = os.environ.get("SDT_CACHE_DIR")
    os.environ["SDT_CACHE_DIR"] = str(folder)
    test.addCleanup(shutil.rmtree, folder, True)
    test.addCleanup(lambda: os.environ.pop("SDT_CACHE_DIR") if before is None else
                    os.environ.__setitem__("SDT_CACHE_DIR", before))
    return folder


class StyleBrowserTest(AddonTestCase):
    def test_every_row_browsable_measured_named_and_picked(self):
        self.load_character()
        cache = temporary_cache(self)
        context = bpy.context
        settings = context.scene.sdt
        settings.model_path = ""  # the shipped default model: 3,585 rows
        count = styles.template_rows(styles.model_file(context))
        assert count == 3585, count
        # before measuring: every row is listed by number, and "go to row" finds a row beyond 1023
        assert style_browser.browser_rows(context) == list(range(count))
        settings.style_goto = 3526
        page = style_browser.current_page(context)
        assert 3526 in page.rows, page
        assert page.page == 3526 // style_browser.PER_PAGE, page
        assert style_browser.measured(context) == {}
        assert style_browser.thumbnail(context, 3526) is None
        assert bpy.ops.sdt.style_page(step=1) == {"FINISHED"}
        assert style_browser.current_page(context).rows[0] > 3526
        settings.style_page = 10_000  # past the end: the last page, with the table's last row
        assert style_browser.current_page(context).rows[-1] == count - 1
        # measuring four rows, in the core's Python, into the temporary cache
        assert bpy.ops.sdt.measure_styles(rows=",".join(map(str, ROWS)), wait=True) == {"FINISHED"}
        assert any(cache.glob("styles/default_model-*/styles.json")), list(cache.rglob("*"))
        names = style_browser.measured(context)
        assert sorted(names) == list(ROWS), sorted(names)
        name = style_browser.style_name(context, 3526)
        assert name.count(",") == 2, name
        assert name.split()[0] in ("low", "mid", "high"), name
        preview = style_browser.thumbnail(context, 3526)  # a bpy.utils.previews image (no icon id without a window)
        assert tuple(preview.image_size) == (96, 96), tuple(preview.image_size)
        assert style_browser.thumbnail(context, 3527) is None  # not measured: no thumbnail
        # sorted by hand height: the measured rows first, then every other row
        settings.style_sort = "HEIGHT"
        ordered = style_browser.browser_rows(context)
        assert sorted(ordered[:4]) == list(ROWS), ordered[:4]
        assert len(ordered) == count
        settings.style_sort, settings.style_filter = "ROW", name.split(",")[0]  # e.g. "low hands"
        assert 3526 in style_browser.browser_rows(context)
        settings.style_filter = ""
        # picking a row beyond 1023, and keeping it as a favourite under its name
        assert bpy.ops.sdt.style_pick(row=3526) == {"FINISHED"}
        assert (settings.take_mode, settings.template_index) == ("TEMPLATE", 3526)
        with self.assertRaises(RuntimeError):  # beyond the table: an error, nothing changed
            bpy.ops.sdt.style_pick(row=count)
        assert settings.template_index == 3526
        assert bpy.ops.sdt.style_add(row=3584) == {"FINISHED"}
        assert [(f.name, f.row) for f in settings.favourites] == [
            (f"3584: {style_browser.style_name(context, 3584)}", 3584)]
