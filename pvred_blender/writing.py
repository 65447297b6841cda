"""Writing the plan's keys: every value is computed before the first key is written."""
from . import anim
from .reading import root_bone

REDUCE_LOCATION = 1e-3  # the root's location tolerance when keys are reduced: 1 mm on a metre-scale rig


def write_plan(obj, target, reader, plan, fallback_keys, end, replace_after=None, keyed=None, key_type=None,
               reduce=None, progress=None):
    """Key the plan on the `keyed` mapped bones (all by default), each in its own rotation mode;
    every channel keyed holds what it showed up to `end` (anim.write_keys' hold_at); with
    `reduce`, only the keys each bone needs (anim.reduce_keys). Returns (rotation keys kept,
    rotation keys written) of the reduction ((0, 0) without it) and the number of old keys replaced.
    progress: callable(fraction of the bones written)."""
    curves = anim.curve_index(obj)
    keyed = set(target.mapped if keyed is None else keyed)
    kept = written = replaced = 0
    for i, pb in keyed_bones(obj, target, keyed, progress):
        prop, values = rotation_keys(pb, plan.bone_quaternions[:, i], reader, end)
        replaced += anim.write_keys(obj, pb, prop, plan.key_times, values, replace_after, None, curves, hold_at=end,
                                    key_type=key_type)
        if reduce:
            kept += anim.reduce_keys(obj, pb, prop, plan.key_times, values, reduce, curves, key_type)
            written += len(plan.key_times)
    if target.root_bone in keyed:
        replaced += anim.write_keys(obj, root_bone(obj, target), "location", plan.key_times, plan.root_location,
                                    replace_after, None, curves, hold_at=end, key_type=key_type)
        if reduce:
            anim.reduce_keys(obj, root_bone(obj, target), "location", plan.key_times, plan.root_location,
                             REDUCE_LOCATION, curves, key_type)
    for pose_bone, prop, values in fallback_keys:
        replaced += anim.write_keys(obj, pose_bone, prop, plan.key_times, values, replace_after, None, curves,
                                    hold_at=end, key_type=key_type)
    return (kept, written), replaced


def keyed_bones(obj, target, keyed, progress=None):
    """(column of the plan's quaternions, pose bone) of each mapped bone in `keyed`, in mapping
    order; progress: callable(fraction of the mapped bones passed)."""
    keyed = set(keyed)
    for i, b in enumerate(target.mapped):
        if progress is not None:
            progress(i / len(target.mapped))
        if b in keyed:
            yield i, obj.pose.bones[target.rig.names[b]]


def rotation_keys(pose_bone, q, reader, frame):
    """(the bone's rotation property, its values (F, size)) for quaternions q (F, 4), each frame in
    the bone's own mode, continuing from what the channel shows at `frame`."""
    prop, size = anim.rotation_property(pose_bone)
    previous = [reader.channel(pose_bone, prop, k, [frame])[0] for k in range(size)]
    return anim.rotation_values(pose_bone, q, previous)


def write_quaternions(obj, target, frames, q, root_location, replace_after=None, replace_range=None):
    """Quaternion keys (frames, mapped bones in index order, 4) and location keys on the root's bone."""
    curves = anim.curve_index(obj)
    for i, b in enumerate(target.mapped):
        pb = obj.pose.bones[target.rig.names[b]]
        anim.write_keys(obj, pb, "rotation_quaternion", frames, q[:, i], replace_after, replace_range, curves)
    anim.write_keys(obj, root_bone(obj, target), "location", frames, root_location, replace_after, replace_range,
                    curves)
