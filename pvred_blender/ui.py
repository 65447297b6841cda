"""Sidebar panel (Dope Sheet and Graph Editor > Sidebar > PVRED), settings and menu entries."""
import bpy
from bpy.props import PointerProperty

from .operators import SETTINGS, PVRED_OT_create_armature, PVRED_OT_extend_motion, settings_properties


class PVREDSettings(bpy.types.PropertyGroup):
    __annotations__ = settings_properties()


def _draw_panel(self, context):
    layout = self.layout
    s = context.scene.pvred
    layout.prop(s, "model")
    if s.model == "FILE":
        layout.prop(s, "model_path")
    layout.prop(s, "frames")
    layout.prop(s, "observed")
    layout.prop(s, "start")
    layout.prop(s, "key_every")
    op = layout.operator(PVRED_OT_extend_motion.bl_idname, icon="ANIM")
    for name in SETTINGS:
        setattr(op, name, getattr(s, name))
    op = layout.operator(PVRED_OT_create_armature.bl_idname, icon="ARMATURE_DATA")
    op.model, op.model_path = s.model, s.model_path


def _panel(space, class_name):
    """The same PVRED sidebar panel for one editor type."""
    return type(class_name, (bpy.types.Panel,), {
        "bl_label": "PVRED", "bl_space_type": space, "bl_region_type": "UI", "bl_category": "PVRED",
        "draw": _draw_panel})


PVRED_PT_dopesheet = _panel("DOPESHEET_EDITOR", "PVRED_PT_dopesheet")
PVRED_PT_graph = _panel("GRAPH_EDITOR", "PVRED_PT_graph")


def menu_entry(self, context):
    self.layout.separator()
    self.layout.operator(PVRED_OT_extend_motion.bl_idname, icon="ANIM")


MENUS = ("DOPESHEET_MT_key", "GRAPH_MT_key")
classes = (PVREDSettings, PVRED_PT_dopesheet, PVRED_PT_graph)


def register_extras():
    bpy.types.Scene.pvred = PointerProperty(type=PVREDSettings)
    for m in MENUS:
        getattr(bpy.types, m).append(menu_entry)


def unregister_extras():
    for m in MENUS:
        getattr(bpy.types, m).remove(menu_entry)
    del bpy.types.Scene.pvred
