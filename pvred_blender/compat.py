"""Every difference between Blender 3.4, 4.5 and 5.0 that the extension meets, in one place.

- 4.4+ actions are layered: F-curves live in the channelbag of the object's assigned slot;
  5.0 removed `action.fcurves` (4.4/4.5 keep it as a shim for the first slot).
- Bone selection: `Bone.select` up to 4.x, `PoseBone.select` in 5.0.
- Keyframe types: "GENERATED" exists from 4.2; 3.4's `keyframe_points.insert(keyframe_type="JITTER")`
  makes a Moving Hold, so the type is set on the point afterwards.
- Creating a grouped F-curve: `action.fcurves.new(..., action_group=)` up to 4.x,
  `fcurve_ensure_for_datablock(..., group_name=)` in 5.0.
Measured in Blender 3.4.1, bpy 4.5.15 and bpy 5.0.1; tests/blender/suite.py runs in all three.
"""
import bpy

VERSION = bpy.app.version
LAYERED_ACTIONS = VERSION >= (4, 4, 0)
# the keyframe type predicted keys get: "Generated" (made by a tool, 4.2+), else "Jitter" (3.4's
# smallest diamond, which animators leave to tools as well); never a plain Keyframe or a Breakdown,
# which mean an animator's own poses
PREDICTED_KEY_TYPE = "GENERATED" if "GENERATED" in bpy.types.Keyframe.bl_rna.properties["type"].enum_items.keys() \
    else "JITTER"
HAS_LEGACY_FCURVES = VERSION < (5, 0, 0)


def _layered(action):
    """4.4+ layered action (F-curves in slots' channelbags)."""
    return LAYERED_ACTIONS and getattr(action, "is_action_layered", False)


def _channelbag(obj, create=False):
    ad = obj.animation_data
    if ad is None or ad.action is None:
        return None
    act = ad.action
    slot = getattr(ad, "action_slot", None)
    if slot is None:
        if not create:
            return None
        slot = act.slots.new(id_type="OBJECT", name=obj.name)
        ad.action_slot = slot
    from bpy_extras import anim_utils
    bag = anim_utils.action_get_channelbag_for_slot(act, slot)
    if bag is None and create:
        bag = anim_utils.action_ensure_channelbag_for_slot(act, slot)
    return bag


def action_fcurves(obj):
    """F-curves of the object's current action (its assigned slot from 4.4 on)."""
    ad = obj.animation_data
    if ad is None or ad.action is None:
        return []
    if _layered(ad.action):
        bag = _channelbag(obj)
        return list(bag.fcurves) if bag is not None else []
    return list(ad.action.fcurves) if HAS_LEGACY_FCURVES else []


def find_fcurve(obj, data_path, index):
    for fc in action_fcurves(obj):
        if fc.data_path == data_path and fc.array_index == index:
            return fc
    return None


def new_fcurve(obj, data_path, index, group):
    """Create an F-curve in the object's action, grouped under `group` (a bone name)."""
    act = obj.animation_data.action
    if not HAS_LEGACY_FCURVES:  # 5.0
        return act.fcurve_ensure_for_datablock(obj, data_path, index=index, group_name=group)
    if LAYERED_ACTIONS:  # 4.4, 4.5: no group_name yet
        fc = act.fcurve_ensure_for_datablock(obj, data_path, index=index)
        bag = _channelbag(obj)
        grp = bag.groups.get(group) or bag.groups.new(group)
        fc.group = grp
        return fc
    return act.fcurves.new(data_path, index=index, action_group=group)


def remove_fcurve(obj, fc):
    act = obj.animation_data.action
    if _layered(act):
        _channelbag(obj).fcurves.remove(fc)
    else:
        act.fcurves.remove(fc)


def ensure_action(obj, name):
    """The object's action, created and assigned if it has none."""
    if obj.animation_data is None:
        obj.animation_data_create()
    ad = obj.animation_data
    if ad.action is None:
        act = bpy.data.actions.new(name)
        if LAYERED_ACTIONS:
            # 5.0: an action assigned without a slot to an object that already has animation
            # data (Rigify's drivers) is not evaluated once a slot appears later: make it first
            slot = act.slots.new(id_type="OBJECT", name=obj.name)
            ad.action = act
            ad.action_slot = slot
        else:
            ad.action = act
    return ad.action


def _bone_select_owner(pose_bone):
    # 5.0 moved the selection flag from the armature's Bone to the PoseBone
    return pose_bone if "select" in pose_bone.bl_rna.properties else pose_bone.bone


def is_selected(pose_bone):
    return bool(_bone_select_owner(pose_bone).select)


def set_selected(pose_bone, selected):
    _bone_select_owner(pose_bone).select = selected


def assign_slot(obj, action, identifier=None):
    """4.4+: after assigning `action`, pick its slot with `identifier` (a copy keeps its
    original's slots), else its first; nothing to do before layered actions."""
    ad = obj.animation_data
    if not LAYERED_ACTIONS or not hasattr(ad, "action_slot") or not len(getattr(action, "slots", ())):
        return
    chosen = next((s for s in action.slots if s.identifier == identifier), action.slots[0])
    if ad.action_slot != chosen:
        ad.action_slot = chosen


def play_instead(obj, action):
    """Make the object play `action` in the slot of the same name as the one playing now (4.4+:
    a copy keeps its original's slots); returns the action that played before."""
    ad = obj.animation_data
    slot = getattr(ad, "action_slot", None)
    identifier = slot.identifier if slot is not None else None
    before = ad.action
    ad.action = action
    assign_slot(obj, action, identifier)
    return before


def is_editable(action):
    """False for an action linked from another file (not made local or overridden)."""
    return action.library is None and not getattr(action, "is_missing", False)


def has_slot(obj):
    """4.4+: whether the object plays a slot of its action (an action assigned to it without one
    plays nothing; keys written would create a slot and change what it shows)."""
    ad = obj.animation_data
    return not (_layered(ad.action) and ad.action_slot is None) if ad is not None and ad.action is not None else True


def objects_sharing_curves(obj):
    """Other objects played by the same F-curves as obj: its action, and from 4.4 the same slot."""
    act = obj.animation_data.action
    slot = getattr(obj.animation_data, "action_slot", None)
    out = []
    for other in bpy.data.objects:
        ad = other.animation_data
        if other is obj or ad is None or ad.action != act:
            continue
        if not _layered(act) or (slot is not None and ad.action_slot == slot):
            out.append(other.name)
    return out
