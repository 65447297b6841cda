"""Reading pose-bone channels from F-curves and writing keys in bulk (Blender layer).

Reads evaluate F-curves at (fractional) frames, never `frame_set`: it does not touch the scene
and does not depend on the rest of the depsgraph. Writes use `keyframe_points.add` +
`foreach_set`, about 20x faster than one `keyframe_insert` per key (bench/blender_bench.py
measures the ratio). `foreach_set` needs the full 2N-long array, and the new points sit at (0, 0)
until `fc.update()` recomputes them: write_keys reads every point, fills the tail, writes all.
"""
import math

import bpy
import mathutils
import numpy as np

from . import compat
from .core import bezier, rotations
from .core.errors import PVREDError

ROTATION_PATHS = {"QUATERNION": ("rotation_quaternion", 4), "AXIS_ANGLE": ("rotation_axis_angle", 4)}


class ChannelReader:
    """Evaluates the object's F-curves by (data path, index), falling back to the static value."""

    def __init__(self, obj):
        self.obj = obj
        self.curves = {(fc.data_path, fc.array_index): fc for fc in compat.action_fcurves(obj)}

    def channel(self, owner, prop, index, frames):
        fc = self.curves.get((owner.path_from_id(prop), index))
        if fc is None:
            return np.full(len(frames), float(getattr(owner, prop)[index]))
        return np.array([fc.evaluate(float(f)) for f in frames])

    def is_animated(self, owner, prop, size):
        return any((owner.path_from_id(prop), i) in self.curves for i in range(size))

    def keyed_range(self, owner, props):
        """(first, last) key frame over the named properties of one bone, or None."""
        lo, hi = math.inf, -math.inf
        for prop, size in props:
            for i in range(size):
                fc = self.curves.get((owner.path_from_id(prop), i))
                if fc is not None and len(fc.keyframe_points):
                    a, b = fc.range()
                    lo, hi = min(lo, a), max(hi, b)
        return None if lo == math.inf else (lo, hi)


def rotation_property(pose_bone):
    mode = pose_bone.rotation_mode
    return ROTATION_PATHS.get(mode, ("rotation_euler", 3))


def sample_rotations(reader, pose_bone, frames):
    """The bone's local rotation as quaternions (F, 4) at frames, whatever its rotation mode."""
    return sample_bone_rotations(reader, [pose_bone], frames)[:, 0]


def channel_quaternions(mode, values):
    """Values (F, size) of a bone's rotation channel in rotation mode `mode` -> quaternions (F, 4)
    (not normalised)."""
    values = np.asarray(values, dtype=np.float64)
    if mode == "QUATERNION":
        return values
    if mode == "AXIS_ANGLE":
        return np.array([tuple(mathutils.Quaternion(r[1:], r[0])) for r in values])
    return np.array([tuple(mathutils.Euler(r, mode).to_quaternion()) for r in values])


def sample_bone_rotations(reader, pose_bones, frames):
    """Local rotations of several bones as quaternions (F, N, 4): curves are evaluated per bone,
    the checks, normalisation and hemisphere continuity run once over all of them."""
    q = np.empty((len(frames), len(pose_bones), 4))
    for n, pb in enumerate(pose_bones):
        prop, size = rotation_property(pb)
        v = np.array([reader.channel(pb, prop, i, frames) for i in range(size)]).T
        if not np.all(np.isfinite(v)):
            raise PVREDError(f"bone {pb.name}: its {prop} curves give NaN or infinite values")
        q[:, n] = channel_quaternions(pb.rotation_mode, v)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-9):
        bad = pose_bones[int(np.flatnonzero((norm < 1e-9).any(axis=0))[0])]
        raise PVREDError(f"bone {bad.name}: zero-length rotation quaternion in its curves")
    return rotations.quat_continuity(q / norm)


def sample_location(reader, pose_bone, frames):
    v = np.stack([reader.channel(pose_bone, "location", i, frames) for i in range(3)], axis=-1)
    if not np.all(np.isfinite(v)):
        raise PVREDError(f"bone {pose_bone.name}: its location curves give NaN or infinite values")
    return v


def curve_index(obj):
    """{(data path, index): F-curve} of the object's action: one pass instead of a search per channel."""
    return {(fc.data_path, fc.array_index): fc for fc in compat.action_fcurves(obj)}


def append_keys(kp, frames, values, key_type=None, typed=None):
    """Add keys to a curve in bulk, at the end of its points (the next fc.update() sorts them, so
    they may fall between its keys: Fill Gap's do); the last
    `typed` of them (all by default) get keyframe type `key_type` (not insert(keyframe_type=):
    3.4 makes "JITTER" a Moving Hold there)."""
    n_old = len(kp)
    kp.add(len(frames))
    co = np.empty(2 * len(kp), dtype=np.float32)
    kp.foreach_get("co", co)
    co[2 * n_old::2] = frames
    co[2 * n_old + 1::2] = values
    kp.foreach_set("co", co)
    if key_type is not None:
        types = np.empty(len(kp), dtype=np.int32)
        kp.foreach_get("type", types)
        types[len(kp) - (len(frames) if typed is None else typed):] = \
            bpy.types.Keyframe.bl_rna.properties["type"].enum_items[key_type].value
        kp.foreach_set("type", types)


def write_keys(obj, pose_bone, prop, frames, values, replace_after=None, replace_range=None, curves=None,
               hold_at=None, key_type=None):
    """Keys for each component of pose_bone.<prop>: values (F, size) at frames, in bulk.

    replace_after: remove this channel's keys after that frame first;
    replace_range: (lo, hi) remove keys inside it first.
    curves: a curve_index() to look channels up in (kept up to date with created curves).
    hold_at: the frame up to which the channel must look as before (the observed window's end):
    a channel without keys, or whose keys end earlier, first gets a key there holding what it
    showed (the segment up to it made constant), and the last old key's automatic handles are
    frozen, so the new keys cannot reshape any earlier frame. Where keys after hold_at were
    removed first (start="current" between two keys), the Bezier segment across hold_at is cut
    there (core/bezier.py): the key at hold_at and the kept key before it get the handles that
    play its first part exactly as before.
    key_type: the keyframe type of the new keys at `frames` (the hold key stays a plain keyframe).
    Returns the number of old keys removed (replace_after, replace_range).
    """
    frames = np.asarray(frames, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    path = pose_bone.path_from_id(prop)
    curves = curve_index(obj) if curves is None else curves
    static = list(pose_bone.path_resolve(prop)) if hold_at is not None else None
    n_removed = 0
    for i in range(values.shape[1]):
        fc = curves.get((path, i))
        channel_frames, channel_values = frames, values[:, i]
        if hold_at is not None:
            held = float(fc.evaluate(hold_at)) if fc is not None and len(fc.keyframe_points) else float(static[i])
        if fc is None:
            fc = curves[(path, i)] = compat.new_fcurve(obj, path, i, pose_bone.name)
        kp = fc.keyframe_points
        cut, baked, n_gone = _remove_old_keys(fc, replace_after, replace_range, hold_at)
        removed = n_gone > 0
        n_removed += n_gone
        n_old = len(kp)
        if hold_at is not None and (not n_old or kp[n_old - 1].co[0] < hold_at - SAME_FRAME) and frames[0] > hold_at:
            channel_frames = np.concatenate([baked[0], [hold_at], frames])
            channel_values = np.concatenate([baked[1], [held], values[:, i]])
        if hold_at is not None and n_old:
            last = kp[n_old - 1]
            if last.co[0] < hold_at - SAME_FRAME and not removed:
                # it played on to hold_at as its extrapolation: constant, or a straight line
                last.interpolation = "LINEAR" if fc.extrapolation == "LINEAR" else "CONSTANT"
            _freeze_handles(last, channel_frames[0], channel_values[0])
        append_keys(kp, channel_frames, channel_values, key_type, typed=len(frames))
        hold = n_old + len(baked[0])  # the hold key's index, where there is one
        if len(baked[0]):  # the kept key and the baked frames play as straight lines between them
            for k in range(n_old - 1, hold):
                kp[k].interpolation = "LINEAR"
        if cut is not None:  # both sides of the hold key as the old segment played
            last, key = kp[n_old - 1], kp[hold]
            last.handle_right_type = "FREE"
            last.handle_right = tuple(cut[0])
            key.handle_left_type = "FREE"
            key.handle_left = tuple(cut[1])
            _aim_right_handle(key, frames[0], values[0, i])
        fc.update()  # recompute the new keys' auto handles (every version has it)
    return n_removed


def _remove_old_keys(fc, replace_after, replace_range, hold_at):
    """Remove the channel's keys after replace_after (or inside replace_range); returns (the cut
    of the old segment across hold_at, the frames baked to keep it playing (_across_hold), the
    number of keys removed)."""
    kp = fc.keyframe_points
    cut, baked = None, ([], [])
    if (replace_after is None and replace_range is None) or not len(kp):
        return cut, baked, 0
    old = np.empty(2 * len(kp), dtype=np.float32)
    kp.foreach_get("co", old)
    t = old[0::2]
    doomed = t > replace_after + 1e-6 if replace_range is None else \
        (t >= replace_range[0] - 1e-6) & (t <= replace_range[1] + 1e-6)
    first = int(np.argmax(doomed)) if doomed.any() else 0
    if hold_at is not None and replace_range is None and first > 0 and t[first - 1] < hold_at - SAME_FRAME:
        cut, baked = _across_hold(fc, kp[first - 1], kp[first], hold_at)
    for k in np.flatnonzero(doomed)[::-1]:  # the API removes one key at a time
        kp.remove(kp[int(k)], fast=True)
    return cut, baked, int(np.count_nonzero(doomed))


SAME_FRAME = 0.01  # keys closer than this are one frame's (Blender 5.0's fc.update() merges them)


def _across_hold(fc, kept, removed, hold_at):
    """How the segment from the kept key to the first removed one keeps playing up to hold_at, where
    a hold key goes: (cut, baked). A Bezier segment is cut there (core/bezier.py): cut = (the kept
    key's right handle, the hold key's left handle), both fixed. Constant and linear segments need
    nothing. Any other (an easing type such as Sine or Back, or handles Blender's frame axis runs
    back on) cannot be cut: its whole frames before hold_at are baked, baked = (frames, values) of
    extra keys, joined by straight lines, so every whole frame plays as before."""
    if kept.interpolation in ("CONSTANT", "LINEAR"):
        return None, ([], [])
    if kept.interpolation == "BEZIER":
        points = (kept.co, kept.handle_right, removed.handle_left, removed.co)
        if bezier.frame_axis_runs_forward(*points):
            return bezier.split_at_frame(*points, hold_at)[:2], ([], [])
    frames = np.arange(math.floor(kept.co[0]) + 1.0, hold_at - SAME_FRAME, 1.0)
    frames = frames[frames > kept.co[0] + SAME_FRAME]
    return None, (frames, np.array([fc.evaluate(float(f)) for f in frames]))


def _freeze_handles(last, next_frame, next_value):
    """The last old key's automatic handles made fixed, so that the keys added after it change no
    earlier frame: the left one where it is (it shapes the segment before the key), the right one
    (which shapes only the new segment after it) pointing at the next key, a third of the way.
    Where it stayed where it was, a last key's flat or stale handle, Blender's auto handles of the
    new keys, solved together with it (F-curve auto smoothing "Continuous Acceleration", the
    default), bent the first new segment: a jump at the seam when keys are sparse (key_every 3)."""
    if last.handle_left_type in ("AUTO", "AUTO_CLAMPED"):
        left = tuple(last.handle_left)
        last.handle_left_type = "FREE"
        last.handle_left = left
    if last.handle_right_type in ("AUTO", "AUTO_CLAMPED"):
        _aim_right_handle(last, next_frame, next_value)


def _aim_right_handle(key, next_frame, next_value):
    """A fixed right handle on the straight line to the next key, a third of the way."""
    x, y = float(key.co[0]), float(key.co[1])
    gap = float(next_frame) - x
    key.handle_right_type = "FREE"
    key.handle_right = (x + gap / 3.0, y + (float(next_value) - y) / 3.0) if gap > 1e-6 else (x, y)


def rotation_values(pose_bone, q, previous):
    """Quaternions (F, 4) as values of the bone's own rotation channel: (property, (F, size)).
    Euler bones stay Euler (each frame's angles the closest to the previous frame's, starting from
    `previous`, the channel's value before the first), axis-angle bones axis-angle, so every other
    action of the armature, which keys the bone in that mode, keeps playing."""
    prop, size = rotation_property(pose_bone)
    mode = pose_bone.rotation_mode
    if mode == "QUATERNION":
        return prop, np.asarray(q)
    out = np.empty((len(q), size))
    compat_euler = mathutils.Euler(tuple(previous), mode) if mode not in ("AXIS_ANGLE",) else None
    for f, quat in enumerate(q):
        quat = mathutils.Quaternion(tuple(quat))
        if mode == "AXIS_ANGLE":
            axis, angle = quat.to_axis_angle()
            out[f] = (angle, *axis)
        else:
            compat_euler = quat.to_euler(mode, compat_euler)
            out[f] = tuple(compat_euler)
    return prop, out


def remove_channel(obj, pose_bone, prop, size):
    path = pose_bone.path_from_id(prop)
    for i in range(size):
        fc = compat.find_fcurve(obj, path, i)
        if fc is not None:
            compat.remove_fcurve(obj, fc)


def convert_to_quaternion(obj, reader, pose_bone):
    """Switch an Euler or axis-angle bone to quaternion keys without changing its motion:
    its rotation is sampled on every frame of its keyed range and keyed as quaternions."""
    if pose_bone.rotation_mode == "QUATERNION":
        return False
    prop, size = rotation_property(pose_bone)
    rng = reader.keyed_range(pose_bone, [(prop, size)])
    if rng is None:
        q = sample_rotations(reader, pose_bone, [0.0])[0]
        pose_bone.rotation_mode = "QUATERNION"
        pose_bone.rotation_quaternion = q.tolist()
        return True
    first, last = math.floor(rng[0]), math.ceil(rng[1])
    frames = np.arange(first, last + 1, dtype=np.float64)
    q = sample_rotations(reader, pose_bone, frames)
    remove_channel(obj, pose_bone, prop, size)
    pose_bone.rotation_mode = "QUATERNION"
    write_keys(obj, pose_bone, "rotation_quaternion", frames, q)
    return True


def _rotation_angles(pose_bone, a, b):
    """Degrees between rotations given as values of the bone's own rotation channel, (F, size) each."""
    qa, qb = (channel_quaternions(pose_bone.rotation_mode, v) for v in (a, b))
    dot = np.abs(np.sum(qa * qb, axis=-1)) / (np.linalg.norm(qa, axis=-1) * np.linalg.norm(qb, axis=-1))
    return np.degrees(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)))


def reduce_keys(obj, pose_bone, prop, frames, values, tolerance, curves=None, key_type=None, within=None):
    """Keep only the keys at `frames` (just written with `values`, (F, size)) that Blender's Bezier
    curves need to play them within `tolerance` (degrees for a rotation, Blender units for a
    location): the first and the last, then in each pass the frame the curves miss most between
    every two kept keys, until none is missed by more (the curves evaluated by Blender itself,
    auto-clamped handles). within: (first, last) when the keys fill a gap between old keys (only
    keys strictly between them are taken out), None when they follow the old keys. Returns the
    number of keys kept."""
    frames = np.asarray(frames, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    path = pose_bone.path_from_id(prop)
    curves = curve_index(obj) if curves is None else curves
    fcs = [curves[(path, i)] for i in range(values.shape[1])]
    keep = sorted({0, len(frames) - 1})
    while True:
        for i, fc in enumerate(fcs):
            kp = fc.keyframe_points
            for k in range(len(kp) - 1, -1, -1):  # the new keys out (sorted: stop at the old ones), the kept back in
                t = kp[k].co[0]
                if within is None and t < frames[0] - 1e-6:
                    break
                if within is None or within[0] + SAME_FRAME < t < within[1] - SAME_FRAME:
                    kp.remove(kp[k], fast=True)
            append_keys(kp, frames[keep], values[keep, i], key_type)
            fc.update()
        played = np.array([[fc.evaluate(f) for fc in fcs] for f in frames])
        if prop == "location":
            miss = np.linalg.norm(played - values, axis=-1)
        else:
            miss = _rotation_angles(pose_bone, played, values)
        # every stretch between kept keys that misses gets its worst frame (Douglas-Peucker order:
        # a few passes, not one per key)
        added = []
        for a, b in zip(keep[:-1], keep[1:]):
            if b - a > 1 and miss[a + 1:b].max() > tolerance:
                added.append(a + 1 + int(np.argmax(miss[a + 1:b])))
        if not added:
            return len(keep)
        keep = sorted(keep + added)
