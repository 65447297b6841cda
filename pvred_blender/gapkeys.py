"""Keys strictly inside a gap, with every frame outside it playing as before (Blender layer).

For each channel: a key at each end of the gap holding what the curve shows there (a segment
that crosses an end is cut there, core/bezier.py, so both halves play as the whole did), the keys
inside removed, the new ones added; the end keys' outer handles stay where they were and their
inner ones aim at the first and last new key. Any key outside the gap whose automatic handles
Blender would recompute differently afterwards (its auto smoothing solves runs of keys together)
is given back the handles it had, fixed.
"""
import numpy as np

from . import anim, compat
from .core import bezier

SAME_FRAME = anim.SAME_FRAME
AUTO = ("AUTO", "AUTO_CLAMPED")


def _keys(fc):
    kp = fc.keyframe_points
    co = np.empty(2 * len(kp), dtype=np.float64)
    kp.foreach_get("co", co)
    return co.reshape(-1, 2)


def _handles(kp):
    return [(tuple(k.handle_left), tuple(k.handle_right), k.handle_left_type, k.handle_right_type) for k in kp]


def _index_at(fc, frame):
    t = _keys(fc)[:, 0]
    hit = np.flatnonzero(np.abs(t - frame) < SAME_FRAME)
    return int(hit[0]) if len(hit) else None


def _fix(key, left=None, right=None):
    """The key's handles fixed (FREE), each where given or where it is."""
    left = tuple(key.handle_left) if left is None else tuple(left)
    right = tuple(key.handle_right) if right is None else tuple(right)
    key.handle_left_type = key.handle_right_type = "FREE"
    key.handle_left, key.handle_right = left, right


BAKE_STEP = 0.25  # frames: an eased segment across a gap's end is baked this finely


def _key_at(fc, frame, side):
    """A key at `frame` that changes nothing the curve plays on the gap's outer `side` ("before"
    the gap's first frame or "after" its last): an existing key, or a new one on the curve there,
    the segment it falls in cut in two (Bezier), or kept straight or constant. An eased segment
    (Sine, Back, ...) or a Bezier one that cannot be cut is baked on its outer part: keys every
    BAKE_STEP frames joined by straight lines, so every quarter frame plays as before."""
    if _index_at(fc, frame) is not None:
        return
    kp = fc.keyframe_points
    co = _keys(fc)
    value = float(fc.evaluate(frame))
    before = np.flatnonzero(co[:, 0] < frame)
    after = np.flatnonzero(co[:, 0] > frame)
    if not (len(before) and len(after)):  # before the first key or after the last: the extrapolation
        slope = 0.0
        if fc.extrapolation == "LINEAR":
            slope = float(fc.evaluate(frame + 1.0)) - value if len(after) else value - float(fc.evaluate(frame - 1.0))
        kp.insert(frame, value, options={"FAST"})
        _fix(kp[_index_at(fc, frame)], left=(frame - 1.0, value - slope), right=(frame + 1.0, value + slope))
        return
    ia = int(before[-1])
    a, b = kp[ia], kp[ia + 1]
    # Blender 3.4's insert recomputes its neighbours' automatic handles at once: both are read first
    a_handles, b_handles = (tuple(a.handle_left), tuple(a.handle_right)), (tuple(b.handle_left), tuple(b.handle_right))
    interpolation, cut = a.interpolation, None
    if interpolation == "BEZIER":
        points = (tuple(a.co), a_handles[1], b_handles[0], tuple(b.co))
        if bezier.frame_axis_runs_forward(*points):
            cut = bezier.split_at_frame(*points, frame)
    if interpolation in ("CONSTANT", "LINEAR") or cut is not None:
        kp.insert(frame, value, options={"FAST"})  # the array may move: keys are found again by index
        a, new, b = kp[ia], kp[ia + 1], kp[ia + 2]
        new.interpolation = interpolation
        if cut is not None:
            a_right, new_left, point, new_right, b_left = cut
            _fix(a, left=a_handles[0], right=a_right)
            _fix(b, left=b_left, right=b_handles[1])
            new.co = tuple(point)
            _fix(new, left=new_left, right=new_right)
        else:
            _fix(a, *a_handles)
            _fix(b, *b_handles)
        return
    lo, hi = (float(a.co[0]), frame) if side == "before" else (frame, float(b.co[0]))
    grid = np.arange(np.ceil(lo / BAKE_STEP) * BAKE_STEP, hi, BAKE_STEP)
    grid = grid[(grid > lo + SAME_FRAME) & (grid < hi - SAME_FRAME)]
    times = np.unique(np.concatenate([grid, [frame]]))
    values = [float(fc.evaluate(t)) for t in times]
    a_frame, b_frame = float(a.co[0]), float(b.co[0])
    for t, v in zip(times, values):
        kp.insert(float(t), v, options={"FAST"})
    for k in kp:
        if lo - SAME_FRAME <= k.co[0] < hi - SAME_FRAME:
            k.interpolation = "LINEAR"
    _fix(kp[_index_at(fc, a_frame)], *a_handles)
    _fix(kp[_index_at(fc, b_frame)], *b_handles)


def write_gap_keys(obj, pose_bone, prop, first, last, frames, values, curves=None, key_type=None):
    """Keys of pose_bone.<prop> at `frames` (all strictly between first and last), values (F, size);
    the curves play as before at every frame up to `first` and from `last` on. The new keys are
    left unselected. Returns the frames (rounded) of the old keys removed from inside the gap."""
    frames = np.asarray(frames, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    path = pose_bone.path_from_id(prop)
    curves = anim.curve_index(obj) if curves is None else curves
    shown = pose_bone.path_resolve(prop)
    static = list(shown) if hasattr(shown, "__len__") else [shown]  # a custom property is one number
    removed = set()
    for i in range(values.shape[1]):
        fc = curves.get((path, i))
        if fc is None or not len(fc.keyframe_points):
            if fc is None:
                fc = curves[(path, i)] = compat.new_fcurve(obj, path, i, pose_bone.name)
            for f in (first, last):  # the value it showed, held outside the gap
                k = fc.keyframe_points.insert(f, float(static[i]), options={"FAST"})
                _fix(k, left=(f - 1.0, static[i]), right=(f + 1.0, static[i]))
        kp = fc.keyframe_points
        original = {round(float(k.co[0]), 3): h for k, h in zip(kp, _handles(kp))}
        _key_at(fc, first, "before")
        _key_at(fc, last, "after")
        outside = _handles_to_keep(fc, original, first, last)
        t = _keys(fc)[:, 0]
        for k in np.flatnonzero((t > first + SAME_FRAME) & (t < last - SAME_FRAME))[::-1]:
            removed.add(round(float(t[k]), 3))
            kp.remove(kp[int(k)], fast=True)
        ka, kb = kp[_index_at(fc, first)], kp[_index_at(fc, last)]
        _fix(ka)
        _fix(kb)
        anim.aim_right_handle(ka, frames[0], values[0, i])
        x, y = float(kb.co[0]), float(kb.co[1])
        kb.handle_left = (x - (x - frames[-1]) / 3.0, y - (y - values[-1, i]) / 3.0)
        ka.interpolation = "BEZIER"
        _add_keys(kp, frames, values[:, i], key_type)
        fc.update()
        _restore_outside(fc, outside, first, last)
    return removed


def _handles_to_keep(fc, original, first, last):
    """[(frame, handles)] every key outside the gap must have after the write: as the cuts left
    them on the keys at and beside the gap's ends (a cut sets those on purpose), as they were
    (`original`) on every other key (Blender 3.4's insert may recompute a run of automatic handles)."""
    kp = fc.keyframe_points
    t = _keys(fc)[:, 0]
    at_first, at_last = _index_at(fc, first), _index_at(fc, last)
    beside = {round(float(t[k]), 3) for k in (at_first - 1, at_first, at_last, at_last + 1) if 0 <= k < len(t)}
    out = []
    for k, h in zip(kp, _handles(kp)):
        frame = round(float(k.co[0]), 3)
        out.append((float(k.co[0]), original[frame] if frame in original and frame not in beside else h))
    return out


def _add_keys(kp, frames, values, key_type):
    """Bezier keys with automatic handles at frames (sorted by the next update()), unselected: the
    next click's gap is not this one (gap_in_view reads the selection)."""
    n_old = len(kp)
    anim.append_keys(kp, frames, values, key_type)
    for k in range(n_old, len(kp)):
        kp[k].interpolation = "BEZIER"
        kp[k].handle_left_type = kp[k].handle_right_type = "AUTO_CLAMPED"
        kp[k].select_control_point = kp[k].select_left_handle = kp[k].select_right_handle = False


def _restore_outside(fc, before, first, last):
    """Keys outside the gap whose handles moved get them back, fixed (see the module docstring)."""
    changed = False
    by_frame = {round(t, 3): h for t, h in before if t < first - SAME_FRAME or t > last + SAME_FRAME}
    for key in fc.keyframe_points:
        h = by_frame.get(round(float(key.co[0]), 3))
        if h is None:
            continue
        moved = np.abs(np.subtract((*key.handle_left, *key.handle_right), (*h[0], *h[1]))).max()
        if moved > 1e-6:
            _fix(key, left=h[0], right=h[1])
            changed = True
    if changed:
        fc.update()
