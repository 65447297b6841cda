"""Keys the network does not predict: animated bones outside the mapping (core/fallback.py), a
travelling parent above the root bone, and the blend from the old motion into the prediction."""
import dataclasses

import mathutils
import numpy as np

from . import anim
from .core import fallback, planning, rootmotion
from .core.errors import PVREDError
from .reading import channels, root_bone

TRAVEL_SECONDS = 1.0  # the moving parents' velocity: their mean over the last second observed


def blended(obj, target, reader, plan, end, blend_frames):
    """The plan's keys blended from the old motion (planning.blend_from_old): the bones'
    rotations from what their curves play at the key times now (the keys being replaced, else the
    held pose), the root's location from its old keys where it has some after `end`, else from
    the plan's own (its travel continued already: easing from the held location stopped the
    character dead at the seam, then made it lurch to catch up). Easing the rotations from their
    last velocity instead was measured and rejected (experiments/archive/blend_half_life.py)."""
    pose_bones = [obj.pose.bones[target.rig.names[b]] for b in target.mapped]
    old_q = anim.sample_bone_rotations(reader, pose_bones, plan.key_times)
    root = root_bone(obj, target)
    root_keys = reader.keyed_range(root, [("location", 3)])
    replacing = root_keys is not None and root_keys[1] > end + 1e-6
    old_loc = anim.sample_location(reader, root, plan.key_times) if replacing else plan.root_location
    q, location = planning.blend_from_old(plan.key_times, end, blend_frames, old_q, plan.bone_quaternions,
                                           old_loc, plan.root_location)
    return dataclasses.replace(plan, bone_quaternions=q, root_location=location)


def fallback_keys(reader, pose_bones, observed_times, new_times, fps, mode):
    """[(pose bone, property, values at new_times)] continuing each animated channel of the bones."""
    out = []
    for pb in pose_bones:
        for prop, size in channels(pb):
            if not reader.is_animated(pb, prop, size):
                continue
            values = np.stack([reader.channel(pb, prop, i, observed_times) for i in range(size)], -1)
            if not np.all(np.isfinite(values)):
                raise PVREDError(f"bone {pb.name}: its {prop} curves give NaN or infinite values")
            out.append((pb, prop, fallback.extrapolate(observed_times / fps, values, new_times / fps, mode,
                                                       unit_quaternion=prop == "rotation_quaternion")))
    return out


def travel_keys(obj, reader, names, times, new_times, fps, hold=False):
    """[(pose bone, "location", values at new_times)]: each named parent of the root bone carried
    on straight at its mean ground velocity over the last TRAVEL_SECONDS observed (or what was
    observed), its height held (rootmotion.straight_on); hold: kept where it is (In Place). Its
    parents above it stay still (travelling_parents keeps top-level bones only)."""
    times = np.asarray(times, dtype=np.float64)
    recent = times[times >= times[-1] - TRAVEL_SECONDS * fps - 1e-6]
    out = []
    for name in names:
        pb = obj.pose.bones[name]
        observed = anim.sample_location(reader, pb, recent)
        if hold:
            out.append((pb, "location", np.repeat(observed[-1:], len(new_times), axis=0)))
            continue
        # a top-level bone's location is in its rest axes, or the armature's (use_local_location off)
        axes = pb.bone.matrix_local.to_3x3() if pb.bone.use_local_location else mathutils.Matrix.Identity(3)
        to_world = np.array(obj.matrix_world.to_3x3() @ axes)
        out.append((pb, "location", rootmotion.straight_on(recent, observed, new_times, to_world)))
    return out
