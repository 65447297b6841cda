"""Checks of the scene before anything is read or written: what the object is, what plays on it,
which bones get keys, what overrides them. Each refusal is a PVREDError with one line."""
import bpy
import numpy as np

from . import anim, compat
from .core.errors import PVREDError
from .reading import root_bone

GERUND = {"extend": "extending", "fill": "filling"}


def check_object(obj, need_action=True, doing="extend"):
    """PVREDError with one line unless obj is an armature with an action the call can key
    (need_action=False: an armature); doing: "extend" or "fill", the call's verb in the refusals.
    The first check of every call, the operators' too."""
    if obj is None:
        raise PVREDError("no active object: select an armature")
    if not isinstance(obj, bpy.types.Object):
        raise PVREDError(f"expected a Blender object (an armature), got {type(obj).__name__}")
    try:
        object_type = obj.type
    except ReferenceError:  # a Python handle on an object deleted from the file
        raise PVREDError("the object was removed from the file: select an armature") from None
    if object_type != "ARMATURE":
        raise PVREDError(f"{obj.name} is not an armature: select the character's armature (not its mesh)")
    if need_action:
        ad = obj.animation_data
        if ad is None or ad.action is None:
            raise PVREDError(f"{obj.name} has no action to {doing}: key some motion first")
        if not compat.is_editable(ad.action):
            where = ad.action.library.filepath if ad.action.library is not None else "a missing library"
            raise PVREDError(f"action {ad.action.name} is linked from {where}: make it local first")
        _check_what_plays(obj, doing)


def _check_what_plays(obj, doing):
    """Refuse where new keys in the object's action would change frames before the prediction:
    NLA strips under it (the action's new curves override them on every frame), an action
    shared with other objects (they would move too), an action without a slot for this object."""
    ad = obj.animation_data
    if ad.use_tweak_mode or any(not t.mute and len(t.strips) for t in ad.nla_tracks):
        raise PVREDError(f"{obj.name} plays NLA strips: keys added to its action would override them on "
                         f"{'earlier' if doing == 'extend' else 'other'} frames too; bake the NLA (or push the action "
                         f"down and {doing} a strip's action on its own)")
    shared = compat.objects_sharing_curves(obj)
    if shared:
        raise PVREDError(f"action {ad.action.name} also animates {', '.join(shared[:3])}: {GERUND[doing]} it would "
                         f"move them too; make the action single-user first (the number beside its name)")
    if not compat.has_slot(obj):
        raise PVREDError(f"action {ad.action.name} has no slot for {obj.name} (it was made for another object): "
                         f"pick {obj.name}'s slot or give it an action of its own")


MAX_FRAME = 1048574  # Blender's last frame (MAXFRAME)
# F-curve modifiers whose value on a frame depends on where the curve's keys end: new keys after
# the last one would change every earlier frame they play on
KEY_DEPENDENT_MODIFIERS = {"CYCLES"}


def check_scene(scene):
    """Refuse a scene whose frames are not the action's: Time Stretching maps one to the other."""
    old, new = scene.render.frame_map_old, scene.render.frame_map_new
    if old != new:
        raise PVREDError(f"the scene stretches time (Time Stretching: Old {old}, New {new}), so its frames are not "
                         f"the action's: set Old and New to the same value (Output Properties > Frame Range) to "
                         f"extend, then set them back")


def check_curves(obj, target, unmapped):
    """Refuse curves that new keys would change before the prediction, or that cannot be read: a
    key at a frame or with a value that is not a finite number, keys out of order (a script that
    wrote them without fcurve.update()), a Cycles modifier (the cycle follows the keys' range).
    Checked: the mapped bones' curves, every bone's where other bones get keys (unmapped not
    "keep") or on a Rigify rig (its controls are keyed)."""
    reader = anim.ChannelReader(obj)
    every_bone = target.is_rigify or unmapped != "keep"
    names = {pb.name for pb in obj.pose.bones} if every_bone else {target.rig.names[b] for b in target.mapped}
    prefixes = {obj.pose.bones[n].path_from_id("location").rsplit(".", 1)[0]: n for n in names}  # 'pose.bones["x"]'
    for (path, _), fc in reader.curves.items():
        owner = prefixes.get(path.rsplit(".", 1)[0]) if "." in path else None
        if owner is None:
            continue
        channel = path.rsplit(".", 1)[1]
        modifiers = [m.type for m in fc.modifiers if m.type in KEY_DEPENDENT_MODIFIERS and not m.mute]
        if modifiers:
            raise PVREDError(f"bone {owner}: its {channel} curve has a {modifiers[0].title()} modifier, whose "
                             f"cycle would change on earlier frames with new keys: apply or remove the modifier "
                             f"(Graph Editor > Channel > Bake Channels), then extend")
        if not len(fc.keyframe_points):
            continue
        co = np.empty(2 * len(fc.keyframe_points), dtype=np.float32)
        fc.keyframe_points.foreach_get("co", co)
        # an infinite frame is stored clamped to 3.4e38: beyond Blender's last frame counts as not finite
        if not np.all(np.isfinite(co)) or np.abs(co[0::2]).max() > MAX_FRAME:
            raise PVREDError(f"bone {owner}: a key of its {channel} curve sits at a frame or has a "
                             f"value that is not a finite number: fix or delete that key first")
        if np.any(np.diff(co[0::2]) < 0):
            raise PVREDError(f"bone {owner}: the keys of its {channel} curve are out of order (a script wrote them "
                             f"without fcurve.update()): move one key in the Graph Editor, or call update(), first")


def bones_to_key(obj, target, bones, blend_frames=0.0, reduce=None):
    """(the mapped rig bones (indices) that get keys, the named bones that follow no joint):
    all mapped bones, or the named ones. Named bones outside the mapping (a selection that
    includes fingers or IK targets) get keys only from the unmapped-bones fallback, if any."""
    if target.is_rigify and (bones is not None or blend_frames or reduce):
        raise PVREDError(f"{obj.name} is a Rigify rig: its controls are keyed together, so keying only some bones"
                         f"{', blending' if blend_frames else ''} and key reduction are not available on it")
    if bones is None:
        return list(target.mapped), []
    missing = [b for b in bones if b not in obj.pose.bones]
    if missing:
        raise PVREDError(f"{obj.name} has no bone {', '.join(repr(b) for b in missing[:4])}")
    names = {target.rig.names[b]: b for b in target.mapped}
    keyed = sorted(names[b] for b in bones if b in names)
    if not keyed:
        raise PVREDError(f"none of the {len(bones)} selected bones follows a model joint: select some of the "
                         f"{len(names)} mapped bones (e.g. {', '.join(list(names)[:3])}), or turn off Selected Only")
    return keyed, [b for b in bones if b not in names]


def never_keyed(obj, target, bones):
    """The mapped bones (indices, of `bones`) with no transform curve in the action: a pose the
    animator never keyed is left as it is (the network still reads it), not given keys of its own."""
    reader = anim.ChannelReader(obj)
    paths = (*anim.ROTATION_PATHS.values(), ("rotation_euler", 3), ("location", 3))  # any mode's curves
    return [b for b in bones if not any(reader.is_animated(obj.pose.bones[target.rig.names[b]], prop, size)
                                        for prop, size in paths)]


# constraints that set a bone's rotation (or its whole transform) from something else
OVERRIDING_CONSTRAINTS = {"COPY_ROTATION", "COPY_TRANSFORMS", "DAMPED_TRACK", "TRACK_TO", "LOCKED_TRACK",
                          "CHILD_OF", "ARMATURE", "ACTION", "IK", "SPLINE_IK", "STRETCH_TO", "TRANSFORM",
                          "PIVOT", "FOLLOW_PATH", "CLAMP_TO", "SHRINKWRAP"}


def overridden_bones(obj, target):
    """Mapped bones whose shown pose is not their keys: a driver on a rotation or location channel
    refuses the call (new keys would never show); the names of bones with active constraints
    that set their rotation are returned, for a warning in the report."""
    names = [target.rig.names[b] for b in target.mapped]
    drivers = obj.animation_data.drivers if obj.animation_data is not None else []
    paths = {}
    for name in names:
        pb = obj.pose.bones[name]
        for prop in ("rotation_quaternion", "rotation_euler", "rotation_axis_angle", "location"):
            paths[pb.path_from_id(prop)] = name
    driven_bones = sorted({paths[d.data_path] for d in drivers if d.data_path in paths and not d.mute})
    if driven_bones:
        raise PVREDError(f"{obj.name}: drivers set the rotation or location of mapped bones "
                         f"({', '.join(driven_bones[:4])}), so new keys would not show: remove the drivers or map "
                         f"other bones")
    def active(c):
        return c.type in OVERRIDING_CONSTRAINTS and not c.mute and c.influence > 0

    overridden = {n for n in names if any(active(c) for c in obj.pose.bones[n].constraints)}
    for pb in obj.pose.bones:  # an IK constraint turns its bone and chain_count - 1 bones above (0: all)
        for c in pb.constraints:
            if c.type == "IK" and active(c):
                chain = [pb] + list(pb.parent_recursive)
                overridden.update(b.name for b in (chain[:c.chain_count] if c.chain_count else chain))
    return [n for n in names if n in overridden]


def moving_root_parents(obj, target, reader, times):
    """Bones above the mapped root whose location differs between the first and last frames read
    (a parent that only turns, or comes back, is not named): the network reads and writes the root
    bone's own travel, so such a parent's is continued by itself (travel_keys; the trial's CC_Base
    files with an RL_BoneRoot carrying the walk stopped dead at the seam before)."""
    root = root_bone(obj, target)
    ends = np.array([times[0], times[-1]])
    return [pb.name for pb in root.parent_recursive
            if np.abs(np.diff(anim.sample_location(reader, pb, ends), axis=0)).max() > 1e-6]


def travelling_parents(obj, reader, moving, end, replace_after, bones, selected_free):
    """(the moving parents of the root (names) whose travel the call continues, those it cannot):
    a top-level bone, selected where Selected Only is on, and with no location keys of its own
    after `end` that stay (those play on); one below another bone (whose pose turns its axes), or
    not selected, is not continued."""
    travelling, not_continued = [], []
    for name in moving:
        pb = obj.pose.bones[name]
        keys = reader.keyed_range(pb, [("location", 3)])
        if replace_after is None and keys is not None and keys[1] > end + 1e-6:
            continue  # its own later keys carry it on
        if pb.parent is None and (bones is None or name in selected_free):
            travelling.append(name)
        else:
            not_continued.append(name)
    return travelling, not_continued
