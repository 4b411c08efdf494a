"""Where the add-on's panels live: the 3-D view's sidebar, tab "SDT" (mixins for ``bpy.types.Panel``)."""

from __future__ import annotations


class SidebarPanel:
    """A panel of the SDT tab of the 3-D view's sidebar."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "SDT"


class GenerateSubPanel(SidebarPanel):
    """A sub-panel of "Gestures from audio" (``SDT_PT_generate``)."""

    bl_parent_id = "SDT_PT_generate"
