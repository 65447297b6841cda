"""Keys strictly inside a gap, with every frame outside it playing as before (Blender layer).

For each channel: a key at each end of the gap holding what the curve shows there (a segment
that crosses an end is cut there, core/bezier.py, so both halves play as the whole did), the keys
inside removed, the new ones added; the end keys' outer handles stay where they were and their
inner ones follow the curve's slope on the outer side. Any key outside the gap whose automatic
handles Blender recomputed differently (its auto smoothing solves runs of keys together; 3.4's
insert recomputes neighbours at once) is given back the handles it had, fixed. Every pass over a
curve's keys is a bulk foreach_get / foreach_set: an action holds thousands of keys per curve.
"""
import bpy
import numpy as np

from . import anim, compat
from .core import bezier

SAME_FRAME = anim.SAME_FRAME


def _keys(fc):
    return _array(fc.keyframe_points, "co", 2)


def _array(kp, prop, width=1, dtype=np.float32):
    """One keyframe property of every key, in bulk: (n,) or (n, width); floats come as float64.
    (Read as the property's own type, float32 or int: foreach_get then copies the buffer at once.)"""
    out = np.empty(len(kp) * width, dtype=dtype)
    kp.foreach_get(prop, out)
    out = out.astype(np.float64) if dtype == np.float32 else out
    return out.reshape(len(kp), width) if width > 1 else out


def _enum(prop, name):
    """The integer foreach_get / foreach_set use for a keyframe enum value."""
    return bpy.types.Keyframe.bl_rna.properties[prop].enum_items[name].value


def _handles(kp):
    """(frames (n,), left handles (n, 2), right handles (n, 2)) of every key."""
    return _array(kp, "co", 2)[:, 0], _array(kp, "handle_left", 2), _array(kp, "handle_right", 2)


def _matching(frames, others):
    """For each of `frames`, the index of the same frame in the sorted `others`, or -1."""
    if not len(others):
        return np.full(len(frames), -1)
    at = np.clip(np.searchsorted(others, frames - 1e-3), 0, len(others) - 1)
    return np.where(np.abs(others[at] - frames) < 1e-3, at, -1)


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
SLOPE_STEP = 0.01  # frames: the step the curve's slope at a gap's end is measured over


def _outer_part(fc, frame, side):
    """How the curve plays on the gap's outer `side` of `frame` ("before" the gap's first frame,
    "after" its last), read before anything changes (so the two ends of one segment spanning the
    whole gap are both read from the curve as it was): None where a key is there already, else a
    dict for _key_at. A Bezier segment is cut there; a straight or constant one gets a key on it;
    an eased one (Sine, Back, ...) or a Bezier one that cannot be cut is baked on its outer part,
    keys every BAKE_STEP frames joined by straight lines; past the first or last key, the
    extrapolation is kept."""
    if _index_at(fc, frame) is not None:
        return None
    kp = fc.keyframe_points
    co = _keys(fc)
    part = {"frame": frame, "side": side, "value": float(fc.evaluate(frame))}
    before, after = np.flatnonzero(co[:, 0] < frame), np.flatnonzero(co[:, 0] > frame)
    if not (len(before) and len(after)):
        slope = 0.0
        if fc.extrapolation == "LINEAR":
            v = part["value"]
            slope = float(fc.evaluate(frame + 1.0)) - v if len(after) else v - float(fc.evaluate(frame - 1.0))
        return dict(part, kind="extrapolation", slope=slope)
    a, b = kp[int(before[-1])], kp[int(after[0])]
    # the outer key's handles, as they are (Blender 3.4's insert recomputes a neighbour's at once)
    outer = a if side == "before" else b
    part.update(outer_frame=float(outer.co[0]), outer_handles=(tuple(outer.handle_left), tuple(outer.handle_right)),
                interpolation=a.interpolation)
    if a.interpolation in ("CONSTANT", "LINEAR"):
        return dict(part, kind="plain")
    if a.interpolation == "BEZIER":
        points = (tuple(a.co), tuple(a.handle_right), tuple(b.handle_left), tuple(b.co))
        if bezier.frame_axis_runs_forward(*points):
            return dict(part, kind="cut", cut=bezier.split_at_frame(*points, frame))
    lo, hi = (float(a.co[0]), frame) if side == "before" else (frame, float(b.co[0]))
    grid = np.arange(np.ceil(lo / BAKE_STEP) * BAKE_STEP, hi, BAKE_STEP)
    times = np.unique(np.concatenate([grid[(grid > lo + SAME_FRAME) & (grid < hi - SAME_FRAME)], [frame]]))
    return dict(part, kind="bake", times=times, values=[float(fc.evaluate(t)) for t in times], span=(lo, hi))


def _key_at(fc, part):
    """Put the key _outer_part read: only the gap's outer side is set (the inner one is the fill's)."""
    if part is None:
        return
    kp = fc.keyframe_points
    frame, value = part["frame"], part["value"]
    if part["kind"] == "extrapolation":
        slope = part["slope"]
        kp.insert(frame, value, options={"FAST"})
        _fix(kp[_index_at(fc, frame)], left=(frame - 1.0, value - slope), right=(frame + 1.0, value + slope))
        return
    if part["kind"] == "bake":
        for t, v in zip(part["times"], part["values"]):
            kp.insert(float(t), v, options={"FAST"})
        lo, hi = part["span"]
        t, kinds = _keys(fc)[:, 0], _array(kp, "interpolation", dtype=np.int32)
        kinds[(t >= lo - SAME_FRAME) & (t < hi - SAME_FRAME)] = _enum("interpolation", "LINEAR")
        kp.foreach_set("interpolation", kinds)
    else:
        kp.insert(frame, value, options={"FAST"})  # the array may move: keys are found again by index
        new = kp[_index_at(fc, frame)]
        if part["kind"] == "cut":
            a_right, new_left, point, new_right, b_left = part["cut"]
            new.co = tuple(point)
            if part["side"] == "before":
                _fix(new, left=new_left)
                _fix(kp[_index_at(fc, part["outer_frame"])], left=part["outer_handles"][0], right=a_right)
            else:
                _fix(new, right=new_right)
                _fix(kp[_index_at(fc, part["outer_frame"])], left=b_left, right=part["outer_handles"][1])
        if part["side"] == "after":
            new.interpolation = part["interpolation"]  # the segment from `last` on plays as it did
    if part["kind"] != "cut":
        _fix(kp[_index_at(fc, part["outer_frame"])], *part["outer_handles"])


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
        was_selected = (np.zeros(0), np.zeros((0, len(SELECTION)), dtype=bool)) if fc is None else \
            (_keys(fc)[:, 0], _selection(fc.keyframe_points))
        if fc is None or not len(fc.keyframe_points):
            if fc is None:
                fc = curves[(path, i)] = compat.new_fcurve(obj, path, i, pose_bone.name)
            for f in (first, last):  # the value it showed, held outside the gap
                k = fc.keyframe_points.insert(f, float(static[i]), options={"FAST"})
                _fix(k, left=(f - 1.0, static[i]), right=(f + 1.0, static[i]))
        kp = fc.keyframe_points
        original = _handles(kp)
        # the curve's slopes on the outer sides of the gap's ends: the end keys' inner handles
        # follow them, so the keyed curve's velocity is continuous there too
        slopes = ((float(fc.evaluate(first)) - float(fc.evaluate(first - SLOPE_STEP))) / SLOPE_STEP,
                  (float(fc.evaluate(last + SLOPE_STEP)) - float(fc.evaluate(last))) / SLOPE_STEP)
        parts = _outer_part(fc, first, "before"), _outer_part(fc, last, "after")
        for part in parts:
            _key_at(fc, part)
        outside = _handles_to_keep(fc, original, first, last)
        t = _keys(fc)[:, 0]
        for k in np.flatnonzero((t > first + SAME_FRAME) & (t < last - SAME_FRAME))[::-1]:
            removed.add(round(float(t[k]), 3))
            kp.remove(kp[int(k)], fast=True)
        ka, kb = kp[_index_at(fc, first)], kp[_index_at(fc, last)]
        reach_a, reach_b = (frames[0] - first) / 3.0, (last - frames[-1]) / 3.0
        _fix(ka, right=(first + reach_a, float(ka.co[1]) + slopes[0] * reach_a))
        _fix(kb, left=(last - reach_b, float(kb.co[1]) - slopes[1] * reach_b))
        ka.interpolation = "BEZIER"
        _add_keys(kp, frames, values[:, i], key_type)
        fc.update()
        _restore_outside(fc, outside, first, last)
        _restore_selection(kp, *was_selected, first, last)
    return removed


SELECTION = ("select_control_point", "select_left_handle", "select_right_handle")


def _selection(kp):
    """(n, 3) bool: each key's point and handles selected."""
    return np.stack([_array(kp, prop, dtype=bool) for prop in SELECTION], axis=-1)


def _restore_selection(kp, frames, selected, first, last):
    """Every key outside the gap (first, last) at one of the old keys' `frames` selected as it was
    (`selected`, _selection), every other key unselected (all selected where every old key was):
    inserting the end keys selects them, and the next click reads the selection (gap_in_view),
    so a fill must not leave its gap's ends selected, nor make a choice the animator did not."""
    if len(selected) and selected.all():
        now = np.ones((len(kp), len(SELECTION)), dtype=bool)
    else:
        outside = (frames <= first + SAME_FRAME) | (frames >= last - SAME_FRAME)
        frames, selected = frames[outside], selected[outside]
        was = _matching(_array(kp, "co", 2)[:, 0], frames)
        now = np.zeros((len(kp), len(SELECTION)), dtype=bool)
        now[was >= 0] = selected[was[was >= 0]]
    for k, prop in enumerate(SELECTION):
        kp.foreach_set(prop, np.ascontiguousarray(now[:, k]))


def _handles_to_keep(fc, original, first, last):
    """(frames, left, right handles) every key must have outside the gap after the write: as the
    cuts left them on the keys at and beside the gap's ends (a cut sets those on purpose), as they
    were (`original`, _handles) on every other key."""
    frames, left, right = _handles(fc.keyframe_points)
    at_first, at_last = _index_at(fc, first), _index_at(fc, last)
    beside = np.zeros(len(frames), dtype=bool)
    beside[[k for k in (at_first - 1, at_first, at_last, at_last + 1) if 0 <= k < len(frames)]] = True
    was = _matching(frames, original[0])
    keep = (was >= 0) & ~beside
    left[keep], right[keep] = original[1][was[keep]], original[2][was[keep]]
    return frames, left, right


def _add_keys(kp, frames, values, key_type):
    """Bezier keys with automatic handles at frames (sorted by the next update()); their selection
    is _restore_selection's, after the whole write."""
    n_old = len(kp)
    anim.append_keys(kp, frames, values, key_type)
    for prop, value in (("interpolation", _enum("interpolation", "BEZIER")),
                        ("handle_left_type", _enum("handle_left_type", "AUTO_CLAMPED")),
                        ("handle_right_type", _enum("handle_right_type", "AUTO_CLAMPED"))):
        array = _array(kp, prop, dtype=np.int32)
        array[n_old:] = value
        kp.foreach_set(prop, array)


def _restore_outside(fc, expected, first, last):
    """Keys outside the gap whose handles moved get `expected`'s (_handles_to_keep) back, fixed."""
    kp = fc.keyframe_points
    frames, left, right = _handles(kp)
    was = _matching(frames, expected[0])
    outside = (was >= 0) & ((frames < first - SAME_FRAME) | (frames > last + SAME_FRAME))
    want_left, want_right = left.copy(), right.copy()
    want_left[outside], want_right[outside] = expected[1][was[outside]], expected[2][was[outside]]
    moved = np.abs(np.concatenate([want_left - left, want_right - right], axis=1)).max(axis=1) > 1e-6
    if not moved.any():
        return
    for prop in ("handle_left_type", "handle_right_type"):
        types = _array(kp, prop, dtype=np.int32)
        types[moved] = _enum(prop, "FREE")
        kp.foreach_set(prop, types)
    kp.foreach_set("handle_left", want_left.astype(np.float32).ravel())
    kp.foreach_set("handle_right", want_right.astype(np.float32).ravel())
    fc.update()
