"""The panel's defaults are the core's: the add-on's property file (read as source, since it needs bpy) sets the
shifting style's hold to the core's DEFAULT_HOLD_S, so a take from the panel and one from `sdt generate` agree."""

import ast
from pathlib import Path

from sdt_core.inference.template_drift import DEFAULT_HOLD_S, MAX_HOLD_S, MIN_HOLD_S

PROPERTIES = Path(__file__).resolve().parents[2] / "addon" / "ui" / "properties.py"


def _property_keywords(name: str) -> dict[str, object]:
    for node in ast.walk(ast.parse(PROPERTIES.read_text())):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.target.id == name:
            call = node.annotation
            assert isinstance(call, ast.Call), ast.dump(call)
            return {k.arg: ast.literal_eval(k.value) for k in call.keywords if k.arg in ("default", "min", "max")}
    raise AssertionError(f"{name} not found in {PROPERTIES}")


def test_the_panel_holds_each_style_as_long_as_the_core():
    """Every (s): default DEFAULT_HOLD_S, bounds the core's 1-10 s."""
    assert _property_keywords("drift_hold") == {"default": DEFAULT_HOLD_S, "min": MIN_HOLD_S, "max": MAX_HOLD_S}
