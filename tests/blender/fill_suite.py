"""Fill Gap inside real Blender (run like suite.py, by tests/test_blender.py): the shipped CMU walk
keyed on real armatures, keys cut out of it, the gap filled.

The never-move checks: every bone's evaluated pose at every quarter frame up to the gap's first
frame and from its last frame on is unchanged (0.01 degrees, 0.1 mm), at 24, 30 and 60 fps (keys
at fractional frames), with gap ends on keys and between them, over Bezier, Linear, Constant and
eased segments, Euler bones, an unkeyed mapped bone and a second take.
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)  # a script Blender runs: the repository's packages from this checkout

import bpy
import numpy as np

from bench.inbetween import delete_keys_inside
from pvred_blender import api, compat, fill_call, preview
from tests import rig_conventions
from tests.blender.blender_helpers import (
    CMU_MODEL,
    H36M_CLIP,
    build_rig,
    checks_of,
    cmu_clip,
    cmu_rig,
    have_h36m_clip,
    old_frames_stay,
    refused,
    rigify_rig,
    run_as_script,
    set_fps,
    snapshot,
    world_heads,
)


def cut(obj, first, last):
    """Delete the keys strictly between first and last from every F-curve of the object's action."""
    delete_keys_inside(obj, first, last)


def outside_stays(obj, fill, first, last, end, takes=()):
    """fill() must leave every bone's pose at every quarter frame from 1 to `first` and from `last`
    to `end` as it was, and every other take as it played; returns fill()'s result."""
    quarter = np.concatenate([np.arange(1, first + 1e-9, 0.25), np.arange(last, end + 1e-9, 0.25)])
    return old_frames_stay(obj, fill, 1, end, takes, frames=quarter)


def _fill_at(fps):
    obj, end = cmu_rig(150, fps)
    first, last = round(0.3 * end), round(0.3 * end) + round(0.4 * fps)  # 0.4 s, on whole frames
    names = [pb.name for pb in obj.pose.bones]
    inside = np.arange(first + 1, last)
    truth = np.array([_heads_at(obj, names, f) for f in inside])
    cut(obj, first, last)
    blender = np.array([_heads_at(obj, names, f) for f in inside])
    s = outside_stays(obj, lambda: api.fill_gap(obj, first, last, model=CMU_MODEL), first, last, end)
    filled = np.array([_heads_at(obj, names, f) for f in inside])
    assert s["keys"] == len(inside) and s["method"] in ("network", "hermite"), s
    err = np.linalg.norm(filled - truth, axis=-1).mean()
    err_blender = np.linalg.norm(blender - truth, axis=-1).mean()
    assert err < err_blender, (fps, err, err_blender)  # the real walk: closer than Blender's curves
    return obj, first, last, end


def _heads_at(obj, names, frame):
    bpy.context.scene.frame_set(int(frame))
    return world_heads(obj, names)


def check_fill_gap_joins_the_walk_and_nothing_outside_moves_at_24_fps():
    _fill_at(24)


def check_fill_gap_joins_the_walk_and_nothing_outside_moves_at_30_fps():
    _fill_at(30)


def check_fill_gap_joins_the_walk_and_nothing_outside_moves_at_60_fps():
    _fill_at(60)


def check_the_seams_keep_position_and_velocity():
    """At both ends of the gap the bone heads' velocity (one frame's step) changes no more than
    it does from frame to frame in the walk itself."""
    obj, end = cmu_rig(150, 30)
    first, last = 20, 35
    names = [pb.name for pb in obj.pose.bones]
    cut(obj, first, last)
    api.fill_gap(obj, first, last, model=CMU_MODEL)
    heads = np.array([_heads_at(obj, names, f) for f in range(first - 6, last + 7)])
    v = np.diff(heads, axis=0)
    jump = np.linalg.norm(np.diff(v, axis=0), axis=-1).max(axis=-1)  # per frame, the worst bone
    seams = [5, 5 + (last - first)]  # the velocity change centred on frame `first`, on `last`
    typical = np.median(jump)
    assert all(jump[k] < 3 * typical + 1e-4 for k in seams), (jump[seams].tolist(), typical)


def check_gap_ends_between_keys_and_over_every_kind_of_segment_stay():
    """The gap starts and ends between keys; the segments crossing its ends are Bezier with fixed
    handles, Linear, Constant and eased (Sine) ones; an Euler bone keeps its mode and a second
    take keying bones in Euler keeps playing."""
    set_fps(24)
    obj = api.create_armature(CMU_MODEL, name="Sparse")
    bpy.context.view_layer.objects.active = obj
    api.keyframe_clip(obj, cmu_clip()[:240], CMU_MODEL, start_frame=1)
    for fc in compat.action_fcurves(obj):  # sparse keys, far apart: on frames 1, 11, 21, ...
        kp = fc.keyframe_points
        for k in range(len(kp) - 1, -1, -1):
            t = kp[k].co[0]
            if abs(t - round(t)) > 1e-3 or (round(t) - 1) % 10:
                kp.remove(kp[k], fast=True)
        fc.update()
    femur = obj.pose.bones["lfemur"]
    femur.rotation_mode = "XYZ"
    for f, angle in ((1, 0.0), (9, 0.5), (17, -0.3), (25, 0.2), (33, 0.4)):
        femur.rotation_euler = (angle, 0.1, 0.0)
        femur.keyframe_insert("rotation_euler", frame=f)
    kinds = {"ltibia": "LINEAR", "rtibia": "CONSTANT", "lhumerus": "SINE"}
    for name, kind in kinds.items():
        for fc in compat.action_fcurves(obj):
            if fc.data_path == obj.pose.bones[name].path_from_id("rotation_quaternion"):
                for kp in fc.keyframe_points:
                    kp.interpolation = kind
    for fc in compat.action_fcurves(obj):  # fixed handles on one bone
        if fc.data_path == obj.pose.bones["rhumerus"].path_from_id("rotation_quaternion"):
            for kp in fc.keyframe_points:
                kp.handle_left_type = kp.handle_right_type = "FREE"
    take = bpy.data.actions.new("EulerTake")
    own = obj.animation_data.action
    obj.animation_data.action = take
    for name in ("thorax", "rfemur"):
        pb = obj.pose.bones[name]
        pb.rotation_mode = "XYZ"
        for f, angle in ((1, 0.0), (20, 0.6), (40, -0.4)):
            pb.rotation_euler = (angle, 0.2, 0.0)
            pb.keyframe_insert("rotation_euler", frame=f)
    obj.animation_data.action = own
    first, last = 13.5, 27.5  # between keys
    s = outside_stays(obj, lambda: api.fill_gap(obj, first, last, model=CMU_MODEL), first, last, 60, [take])
    assert s["keys"] == 14, s
    assert femur.rotation_mode == "XYZ"
    assert compat.find_fcurve(obj, femur.path_from_id("rotation_euler"), 0) is not None


def check_one_segment_across_the_whole_gap_stays():
    """Every bone keyed only on frames 1, 40 and 80, the gap 10-30 inside the first segment: eased
    (Sine, Back), Bezier, Bezier whose handles reach past the next key (it cannot be cut), Linear
    and Constant segments keep every quarter frame outside the gap (each end read from the curve
    as it was); the keyed curve's slope matches on both sides of both ends."""
    obj, _ = cmu_rig(150, 30)
    for fc in compat.action_fcurves(obj):
        kp = fc.keyframe_points
        for k in range(len(kp) - 1, -1, -1):
            if kp[k].co[0] not in (1.0, 40.0, 75.0):
                kp.remove(kp[k], fast=True)
        fc.update()
    kinds = {"ltibia": "SINE", "rtibia": "BACK", "lfoot": "LINEAR", "rfoot": "CONSTANT", "lhumerus": "REACH"}
    for fc in compat.action_fcurves(obj):
        for name, kind in kinds.items():
            if fc.data_path == obj.pose.bones[name].path_from_id("rotation_quaternion"):
                for kp in fc.keyframe_points:
                    if kind == "REACH":  # handles reaching past the next key: Blender shortens them
                        kp.handle_left_type = kp.handle_right_type = "FREE"
                        kp.handle_right = (kp.co[0] + 60.0, kp.co[1] + 0.3)
                    else:
                        kp.interpolation = kind
        fc.update()
    outside_stays(obj, lambda: api.fill_gap(obj, 10, 30, model=CMU_MODEL), 10, 30, 75)
    path = obj.pose.bones["lfemur"].path_from_id("rotation_quaternion")
    fc = compat.find_fcurve(obj, path, 0)
    for frame in (10.0, 30.0):
        left = (fc.evaluate(frame) - fc.evaluate(frame - 0.01)) / 0.01
        right = (fc.evaluate(frame + 0.01) - fc.evaluate(frame)) / 0.01
        assert abs(left - right) < 0.02 + 0.2 * abs(left), (frame, left, right)


def check_a_bone_keyed_in_the_other_hemisphere_after_the_gap_is_met():
    """lfemur's quaternion keys negated from frame 30 on (the same rotations, the components'
    sign changed: imported mocap does this), the gap 20-40 across it: the fill's keys meet the
    key at 40 in its own sign, so its last keyed frame lies beside it, and the pose stays
    continuous there."""
    obj, _ = cmu_rig(150, 30)
    path = obj.pose.bones["lfemur"].path_from_id("rotation_quaternion")
    for k in range(4):
        fc = compat.find_fcurve(obj, path, k)
        for kp in fc.keyframe_points:
            if kp.co[0] >= 30:
                kp.co[1] = -kp.co[1]
                kp.handle_left[1], kp.handle_right[1] = -kp.handle_left[1], -kp.handle_right[1]
        fc.update()
    cut(obj, 20, 40)
    outside_stays(obj, lambda: api.fill_gap(obj, 20, 40, model=CMU_MODEL), 20, 40, 60)
    q = np.array([[compat.find_fcurve(obj, path, k).evaluate(f) for k in range(4)] for f in (38, 39, 40, 41)])
    assert np.abs(np.diff(q, axis=0)).max() < 0.1, q


def check_an_unkeyed_bone_and_refilling_a_filled_gap():
    """A mapped bone that was never keyed gets no keys; filling the same gap again (Reduce Keys,
    every second frame) changes nothing outside it either."""
    obj, end = cmu_rig(150, 30)
    from pvred_blender import anim
    anim.remove_channel(obj, obj.pose.bones["lhumerus"], "rotation_quaternion", 4)
    femur = obj.pose.bones["lfemur"].path_from_id("rotation_quaternion")
    compat.remove_fcurve(obj, compat.find_fcurve(obj, femur, 3))  # a keyed bone with one curve missing
    for fc in compat.action_fcurves(obj):
        for kp in fc.keyframe_points:
            kp.select_control_point = kp.select_left_handle = kp.select_right_handle = False
    cut(obj, 30, 50)
    outside_stays(obj, lambda: api.fill_gap(obj, 30, 50, model=CMU_MODEL), 30, 50, end)
    path = obj.pose.bones["lhumerus"].path_from_id("rotation_quaternion")
    assert compat.find_fcurve(obj, path, 0) is None
    assert len(compat.find_fcurve(obj, femur, 3).keyframe_points)  # the missing curve is keyed in the gap
    selected = [(fc.data_path, kp.co[0]) for fc in compat.action_fcurves(obj) for kp in fc.keyframe_points
                if kp.select_control_point or kp.select_left_handle or kp.select_right_handle]
    assert not selected, selected[:4]  # nothing was selected, nothing is: the next click reads the selection
    s = outside_stays(obj, lambda: api.fill_gap(obj, 30, 50, model=CMU_MODEL, reduce=1.0, key_every=2), 30, 50,
                      end)
    assert s["replaced"] > 0 and s["status"].endswith("(old keys replaced)"), s
    for fc in compat.action_fcurves(obj):  # everything selected stays so: a fill makes no choice of keys
        for kp in fc.keyframe_points:
            kp.select_control_point = kp.select_left_handle = kp.select_right_handle = True
    api.fill_gap(obj, 30, 50, model=CMU_MODEL)
    assert all(kp.select_control_point for fc in compat.action_fcurves(obj) for kp in fc.keyframe_points)


def check_bad_gaps_are_refused_in_one_line_and_change_nothing():
    obj, end = cmu_rig(150, 30)
    cut(obj, 30, 50)
    refused(lambda: api.fill_gap(obj, 50, 30, model=CMU_MODEL), "must come before its last")
    refused(lambda: api.fill_gap(obj, 30, 30.5, model=CMU_MODEL), "no whole frame lies between")
    refused(lambda: api.fill_gap(obj, 30, end + 20, model=CMU_MODEL), "no keys at or after frame")
    refused(lambda: api.fill_gap(obj, -200, 30, model=CMU_MODEL), "is 7.7 s long")
    refused(lambda: api.fill_gap(obj, 1, 200, model=CMU_MODEL), "fills at most 4 s")
    refused(lambda: api.fill_gap(obj, "a", 30, model=CMU_MODEL), "must be a frame number")
    refused(lambda: api.fill_gap(obj, 30, 50, model=CMU_MODEL, method="magic"), "method must be one of")
    refused(lambda: api.fill_gap(obj, 30, 50, model=CMU_MODEL, frames=3), "unknown setting 'frames'")
    bare = api.create_armature(CMU_MODEL, name="Bare")
    refused(lambda: api.fill_gap(bare, 30, 50, model=CMU_MODEL), "Bare has no action")
    compat.ensure_action(bare, "Empty")
    bare.keyframe_insert("location", frame=1)  # an object key: no bone is animated
    refused(lambda: api.fill_gap(bare, 30, 50, model=CMU_MODEL), "none of the mapped bones is animated")
    bpy.context.view_layer.objects.active = obj
    bpy.context.scene.frame_set(5)  # on a key, not in a gap
    refused(lambda: bpy.ops.pvred.fill_gap(), "frame 5 has a key")


def check_the_button_finds_the_gap_and_previews_it():
    """Fill Gap with no frames given fills the gap around the current frame, or between the two
    selected key frames; Preview Fill plays it until Discard puts the action back."""
    obj, end = cmu_rig(150, 30)
    bpy.context.view_layer.objects.active = obj
    cut(obj, 30, 50)
    bpy.context.scene.frame_set(40)
    assert api.gap_in_view(obj, 40) == (30.0, 50.0)
    before = snapshot(obj)
    assert bpy.ops.pvred.preview_fill() == {"FINISHED"}
    assert preview.pending(obj) is not None and not _same(snapshot(obj), before)
    preview.discard_preview(obj)
    assert _same(snapshot(obj), before)
    for fc in compat.action_fcurves(obj):  # select the keys at 60 and 70 only: that range is the gap
        for kp in fc.keyframe_points:
            kp.select_control_point = kp.co[0] in (60.0, 70.0)
    assert api.gap_in_view(obj, 5) == (60.0, 70.0)  # the frame on a key: the selection says which gap
    assert api.gap_in_view(obj, end + 5) == (60.0, 70.0)  # or past the keys
    assert api.gap_in_view(obj, 40) == (30.0, 50.0)  # the frame inside a gap: that gap, whatever is selected
    for fc in compat.action_fcurves(obj):  # many keys selected (as new keys come): no pair of ends
        for kp in fc.keyframe_points:
            kp.select_control_point = kp.co[0] >= 60
    refused(lambda: api.gap_in_view(obj, 5), "frame 5 has a key")
    refused(lambda: api.gap_in_view(obj, end + 5), "(to continue past the last key, use Extend Motion)")
    assert api.gap_in_view(obj, 40) == (30.0, 50.0)
    for fc in compat.action_fcurves(obj):  # the first and last keys: a pair of ends too far apart at 10 fps
        for kp in fc.keyframe_points:
            kp.select_control_point = kp.co[0] in (1.0, float(end))
    assert api.gap_in_view(obj, 5, None, 30.0) == (1.0, end)  # within Fill Gap's 4 s at 30 fps
    refused(lambda: api.gap_in_view(obj, 5, None, 10.0), "the selected keys span frames 1 to")
    scene = bpy.context.scene
    fps = scene.render.fps
    scene.render.fps = 10  # the same keys, now longer than Fill Gap fills: the button says it was the selection's
    refused(lambda: _click_inside(5), "select the keys at the two ends of one gap")
    scene.render.fps = fps
    for fc in compat.action_fcurves(obj):
        for kp in fc.keyframe_points:
            kp.select_control_point = kp.co[0] in (60.0, 70.0)
    assert outside_stays(obj, lambda: _click_inside(65), 60, 70, end) == {"FINISHED"}
    path = obj.pose.bones["lfemur"].path_from_id("rotation_quaternion")
    keys = [kp for kp in compat.find_fcurve(obj, path, 0).keyframe_points if 60 < kp.co[0] < 70]
    assert len(keys) == 9 and all(kp.type == compat.PREDICTED_KEY_TYPE for kp in keys), len(keys)


def check_the_button_keeps_fractional_end_keys_and_a_second_click_finds_its_own_gap():
    """The walk keyed every half frame (a 60 fps model in a 30 fps scene): the button fills between
    the keys at 30.5 and 49.5 and keeps them; a second click in another gap fills that one, not the
    keys the first left; with Selected Only only the selected bones' keys make the gap."""
    obj, end = cmu_rig(150, 30)
    bpy.context.view_layer.objects.active = obj
    for fc in compat.action_fcurves(obj):
        for kp in fc.keyframe_points:
            kp.select_control_point = kp.select_left_handle = kp.select_right_handle = False
    cut(obj, 30.5, 49.5)
    cut(obj, 60.5, 70.5)
    outside_stays(obj, lambda: _click_inside(40), 30.5, 49.5, 55)
    selected = [kp.co[0] for fc in compat.action_fcurves(obj) for kp in fc.keyframe_points
                if kp.select_control_point or kp.select_left_handle or kp.select_right_handle]
    assert not selected, selected[:5]  # the end keys the fill set stay as unselected as they were
    path = obj.pose.bones["lfemur"].path_from_id("rotation_quaternion")
    frames = [kp.co[0] for kp in compat.find_fcurve(obj, path, 0).keyframe_points]
    assert 30.5 in frames and 49.5 in frames and 31.0 in frames and 30.0 in frames, frames[55:70]
    assert api.gap_in_view(obj, 65) == (60.5, 70.5)
    outside_stays(obj, lambda: _click_inside(65), 60.5, 70.5, end)
    # Selected Only: a gap in the legs' keys alone, the rest keyed through it
    for name in ("lfemur", "ltibia"):
        compat.set_selected(obj.pose.bones[name], True)
    for fc in compat.action_fcurves(obj):
        if '"lfemur"' in fc.data_path or '"ltibia"' in fc.data_path:
            delete_keys_inside_curve(fc, 5, 15)
    bpy.context.scene.frame_set(10)
    refused(lambda: bpy.ops.pvred.fill_gap(), "frame 10 has a key")
    assert api.gap_in_view(obj, 10, ["lfemur", "ltibia"]) == (5.0, 15.0)
    refused(lambda: api.gap_in_view(obj, 10, []), "no bones selected: select the bones whose gap to fill")
    assert bpy.ops.pvred.fill_gap(selected_only=True) == {"FINISHED"}


def check_a_props_keys_do_not_split_the_bodys_gap():
    """A prop bone (in no mapping) keyed every 10 frames through the body's gap: the button fills
    the body's whole gap, not the stretch between two of the prop's keys."""
    obj, end = cmu_rig(150, 30)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    prop = obj.data.edit_bones.new("sword")
    prop.head, prop.tail, prop.parent = (0.0, 0.0, 0.0), (0.0, 0.3, 0.0), obj.data.edit_bones["rwrist"]
    bpy.ops.object.mode_set(mode="OBJECT")
    sword = obj.pose.bones["sword"]
    for f in range(1, int(end) + 1, 10):
        sword.rotation_quaternion = (1.0, 0.01 * f, 0.0, 0.0)
        sword.keyframe_insert("rotation_quaternion", frame=f)
    for fc in compat.action_fcurves(obj):
        if '"sword"' not in fc.data_path:
            delete_keys_inside_curve(fc, 24, 52)
    assert api.gap_in_view(obj, 40) == (24.0, 52.0), (api.gap_in_view(obj, 40), end)
    assert fill_call.gap_in_view(obj, 40) == (31.0, 41.0)  # counting every bone's keys, the prop's split it
    assert outside_stays(obj, lambda: _click_inside(40), 24, 52, end) == {"FINISHED"}


def delete_keys_inside_curve(fc, first, last):
    kp = fc.keyframe_points
    for k in range(len(kp) - 1, -1, -1):
        if first < kp[k].co[0] < last:
            kp.remove(kp[k], fast=True)
    fc.update()


def _click_inside(frame):
    """The button with no settings given, the current frame inside the gap."""
    bpy.context.scene.frame_set(frame)
    return bpy.ops.pvred.fill_gap()


def _same(a, b):
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def check_fill_gap_with_its_defaults_on_every_rig():
    """The button with its defaults (the gap around the current frame, Model Auto, automatic
    mapping) on the dataset armatures, a Mixamo-named rig, a CC_Base-named one and a generated
    Rigify rig: the gap's frames change, no frame outside it does."""
    set_fps(30)
    cmu = cmu_clip()[:150]
    cases = [("cmu", lambda: api.create_armature("cmu", "cmu_armature"), "cmu", cmu),
             ("mixamo", lambda: build_rig(rig_conventions.build("mixamo")[0], "Mannequin"), "cmu", cmu),
             ("cc_base", lambda: build_rig(rig_conventions.build("cc_base")[0], "CC"), "cmu", cmu)]
    if have_h36m_clip():
        from pvred_blender.core import clips, skeletons
        h36m = clips.read_clip(H36M_CLIP, skeletons.H36M.n_columns)[::2][:80]
        cases.insert(0, ("h36m", lambda: api.create_armature("h36m", "h36m_armature"), "h36m", h36m))
    cases.append(("rigify", rigify_rig, "cmu", cmu[:60]))  # its controls are keyed inside the gap
    for label, make, model, clip in cases:
        obj = make()
        bpy.context.view_layer.objects.active = obj
        end = api.keyframe_clip(obj, clip, model)
        middle = round(end * 0.3) + 4
        cut(obj, middle - 4, middle + 4)
        first, last = api.gap_in_view(obj, middle)  # the keys left on either side (fractional at 25 fps)
        inside = np.arange(first + 1, last, dtype=float)
        names = [pb.name for pb in obj.pose.bones]
        held = np.array([_heads_at(obj, names, f) for f in inside])
        result = outside_stays(obj, lambda m=middle: _click_inside(m), first, last, end)
        filled = np.array([_heads_at(obj, names, f) for f in inside])
        assert result == {"FINISHED"} and np.abs(filled - held).max() > 1e-3, (label, result)
        if label == "h36m":  # its in-between network is research-licensed: the status bar says so too
            s = api.fill_gap(obj, first, last)
            assert s["method"] == "network" and s["status"].endswith("(old keys replaced, research use only)"), s
        bpy.data.objects.remove(obj)


CHECKS = checks_of(globals())

if __name__ == "__main__":
    run_as_script(CHECKS)
