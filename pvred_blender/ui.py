"""Sidebar panel (Dope Sheet and Graph Editor > Sidebar > PVRED), settings and menu entries."""
import bpy
from bpy.props import EnumProperty, IntProperty, PointerProperty, StringProperty

from .operators import MODEL_ITEMS, SETTINGS, START_ITEMS, PVRED_OT_create_armature, PVRED_OT_extend_motion


class PVREDSettings(bpy.types.PropertyGroup):
    model: EnumProperty(name="Model", items=MODEL_ITEMS, default="h36m")
    model_path: StringProperty(name="Model File", subtype="FILE_PATH")
    frames: IntProperty(name="Frames", description="Scene frames to predict", default=25, min=1, soft_max=500)
    observed: IntProperty(name="Observed", description="Model frames (25 fps) of context", default=50, min=2, soft_max=200)
    start: EnumProperty(name="Start", items=START_ITEMS, default="end")
    key_every: IntProperty(name="Key Every", description="Key every Nth frame", default=1, min=1, soft_max=10)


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


class PVRED_PT_dopesheet(bpy.types.Panel):
    bl_label = "PVRED"
    bl_space_type = "DOPESHEET_EDITOR"
    bl_region_type = "UI"
    bl_category = "PVRED"
    draw = _draw_panel


class PVRED_PT_graph(bpy.types.Panel):
    bl_label = "PVRED"
    bl_space_type = "GRAPH_EDITOR"
    bl_region_type = "UI"
    bl_category = "PVRED"
    draw = _draw_panel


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
