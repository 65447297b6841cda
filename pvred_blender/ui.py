"""Sidebar panel (Dope Sheet and Graph Editor > Sidebar > PVRED), settings and menu entries."""
import bpy
from bpy.props import CollectionProperty, IntProperty, PointerProperty, StringProperty

import pvred_blender.preview as preview  # by the absolute name, as operators.py explains

from .operators import (
    PVRED_OT_apply_preview,
    PVRED_OT_clear_mapping,
    PVRED_OT_create_armature,
    PVRED_OT_detect_mapping,
    PVRED_OT_discard_preview,
    PVRED_OT_extend_motion,
    PVRED_OT_preview_motion,
    settings_properties,
)


class PVREDSettings(bpy.types.PropertyGroup):
    __annotations__ = settings_properties()


class PVREDJointBone(bpy.types.PropertyGroup):
    """One row of an armature's bone list: a model joint and the bone that follows it ("" = none)."""
    joint: StringProperty(name="Joint")
    bone: StringProperty(name="Bone", description="The bone that follows this model joint (empty: none)")


class PVREDMapping(bpy.types.PropertyGroup):
    """An armature's bone list for one model skeleton (Object.pvred_mapping)."""
    skeleton: StringProperty(name="Skeleton", description="The model skeleton the list is for")
    preset: StringProperty(name="Preset", description="The preset the list was filled from")
    pairs: CollectionProperty(type=PVREDJointBone)
    active: IntProperty(name="Active Row")


class PVRED_UL_mapping(bpy.types.UIList):
    """Model joint -> bone rows; the bone is picked from the armature's bones."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.label(text=item.joint)
        obj = context.active_object
        if obj is not None and obj.type == "ARMATURE":
            row.prop_search(item, "bone", obj.data, "bones", text="")
        else:
            row.prop(item, "bone", text="")


def _beside(layout, settings, prop, text):
    """A setting with its value in the other unit beside it (frames are what Blender counts,
    seconds what a person thinks in)."""
    row = layout.row(align=True)
    row.prop(settings, prop)
    row.label(text=text)


def _model_fps(settings, obj):
    """The chosen bundled model's frame rate for the seconds shown (Auto: the model api.auto_choice
    picks for the active armature); None for a model file."""
    import pvred_blender.api as api  # lazily: the model's metadata is read once and cached
    name = settings.model
    if name == api.AUTO:
        name = api.auto_choice(obj)[0] if obj is not None and obj.type == "ARMATURE" else api.foreign_model()
    return api.get_model(name).meta["fps"] if name in api.BUNDLED else None


def _draw_panel(self, context):
    layout = self.layout
    layout.use_property_split = True  # labels left, values right: readable at the default width
    layout.use_property_decorate = False
    s = context.scene.pvred
    fps = context.scene.render.fps / context.scene.render.fps_base
    layout.prop(s, "model")
    if s.model == "FILE":
        layout.prop(s, "model_path")
    _beside(layout, s, "frames", f"{s.frames / fps:.2f} s")
    model_fps = _model_fps(s, context.active_object)
    if model_fps:
        _beside(layout, s, "observed", f"{s.observed / model_fps:.2f} s")
    else:
        layout.prop(s, "observed")
    layout.prop(s, "start")
    layout.prop(s, "observed_range")
    if s.observed_range == "FRAMES":
        row = layout.row(align=True)
        row.prop(s, "range_start")
        row.prop(s, "range_end")
    layout.prop(s, "root_motion")
    _beside(layout, s, "blend", f"{s.blend * fps:.0f} frames")
    layout.prop(s, "selected_only")
    layout.prop(s, "key_every")
    layout.prop(s, "unmapped")
    layout.prop(s, "reduce_keys")
    if s.reduce_keys:
        _beside(layout, s, "tolerance", "degrees")
    layout.prop(s, "self_check")
    layout.prop(s, "mark")
    # the operators take every setting they are not given from these (operators._settings_from_sidebar)
    obj = context.active_object
    if preview.pending(obj) is not None:  # a preview plays: keep it or take it back
        row = layout.row(align=True)
        row.operator(PVRED_OT_apply_preview.bl_idname, icon="CHECKMARK")
        row.operator(PVRED_OT_discard_preview.bl_idname, icon="CANCEL")
    else:
        layout.operator(PVRED_OT_extend_motion.bl_idname, icon="ANIM")
        layout.operator(PVRED_OT_preview_motion.bl_idname, text="Preview", icon="HIDE_OFF")
    layout.operator(PVRED_OT_create_armature.bl_idname, icon="ARMATURE_DATA")
    if obj is None or obj.type != "ARMATURE":
        return
    box = layout.box()
    m = obj.pvred_mapping
    box.label(text=f"Bones: {m.preset or 'custom'}, {m.skeleton}" if len(m.pairs) else "Bones: found at each run",
              icon="BONE_DATA")
    row = box.row(align=True)
    row.operator_menu_enum(PVRED_OT_detect_mapping.bl_idname, "preset", text="Fill From Preset")
    row.operator(PVRED_OT_clear_mapping.bl_idname, text="", icon="X")
    if len(m.pairs):
        box.template_list("PVRED_UL_mapping", "", m, "pairs", m, "active", rows=6)


def _panel(space, class_name):
    """The same PVRED sidebar panel for one editor type."""
    return type(class_name, (bpy.types.Panel,), {
        "bl_label": "PVRED", "bl_space_type": space, "bl_region_type": "UI", "bl_category": "PVRED",
        "draw": _draw_panel})


PVRED_PT_dopesheet = _panel("DOPESHEET_EDITOR", "PVRED_PT_dopesheet")
PVRED_PT_graph = _panel("GRAPH_EDITOR", "PVRED_PT_graph")
PVRED_PT_view3d = _panel("VIEW_3D", "PVRED_PT_view3d")  # animators mostly work in the viewport


def menu_entry(self, context):
    self.layout.separator()
    self.layout.operator(PVRED_OT_extend_motion.bl_idname, icon="ANIM")


# Key menus of the Dope Sheet and Graph Editor; the 3D viewport's Pose menu and its right-click menu
MENUS = ("DOPESHEET_MT_key", "GRAPH_MT_key", "VIEW3D_MT_pose", "VIEW3D_MT_pose_context_menu")
classes = (PVREDSettings, PVREDJointBone, PVREDMapping, PVRED_UL_mapping, PVRED_PT_dopesheet, PVRED_PT_graph,
           PVRED_PT_view3d)


def register_extras():
    bpy.types.Scene.pvred = PointerProperty(type=PVREDSettings)
    bpy.types.Object.pvred_mapping = PointerProperty(type=PVREDMapping)
    for m in MENUS:
        getattr(bpy.types, m).append(menu_entry)


def unregister_extras():
    for m in MENUS:
        getattr(bpy.types, m).remove(menu_entry)
    del bpy.types.Object.pvred_mapping
    del bpy.types.Scene.pvred
