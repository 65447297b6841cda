"""Sidebar panel (Dope Sheet and Graph Editor > Sidebar > PVRED), settings and menu entries."""
import bpy
from bpy.props import CollectionProperty, IntProperty, PointerProperty, StringProperty

import pvred_blender.preview as preview  # by the absolute name, as operators.py explains
import pvred_blender.settings as extend_settings

from .operators import (
    PVRED_OT_apply_preview,
    PVRED_OT_clear_mapping,
    PVRED_OT_create_armature,
    PVRED_OT_detect_mapping,
    PVRED_OT_discard_preview,
    PVRED_OT_extend_motion,
    PVRED_OT_fill_gap,
    PVRED_OT_preview_fill,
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
        # the bone's name gets most of the width: at the default sidebar width an even split cut
        # every name to its first letters ("ORG-thigh.L" read "OR...")
        row = layout.split(factor=0.35, align=True)
        row.label(text=item.joint)
        obj = context.active_object
        if obj is not None and obj.type == "ARMATURE":
            row.prop_search(item, "bone", obj.data, "bones", text="")
        else:
            row.prop(item, "bone", text="")


def draw_actions(layout, obj):
    """The panel's first two rows: Extend Motion and Preview, or while a preview plays, Apply and
    Discard in their places, so a second click never lands on another button; then Fill Gap and
    its preview."""
    col = layout.column(align=True)
    col.scale_y = 1.3
    previewing = preview.pending(obj) is not None
    if previewing:
        col.operator(PVRED_OT_apply_preview.bl_idname, icon="CHECKMARK")
        col.operator(PVRED_OT_discard_preview.bl_idname, icon="CANCEL")
    else:
        col.operator(PVRED_OT_extend_motion.bl_idname, icon="ANIM")
        col.operator(PVRED_OT_preview_motion.bl_idname, text="Preview", icon="HIDE_OFF")
    # Fill Gap below them, greyed while a preview plays (it would be refused), never moved
    row = layout.row(align=True)
    row.enabled = not previewing
    row.operator(PVRED_OT_fill_gap.bl_idname, icon="IPO_BEZIER")
    row.operator(PVRED_OT_preview_fill.bl_idname, text="Preview Fill", icon="HIDE_OFF")


def _draw_panel(self, context):
    layout = self.layout
    obj = context.active_object
    draw_actions(layout, obj)
    # the operators take every setting they are not given from these (operators._settings_from_sidebar)
    extend_settings.draw_settings(layout.column(), context.scene.pvred, context)
    if obj is not None and obj.type == "ARMATURE":
        box = layout.box()
        m = obj.pvred_mapping
        box.label(text=f"Bones: {m.preset or 'custom'}, {m.skeleton}" if len(m.pairs) else "Bones: found at each run",
                  icon="BONE_DATA")
        row = box.row(align=True)
        row.operator_menu_enum(PVRED_OT_detect_mapping.bl_idname, "preset", text="Fill From Preset")
        row.operator(PVRED_OT_clear_mapping.bl_idname, text="", icon="X")
        if len(m.pairs):
            box.template_list("PVRED_UL_mapping", "", m, "pairs", m, "active", rows=6)
    # last: it adds an object, so it sits where no click meant for the motion lands
    layout.separator()
    layout.operator(PVRED_OT_create_armature.bl_idname, icon="ARMATURE_DATA")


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
    self.layout.operator(PVRED_OT_fill_gap.bl_idname, icon="IPO_BEZIER")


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
