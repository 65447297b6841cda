"""Reading what an armature plays: the observed window the network gets (pose quaternions and the
root's location at model-frame times), and where the observation ends. Nothing here writes."""
import math

import numpy as np

from . import anim, registry, rigify
from .core import planning, rootmotion, rotations
from .core.errors import PVREDError


def scene_fps(scene):
    return scene.render.fps / scene.render.fps_base


def read_window(obj, target, times, step, scene, future_times=None, progress=None):
    """An ObservedWindow at scene-frame times (joint 0 the absolute orientation) and the channel
    reader. future_times: also sample the bones between mapped ones there (for unmapped="keep").
    A Rigify rig is read from its evaluated deform bones instead of curves (progress:
    callable(fraction of its evaluations done); curves are read at once)."""
    reader = anim.ChannelReader(obj)
    if target.is_rigify:
        return _read_rigify_window(obj, target, times, step, scene, future_times, progress), reader
    bone_quaternions = sample_bones(reader, obj, target, target.chain, times)
    location = anim.sample_location(reader, root_bone(obj, target), times)
    initial = _root_before(obj, target, reader, times[0] - step)
    between = None if future_times is None else sample_bones(reader, obj, target, target.between, future_times)
    return window_of(target, times, step, scene_fps(scene), bone_quaternions, location, initial, between), reader


def window_of(target, times, step, fps, bone_quaternions, location, initial, between):
    """The ObservedWindow of the rig's pose quaternions and root location at `times`."""
    joint_expmaps = target.to_model(bone_quaternions)
    root_positions = target.root_position(location)
    root_orientations = rotations.expmap_to_rotmat(joint_expmaps[:, 0])
    clip = np.zeros((len(times), target.skeleton.n_columns))
    clip[:, 3:] = joint_expmaps.reshape(len(times), -1)
    clip[:, :6] = rootmotion.relative_root(root_positions, root_orientations, target.skeleton, initial)
    return planning.ObservedWindow(times, step, fps, clip, joint_expmaps,
                                    bone_quaternions, root_positions, root_orientations, between)


def _read_rigify_window(obj, target, times, step, scene, future_times, progress=None):
    """The window of a driven rig: every bone of its deform chain is mapped, none lies between."""
    first_key = obj.animation_data.action.curve_frame_range[0]
    before = target.skeleton.root_rotation == "increment" and times[0] - step >= first_key - 1e-6
    read_at = np.concatenate([[times[0] - step], times]) if before else np.asarray(times)
    bone_quaternions, location = rigify.read(obj, target, read_at, scene, progress)
    initial = None
    if before:
        orientation = rotations.expmap_to_rotmat(target.to_model(bone_quaternions[:1])[:, 0])
        initial = (target.root_position(location[:1])[0], orientation[0])
        bone_quaternions, location = bone_quaternions[1:], location[1:]
    between = None if future_times is None else np.tile([1.0, 0, 0, 0], (len(future_times), len(target.rig.names), 1))
    return window_of(target, times, step, scene_fps(scene), bone_quaternions, location, initial, between)


def _root_before(obj, target, reader, time):
    """(position, orientation) of the root one model frame before the window, for skeletons that
    store the root as increments, when the root is keyed there; else None (the origin)."""
    if target.skeleton.root_rotation != "increment":
        return None
    root = root_bone(obj, target)
    keyed = reader.keyed_range(root, [("location", 3), anim.rotation_property(root)])
    if keyed is None or time < keyed[0] - 1e-6:
        return None
    bone_quaternions = sample_bones(reader, obj, target, target.chain, np.array([time]))
    orientation = rotations.expmap_to_rotmat(target.to_model(bone_quaternions)[:, 0])
    position = target.root_position(anim.sample_location(reader, root, np.array([time])))
    return position[0], orientation[0]


def root_bone(obj, target):
    return obj.pose.bones[target.rig.names[target.root_bone]]


def sample_bones(reader, obj, target, bones, times):
    """Pose quaternions (T, N, 4) of the given rig bones from their curves (identity elsewhere)."""
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(times), len(target.rig.names), 1))
    bones = list(bones)
    if bones:
        q[:, bones] = anim.sample_bone_rotations(reader, [obj.pose.bones[target.rig.names[b]] for b in bones], times)
    return q


def keyed_range(obj, target, doing="extend"):
    """(first, last) key frame of the mapped bones' own rotation and location curves (a Rigify
    rig: of the whole action): a stale curve, an object key or another bone's late key neither
    starts the prediction late nor makes it observe a frozen pose."""
    if target.is_rigify:
        return tuple(obj.animation_data.action.curve_frame_range)
    reader = anim.ChannelReader(obj)
    bones = [obj.pose.bones[target.rig.names[b]] for b in target.mapped]
    ranges = [reader.keyed_range(pb, [anim.rotation_property(pb), ("location", 3)]) for pb in bones]
    ranges = [r for r in ranges if r is not None]
    if not ranges:
        raise PVREDError(f"{obj.name}: none of the {len(target.mapped)} mapped bones has keys to {doing}")
    first, last = min(r[0] for r in ranges), max(r[1] for r in ranges)
    if not (math.isfinite(first) and math.isfinite(last)):
        raise PVREDError(f"{obj.name}: a mapped bone has a key at a frame that is not a finite number")
    return first, last


def observation_end(obj, target, mf, observed, start, step, scene, observe_range=None):
    """(the scene frame of the last observed frame, the number of observed model frames, the
    number of model frames the action holds up to that frame).

    observed (None: the model's training length) is the most the call observes; an action that
    holds less is observed whole, down to the model's shortest length (its file's observed_min,
    else registry.MIN_OBSERVED), below which the call is refused. The action's extent is that of the
    mapped bones' keys."""
    longest = int(mf.meta["observed_length"]) if observed is None else observed
    shortest = min(longest, registry.shortest_observed(mf))
    first_key, last_key = keyed_range(obj, target)
    end = float(last_key) if start == "end" else float(scene.frame_current)
    begins = "the action starts"
    if observe_range is not None:  # only the range's keys are observed
        if observe_range[1] > last_key + 1e-6:
            raise PVREDError(f"{obj.name}: the observed range ends at frame {observe_range[1]:g}, after the mapped "
                             f"bones' last key ({last_key:g}): end it at or before that frame")
        if observe_range[0] > first_key:
            begins = "the observed range starts"
        first_key, end = max(first_key, observe_range[0]), observe_range[1]
    available = int(math.floor((end - first_key) / step + 1e-6)) + 1
    if available < shortest:
        fps = mf.meta["fps"]
        raise PVREDError(f"{obj.name}: the model needs at least {shortest / fps:.2g} s of motion up to frame "
                         f"{end:g} ({step * (shortest - 1) + 1:.0f} frames), {begins} at frame {first_key:g}: key "
                         f"more frames before it, or extend from a later frame")
    return end, min(longest, available), available


def animated_free_bones(obj, target, reader):
    """Pose bones outside the mapping that have curves of their own."""
    mapped_names = {target.rig.names[b] for b in target.mapped}
    return [pb for pb in obj.pose.bones if pb.name not in mapped_names
            and any(reader.is_animated(pb, prop, size) for prop, size in channels(pb))]


def channels(pose_bone):
    """The animatable transform channels of a pose bone: its rotation (own mode), location, scale."""
    return (anim.rotation_property(pose_bone), ("location", 3), ("scale", 3))
