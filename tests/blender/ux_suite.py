"""Animator options of Extend Motion in real Blender (3.4, bpy 4.5, bpy 5.0): selected bones only,
root in place, blend, observed range, keyframe type and marker; run like suite.py:
    BLENDER_PYTHON tests/blender/ux_suite.py OUT.json [check ...]"""
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)  # a script Blender runs: the repository's packages from this checkout

import bpy
import numpy as np

from pvred_blender import api, compat
from pvred_blender.core.errors import PVREDError
from tests.blender.blender_helpers import (
    CMU_MODEL,
    SAMPLE_BVH,
    Skip,
    all_curves,
    checks_of,
    cmu_clip,
    cmu_rig,
    default_sidebar_width,
    drawn,
    evaluated_pose,
    import_bvh,
    labels_cut,
    pose_change,
    refused,
    run_as_script,
    set_fps,
)


def _keys(obj, bone, prop="rotation_quaternion", index=0):
    fc = compat.find_fcurve(obj, obj.pose.bones[bone].path_from_id(prop), index)
    return [] if fc is None else list(fc.keyframe_points)


def check_selected_bones_only_keys_those_and_nothing_else():
    obj, last = cmu_rig(70)
    before = all_curves()
    s = api.extend_motion(obj, 10, model=CMU_MODEL, bones=["lfemur", "ltibia"])
    assert s["keyed_bones"] == ["lfemur", "ltibia"] and s["report"].startswith("Extended 2 of the 38 mapped bones")
    assert s["status"].startswith("Extended 2 of 38 bones by 0.") and "38 bones" not in s["report"].replace(
        "of the 38 mapped", ""), s["report"]  # no line contradicts itself
    after = all_curves()
    changed = {k[1].split('"')[1] for k in after if k not in before or not np.array_equal(before[k], after[k])}
    assert changed == {"lfemur", "ltibia"}, changed
    assert _keys(obj, "lfemur")[-1].co[0] == math.floor(last) + 10
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, bones=["Nope"]), "has no bone 'Nope'")
    # the operator's option takes the selected pose bones
    for pb in obj.pose.bones:
        compat.set_selected(pb, pb.name == "rfemur")
    bpy.context.view_layer.objects.active = obj
    r = bpy.ops.pvred.extend_motion(model="FILE", model_path=CMU_MODEL, frames=5, selected_only=True)
    assert r == {"FINISHED"}, r
    # after the mapped bones' last key (lfemur's, at last + 10): rfemur alone gets 5 more
    assert _keys(obj, "rfemur")[-1].co[0] == last + 15 and _keys(obj, "lfemur")[-1].co[0] == last + 10


def _assign(obj, action):
    """Play `action` (a copy of the object's own) in its slot."""
    obj.animation_data.action = action
    compat.assign_slot(obj, action)
    assert compat.action_fcurves(obj), action.name


def _root_path(obj, frames, root="root"):
    pos = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        pos.append(tuple(obj.matrix_world @ obj.pose.bones[root].head))
    return np.array(pos)


def check_root_in_place_keeps_the_character_on_the_spot():
    obj, last = cmu_rig(100)
    frames = np.arange(last, last + 31)
    walk = obj.animation_data.action.copy()
    s = api.extend_motion(obj, 30, model=CMU_MODEL, root_motion="in_place")
    assert "root kept in place" in s["report"], s["report"]
    spot = _root_path(obj, frames)
    assert np.abs(spot[:, :2] - spot[:1, :2]).max() < 1e-5  # Blender's ground plane (x, y)
    _assign(obj, walk)
    api.extend_motion(obj, 30, model=CMU_MODEL)
    walking = _root_path(obj, frames)
    assert np.linalg.norm(walking[-1, :2] - walking[0, :2]) > 0.2  # the default walks on (metres)
    np.testing.assert_allclose(spot[:, 2], walking[:, 2], atol=1e-5)  # the same height
    assert np.abs(walking[:, 2] - walking[0, 2]).max() < 1e-5  # held at the last observed one (no float, no sink)


def check_sparse_keys_continue_the_motion_at_the_seam():
    """key_every=3 on BVH motion as Blender's importer keys it (Linear keys whose handles were never
    computed): the root walks on between the new keys as with a key on every frame. (The last old
    key's stale handles, kept as they were, bent the first new segment: a jump of a frame's travel.)"""
    obj = import_bvh(SAMPLE_BVH)  # Skip in Debian's 3.4, whose importer cannot read BVH
    keep = obj.animation_data.action.copy()
    last = int(api.extend_motion(obj, 30, key_every=1)["first_frame"]) - 1
    frames = np.arange(last - 2, last + 13)
    dense = _root_path(obj, frames, "Hips")
    _assign(obj, keep)
    api.extend_motion(obj, 30, key_every=3)
    sparse = _root_path(obj, frames, "Hips")
    travel = np.linalg.norm(np.diff(dense, axis=0), axis=-1).mean()
    off = np.linalg.norm(sparse - dense, axis=-1).max()
    assert travel > 0 and off < 0.2 * travel, (off, travel)


def check_blend_after_the_last_key_keeps_moving():
    """Blend with nothing replaced eases from the motion continued, not from the held pose: the
    root walks on through the seam (from the held pose it stopped dead there, then lurched)."""
    obj, last = cmu_rig(100)
    frames = np.arange(last - 3, last + 8)
    s = api.extend_motion(obj, 30, model=CMU_MODEL, blend=0.3)
    assert "blended in over 0.3 s" in s["report"], s["report"]
    steps = np.linalg.norm(np.diff(_root_path(obj, frames), axis=0), axis=-1)
    before, after = steps[:3].mean(), steps[3:].min()
    assert before > 0 and 0.5 * before < after < 2.0 * before, steps


def check_blend_goes_from_the_old_motion_into_the_prediction():
    """start at the current frame over existing keys: the first new keys are near the old motion,
    those after the blend are the plain prediction."""
    obj, last = cmu_rig(100)
    bpy.context.scene.frame_set(70)
    keep = obj.animation_data.action.copy()
    plain_action = obj.animation_data.action.copy()
    _assign(obj, plain_action)
    api.extend_motion(obj, 30, model=CMU_MODEL, start="current")
    plain = evaluated_pose(obj, np.arange(71, 101))
    _assign(obj, keep)
    old = evaluated_pose(obj, np.arange(71, 101))
    fps = api.scene_fps(bpy.context.scene)
    bpy.context.scene.frame_set(70)  # evaluated_pose moved the current frame
    s = api.extend_motion(obj, 30, model=CMU_MODEL, start="current", blend=10 / fps)
    assert "blended in over" in s["report"] and "self-check" in s["report"] and "self_check" in s, s["report"]
    got = evaluated_pose(obj, np.arange(71, 101))
    assert pose_change(got[:1], old[:1])[0] < 0.25 * pose_change(plain[:1], old[:1])[0]
    assert pose_change(got[10:], plain[10:])[0] < 0.01, pose_change(got[10:], plain[10:])


def check_bones_without_keys_are_left_as_they_are():
    """A mapped bone the action never keys (only the rest of the body is animated) gets no keys
    and keeps its pose; the report names it."""
    obj, last = cmu_rig(100)
    still = ("lfemur", "ltibia", "lfoot")
    for fc in list(compat.action_fcurves(obj)):
        if any(f'pose.bones["{b}"]' in fc.data_path for b in still):
            compat.remove_fcurve(obj, fc)
    for b in still:
        obj.pose.bones[b].rotation_quaternion = (0.9, 0.3, 0.2, 0.1)
    s = api.extend_motion(obj, 20, model=CMU_MODEL)
    assert sorted(s["never_keyed_bones"]) == sorted(still), s["never_keyed_bones"]
    assert s["report"].startswith(f"Extended {s['bones'] - 3} of the {s['bones']} mapped bones"), s["report"]
    assert "3 mapped bones have no keys in the action" in s["report"], s["report"]
    assert not [fc for fc in compat.action_fcurves(obj) if any(f'"{b}"' in fc.data_path for b in still)]
    bpy.context.scene.frame_set(int(last) + 15)
    for b in still:
        assert np.allclose(tuple(obj.pose.bones[b].rotation_quaternion), (0.9, 0.3, 0.2, 0.1)), b
    assert "lhumerus" in s["keyed_bones"]


def check_a_moving_parent_of_the_root_walks_on():
    """A bone above the root carrying the travel (CC_Base's RL_BoneRoot) walks on straight at its
    last second's speed, its height held, and the report says so; In Place holds it; its own later
    keys are left to carry it; with Selected Only and the parent not selected a warning says the
    travel stops; no parent, no words."""
    obj, last = cmu_rig(100)
    s = api.extend_motion(obj, 10, model=CMU_MODEL)
    assert s["moving_root_parents"] == [] and "above the root bone" not in s["report"], s["report"]

    def rig_with_mover():
        obj, last = cmu_rig(100)
        root = obj.pose.bones[0].name
        bpy.ops.object.mode_set(mode="EDIT")
        mover = obj.data.edit_bones.new("Mover")
        mover.head, mover.tail = (0.0, 0.0, 0.0), (0.0, 0.2, 0.0)  # at rest: location axes = world axes
        obj.data.edit_bones[root].parent = mover
        bpy.ops.object.mode_set(mode="OBJECT")
        pb = obj.pose.bones["Mover"]
        for frame in range(1, int(last) + 1):  # 0.02 a frame along x, rising 0.01 a frame
            pb.location = (0.02 * (frame - 1), 0.0, 0.01 * (frame - 1))
            pb.keyframe_insert("location", frame=frame)
        return obj, last, root, pb

    obj, last, root, pb = rig_with_mover()
    s = api.extend_motion(obj, 10, model=CMU_MODEL)
    assert s["moving_root_parents"] == ["Mover"] and s["travel_continued_on"] == ["Mover"], s
    assert f"the travel of Mover above the root bone {root} continued straight on" in s["report"], s["report"]
    assert "warning: Mover" not in s["report"] and "outside the mapping" not in s["report"], s["report"]
    bpy.context.scene.frame_set(int(last) + 10)
    want = (0.02 * (last - 1 + 10), 0.0, 0.01 * (last - 1))  # on along x at the same speed; height held
    assert np.allclose(tuple(pb.location), want, atol=1e-4), (tuple(pb.location), want)

    obj, last, root, pb = rig_with_mover()
    s = api.extend_motion(obj, 10, model=CMU_MODEL, root_motion="in_place")
    assert s["travel_continued_on"] == [] and "above the root bone" not in s["report"], s["report"]
    bpy.context.scene.frame_set(int(last) + 10)
    assert np.allclose(tuple(pb.location), (0.02 * (last - 1), 0.0, 0.01 * (last - 1)), atol=1e-5)

    obj, last, root, pb = rig_with_mover()  # keys of its own past the body's: they carry it on
    pb.location = (5.0, 0.0, 0.0)
    pb.keyframe_insert("location", frame=int(last) + 20)
    s = api.extend_motion(obj, 10, model=CMU_MODEL)
    assert s["travel_continued_on"] == [] and "above the root bone" not in s["report"], s["report"]
    bpy.context.scene.frame_set(int(last) + 20)
    assert np.allclose(tuple(pb.location), (5.0, 0.0, 0.0)), tuple(pb.location)

    obj, last, root, pb = rig_with_mover()
    s = api.extend_motion(obj, 10, model=CMU_MODEL, bones=["lhumerus"])
    assert s["travel_continued_on"] == [], s
    assert f"warning: Mover above the root bone {root} moves and is not continued" in s["report"], s["report"]


def check_observed_range_predicts_after_it():
    obj, last = cmu_rig(100)
    s = api.extend_motion(obj, 10, model=CMU_MODEL, observe_range=(20, 70))
    assert s["first_frame"] == 71 and s["last_frame"] == 80 and s["observed"] == 50, s
    frames = [k.co[0] for k in _keys(obj, "lfemur")]
    assert max(frames) == 80 and 81 not in frames  # the later keys of the mapped bones were replaced
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, observe_range=(70, 20)),
            "must run from an earlier frame to a later one, got 70 to 20")
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, observe_range=(60, 64)),
            "needs at least 0.17 s of motion up to frame 64")
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, observe_range=(60, 64)),
            "the observed range starts at frame 60")
    refused(lambda: api.extend_motion(obj, 10, model=""), "no model file given: Model is File")
    mesh = bpy.data.objects.new("NotARig", bpy.data.meshes.new("NotARig"))
    refused(lambda: api.auto_choice(mesh), "NotARig is not an armature")
    bpy.data.objects.remove(mesh)
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, observe_range=(20, 250)),
            "after the mapped bones' last key")
    # the operator: the scene's preview range (refused while there is none)
    scene = bpy.context.scene
    refused(lambda: bpy.ops.pvred.extend_motion(model="FILE", model_path=CMU_MODEL, frames=5, observed_range="PREVIEW"),
         "the scene has none")
    scene.use_preview_range, scene.frame_preview_start, scene.frame_preview_end = True, 10, 60
    r = bpy.ops.pvred.extend_motion(model="FILE", model_path=CMU_MODEL, frames=5, observed_range="PREVIEW")
    assert r == {"FINISHED"} and max(k.co[0] for k in _keys(obj, "lfemur")) == 65, r


def check_predicted_keys_are_marked():
    obj, last = cmu_rig(70)
    s = api.extend_motion(obj, 10, model=CMU_MODEL)
    types = {k.co[0]: k.type for k in _keys(obj, "lfemur")}
    assert all(types[f] == compat.PREDICTED_KEY_TYPE for f in range(math.floor(last) + 1, math.floor(last) + 11))
    assert types[1.0] == "KEYFRAME" and types[last] == "KEYFRAME"  # the animator's keys keep theirs
    assert compat.PREDICTED_KEY_TYPE == ("JITTER" if bpy.app.version < (4, 2, 0) else "GENERATED")
    markers = [(m.name, m.frame) for m in bpy.context.scene.timeline_markers]
    assert markers == [("PVRED", int(s["first_frame"]))], markers
    api.extend_motion(obj, 5, model=CMU_MODEL, mark=False)
    assert len(bpy.context.scene.timeline_markers) == 1 and _keys(obj, "lfemur")[-1].type == "KEYFRAME"


def check_key_reduction_plays_the_prediction_within_the_tolerance():
    """The bundled CMU model on the shipped walk: reduced keys play every mapped bone within 1
    degree of the full prediction, with at most a quarter of the keys (bench/key_reduction.py
    measures it on the validation clips); the operator's option does the same."""
    from pvred_blender import anim
    played = []
    for reduce in (None, 1.0):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        set_fps(60)  # the bundled CMU model's rate: one key per model frame
        obj = api.create_armature("cmu")
        bpy.context.view_layer.objects.active = obj
        api.keyframe_clip(obj, cmu_clip()[:80], "cmu")
        s = api.extend_motion(obj, 60, model="cmu", reduce=reduce)
        frames = np.arange(s["first_frame"], s["last_frame"] + 1)
        played.append(anim.sample_bone_rotations(anim.ChannelReader(obj), list(obj.pose.bones), frames))
    kept = s["reduced_keys"]
    assert kept["of"] == 60 * 38 and kept["kept"] <= kept["of"] / 4, kept
    assert "kept" in s["report"] and "within 1\u00b0" in s["report"], s["report"]
    dot = np.abs(np.sum(played[0] * played[1], axis=-1))
    assert np.degrees(2 * np.arccos(np.clip(dot, 0, 1))).max() <= 1.0 + 1e-3
    assert len(_keys(obj, "lfemur")) < 80 + 1 + 60 / 4  # the old keys, the few new ones
    new = [k for k in _keys(obj, "lfemur") if k.co[0] > 80]
    assert new and all(k.type == compat.PREDICTED_KEY_TYPE for k in new), [k.type for k in new]
    r = bpy.ops.pvred.extend_motion(model="cmu", frames=30, reduce_keys=True, tolerance=2.0)
    assert r == {"FINISHED"}, r


def check_preview_is_applied_or_discarded_in_one_click():
    """Preview keys the prediction (it plays like the real thing); Discard puts every curve, the
    action's name, the rotation modes and the markers back; Apply keeps the keys and leaves no
    copy behind; a second Apply or Discard is refused in one line."""
    from pvred_blender import preview
    obj, last = cmu_rig(70)
    obj.animation_data.action.use_fake_user = True  # an animator's protected take
    action_name = obj.animation_data.action.name
    before = all_curves()
    n_actions = len(bpy.data.actions)
    r = bpy.ops.pvred.preview_motion(model="FILE", model_path=CMU_MODEL, frames=12)
    assert r == {"FINISHED"} and preview.pending(obj) is not None, r
    assert _keys(obj, "lfemur")[-1].co[0] == math.floor(last) + 12 and len(bpy.data.actions) == n_actions + 1
    assert len(bpy.context.scene.timeline_markers) == 1
    refused(lambda: bpy.ops.pvred.preview_motion(model="FILE", model_path=CMU_MODEL, frames=12),
         "already shows a preview")  # one at a time
    r = bpy.ops.pvred.discard_preview()
    assert r == {"FINISHED"} and preview.pending(obj) is None, r
    after = all_curves()
    assert after.keys() == before.keys() and all(np.array_equal(after[k], before[k]) for k in before)
    assert obj.animation_data.action.name == action_name and len(bpy.data.actions) == n_actions
    assert len(bpy.context.scene.timeline_markers) == 0 and obj.animation_data.action.use_fake_user
    # apply keeps the keys
    assert bpy.ops.pvred.preview_motion(model="FILE", model_path=CMU_MODEL, frames=12) == {"FINISHED"}
    assert bpy.ops.pvred.apply_preview() == {"FINISHED"}
    assert _keys(obj, "lfemur")[-1].co[0] == math.floor(last) + 12 and len(bpy.data.actions) == n_actions
    assert obj.animation_data.action.name == action_name and preview.pending(obj) is None
    refused(lambda: preview.apply_preview(obj), "no preview to apply or discard")
    refused(lambda: preview.discard_preview(obj), "no preview to apply or discard")
    # a refused preview leaves nothing behind
    refused(lambda: preview.preview_motion(obj, 0, model=CMU_MODEL), "frames to predict")
    assert len(bpy.data.actions) == n_actions and preview.pending(obj) is None


def _click_with_defaults(obj):
    """Extend Motion as a first click, the sidebar's defaults, nothing set: how many frames the
    action grew by."""
    bpy.context.view_layer.objects.active = obj

    def last_key():
        return max(fc.keyframe_points[-1].co[0] for fc in compat.action_fcurves(obj) if len(fc.keyframe_points))
    before = last_key()
    assert bpy.ops.pvred.extend_motion() == {"FINISHED"}
    return last_key() - before


def check_default_settings_work_on_every_bundled_armature_and_the_sample_bvh():
    """The bundled armatures (keyed with the shipped CMU walk; the Human3.6M one through the
    CMU model's mapping of it) and the shipped BVH imported by Blender's importer: a click with
    the sidebar's defaults (Model Auto, 25 frames) keys new frames; after a run with other
    settings the sidebar shows those (a redo's too)."""
    from pvred_blender import preview  # noqa: F401  (the add-on registered: its operators exist)
    set_fps(60)
    for model in ("cmu", "h36m"):
        obj = api.create_armature(model, name=f"{model} armature")
        api.keyframe_clip(obj, cmu_clip()[:100], "cmu")
        assert _click_with_defaults(obj) == 25, model
    settings = bpy.context.scene.pvred
    assert settings.model == "auto" and settings.frames == 25
    assert bpy.ops.pvred.extend_motion(frames=7, key_every=1) == {"FINISHED"}
    assert settings.frames == 7  # the sidebar shows what the keys were made with
    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        obj = import_bvh(SAMPLE_BVH)
    except Skip:  # Debian's 3.4 importer cannot read BVH (blender_helpers.import_bvh); 4.5 and 5.0 run this part
        return
    assert bpy.context.scene.pvred.frames == 25 and _click_with_defaults(obj) == 25


def check_a_cycles_modifier_is_refused_and_nothing_changes():
    """A Cycles modifier on a mapped bone's curve (keys from frame 11, scene from 1, and keys from
    frame 1): new keys would change the cycle on earlier frames, so the call refuses in one line."""
    for first in (11, 1):
        obj, last = cmu_rig(60)
        if first != 1:  # move every key 10 frames later: the cycle plays before the first key
            for fc in all_fcurves(obj):
                for kp in fc.keyframe_points:
                    kp.co.x += first - 1
                    kp.handle_left.x += first - 1
                    kp.handle_right.x += first - 1
        fc = compat.find_fcurve(obj, obj.pose.bones["lfemur"].path_from_id("rotation_quaternion"), 1)
        fc.modifiers.new("CYCLES")
        refused(lambda obj=obj: api.extend_motion(obj, 10, model=CMU_MODEL), "has a Cycles modifier")
        refused(lambda: bpy.ops.pvred.extend_motion(model="FILE", model_path=CMU_MODEL, frames=10),
                "has a Cycles modifier")
        bpy.data.objects.remove(obj)


def check_time_stretching_is_refused_in_both_directions():
    """Render > Time Stretching maps scene frames to other action frames (100 to 50, 100 to 200):
    start at the current frame would read and replace the wrong frames, so the call refuses."""
    obj, last = cmu_rig(60)
    scene = bpy.context.scene
    for new in (50, 200):
        scene.render.frame_map_old, scene.render.frame_map_new = 100, new
        scene.frame_set(40)
        refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, start="current"), "stretches time")
    scene.render.frame_map_old = scene.render.frame_map_new = 100
    assert api.extend_motion(obj, 10, model=CMU_MODEL)["frames"] == 10


def check_keys_out_of_order_are_refused():
    """Keys a script wrote with foreach_set and no update(): out of order, so the call refuses."""
    obj, last = cmu_rig(60)
    fc = compat.find_fcurve(obj, obj.pose.bones["ltibia"].path_from_id("rotation_quaternion"), 1)
    co = np.empty(2 * len(fc.keyframe_points), dtype=np.float32)
    fc.keyframe_points.foreach_get("co", co)
    co[0::2] = co[0::2][::-1].copy()
    fc.keyframe_points.foreach_set("co", co)
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL), "out of order")


def check_every_broken_model_file_is_refused_by_the_operator_in_one_line():
    """Model: File with each broken container of tests/model_file_cases.py (compression method 9,
    encryption flag, huge integers, member names and counts, a folder, a FIFO, ...): the operator
    and the API refuse it in one line of at most 200 characters naming the file, within 2 s, with
    no warning, and nothing changes."""
    import pathlib
    import time
    import warnings

    from tests import model_file_cases
    obj, last = cmu_rig(40)
    folder = pathlib.Path(os.environ.get("PVRED_TEST_TMP", "/tmp")) / "broken_model_files"
    folder.mkdir(exist_ok=True)
    seen = 0
    for case, path, expected in model_file_cases.cases(pathlib.Path(CMU_MODEL), folder):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            refused(lambda path=path: bpy.ops.pvred.extend_motion(model="FILE", model_path=str(path), frames=10),
                    expected)
        assert time.perf_counter() - start < 2.0, case
        try:
            api.get_model(str(path))
        except PVREDError as err:
            assert len(str(err)) <= 200 and os.path.basename(path) in str(err), (case, str(err))
        seen += 1
    assert seen == model_file_cases.CASES


def check_a_pending_preview_is_applied_or_discarded_before_anything_else():
    """While a preview plays, Extend Motion (the API and the operator the menus call) refuses in
    one line, since Discard would throw its keys away too; Discard then leaves no PVRED marker
    and puts the scene's End frame back; after an earlier extension, its marker comes back."""
    from pvred_blender import preview
    obj, last = cmu_rig(60)
    scene = bpy.context.scene
    for m in list(scene.timeline_markers):
        scene.timeline_markers.remove(m)
    scene.frame_end = int(last)
    preview.preview_motion(obj, 30, model=CMU_MODEL)
    assert scene.frame_end == int(last) + 30, (scene.frame_end, last)
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL), "shows a preview: apply or discard it first")
    refused(lambda: bpy.ops.pvred.extend_motion(model="FILE", model_path=CMU_MODEL, frames=10), "shows a preview")
    preview.discard_preview(obj)
    assert [m.name for m in scene.timeline_markers] == [], list(scene.timeline_markers)
    assert scene.frame_end == int(last), scene.frame_end
    first = api.extend_motion(obj, 10, model=CMU_MODEL)  # its marker moves with a preview, and comes back
    preview.preview_motion(obj, 10, model=CMU_MODEL)
    assert [m.frame for m in scene.timeline_markers if m.name == "PVRED"] != [int(first["first_frame"])]
    preview.discard_preview(obj)
    markers = [(m.name, m.frame) for m in scene.timeline_markers]
    assert markers == [("PVRED", int(first["first_frame"]))], markers


def check_the_scene_end_grows_and_one_marker_marks_the_latest_extension():
    """Playback reaches the new keys (the End frame grows to the last one, never shrinks), and
    repeated extensions leave one PVRED marker, on the latest one's first frame."""
    obj, last = cmu_rig(60)
    scene = bpy.context.scene
    scene.frame_end = 20
    s = api.extend_motion(obj, 30, model=CMU_MODEL)
    assert scene.frame_end == int(s["last_frame"]) == s["frame_end"], (scene.frame_end, s["last_frame"])
    s = api.extend_motion(obj, 30, model=CMU_MODEL)
    assert scene.frame_end == int(s["last_frame"]), (scene.frame_end, s["last_frame"])
    markers = [(m.name, m.frame) for m in scene.timeline_markers if m.name == "PVRED"]
    assert markers == [("PVRED", int(s["first_frame"]))], markers
    scene.frame_end = 10000
    api.extend_motion(obj, 10, model=CMU_MODEL)
    assert scene.frame_end == 10000


def check_clear_cache_makes_the_next_call_load_the_model_file_again():
    """api.clear_cache forgets every loaded model file and engine: the next get_model reads the
    file again (a new ModelFile with the same metadata); without it the loaded one is reused."""
    first = api.get_model(CMU_MODEL)
    assert api.get_model(CMU_MODEL) is first and api.get_engine(CMU_MODEL) is api.get_engine(CMU_MODEL)
    api.clear_cache()
    again = api.get_model(CMU_MODEL)
    assert again is not first and again.meta == first.meta


def check_the_panel_opens_with_extend_motion_and_preview_moves_no_button():
    """The PVRED panel's first button is Extend Motion; while a preview plays, Apply and Discard
    take the places of Extend Motion and Preview, and every other row stays where it was (a
    second click on Preview lands on Discard, never on Add Model Armature)."""
    from pvred_blender import preview, ui
    obj, _ = cmu_rig(60)
    bpy.context.view_layer.objects.active = obj
    before = drawn(ui._draw_panel, bpy.context)
    assert before[0][:2] == ("operator", "pvred.extend_motion"), before[:3]
    assert before[1][:2] == ("operator", "pvred.preview_motion"), before[:3]
    preview.preview_motion(obj, 10, model=CMU_MODEL)
    during = drawn(ui._draw_panel, bpy.context)
    assert [r[:2] for r in during[:2]] == [("operator", "pvred.apply_preview"), ("operator", "pvred.discard_preview")]
    # every row above the bone list is where it was (the run stores the bones it found: the list
    # opens below them, and Add Model Armature stays last)
    settings_rows = next(i for i, r in enumerate(before) if r[1].startswith("Bones:"))
    assert [r[:2] for r in during[2:settings_rows]] == [r[:2] for r in before[2:settings_rows]], (before, during)
    # Fill Gap and its preview come next, greyed while the preview plays (they would be refused)
    assert [r[1] for r in before[2:4]] == ["pvred.fill_gap", "pvred.preview_fill"], before[:5]
    assert [r[2] for r in before[2:4]] == [True, True] and [r[2] for r in during[2:4]] == [False, False], during[:5]
    assert during[4:settings_rows] == before[4:settings_rows], (before, during)
    assert before[-1][:2] == during[-1][:2] == ("operator", "pvred.create_armature"), (before[-3:], during[-3:])
    preview.discard_preview(obj)
    assert drawn(ui._draw_panel, bpy.context) == before


def check_the_status_line_is_short_and_the_full_report_goes_to_info():
    """summary["status"] is at most 100 characters and says what happened (bones, seconds, model,
    Auto's reason); the operator reports the full line first and the status line last (the status
    bar shows the latest report); no line says all bones were extended when some were not."""
    from pvred_blender import operators, preview
    obj, _ = cmu_rig(80)
    fps = api.scene_fps(bpy.context.scene)
    lines = []
    s = api.extend_motion(obj, 60)  # Auto on the CMU armature
    lines.append(s["status"])
    want = f"Extended 38 bones by {60 / fps:.1f} s with the CMU + Extra model (Auto: CMU names)"
    assert s["status"] == want, s["status"]
    assert operators.report_lines(s) == (s["report"], s["status"]) and len(s["report"]) > len(s["status"])
    s = api.extend_motion(obj, 10, model=CMU_MODEL, bones=["lfemur", "ltibia"])
    lines.append(s["status"])
    assert s["status"].startswith("Extended 2 of 38 bones") and s["report"].startswith("Extended 2 of the 38"), s
    long_name = os.path.join(os.environ.get("PVRED_TEST_TMP", "/tmp"), "a_model_file_with_a_very_long_name_" * 3
                             + ".npz")
    import shutil
    shutil.copy(CMU_MODEL, long_name)
    s = preview.preview_motion(obj, 600, model=long_name, reduce=1.0, blend=0.5, unmapped="hold")
    lines.append(s["status"])
    assert s["status"].startswith("Preview: Extended"), s["status"]
    preview.discard_preview(obj)
    assert all(len(line) <= 100 for line in lines), [(len(line), line) for line in lines]


def check_the_redo_panel_lists_the_sidebar_settings_in_its_order():
    """The redo panel (Adjust Last Operation) draws the sidebar's settings, in the sidebar's
    order, with the seconds beside the frames."""
    from pvred_blender import operators, ui
    obj, _ = cmu_rig(40)
    bpy.context.view_layer.objects.active = obj
    settings = bpy.context.scene.pvred
    for reduce_keys in (False, True):
        settings.reduce_keys = reduce_keys
        panel = drawn(ui._draw_panel, bpy.context)
        values = {name: getattr(settings, name) for name in operators.SETTINGS}
        redo = drawn(operators.PVRED_OT_extend_motion.draw, bpy.context, **values)
        shown = [r for r in panel if r[0] in ("prop", "label")][:len(redo)]
        assert redo == shown, (redo, shown)
        assert any(r[0] == "label" and r[1].endswith(" s") for r in redo), redo


def check_progress_is_reported_at_least_every_tenth_of_the_work():
    """A long call (a minute at 60 fps with Reduce Keys) calls its progress callback in order, from
    near 0 to 1, with no gap longer than a tenth of the call's time (the operator passes
    window_manager.progress_update). The work is measured as this process's CPU time, so that
    other processes on the machine do not count, and Python's garbage collector is held off
    while it runs: its pauses (a tenth of a second in a Blender process) are not the call's work."""
    import gc
    import time
    obj, _ = cmu_rig(120)
    seen = []
    gc.collect()
    gc.disable()
    try:
        start = time.process_time()
        api.extend_motion(obj, 3600, model=CMU_MODEL, reduce=1.0,
                          progress=lambda f: seen.append((time.process_time(), f)))
        end = time.process_time()
    finally:
        gc.enable()
    fractions = [f for _, f in seen]
    assert fractions == sorted(fractions) and fractions[0] <= 0.1 and fractions[-1] == 1.0, fractions
    times = [start] + [t for t, _ in seen] + [end]
    gaps = np.diff(times) / (end - start)
    assert gaps.max() <= 0.1, (gaps.max(), fractions[int(gaps.argmax()) - 1:int(gaps.argmax()) + 1])


def check_a_call_stopped_between_its_parts_changes_nothing():
    """extension_steps and preview_steps (what a click runs, part by part) stopped after each
    part but the last (Esc) leave every curve, marker, action and the End frame as they were."""
    from pvred_blender import preview
    obj, _ = cmu_rig(60)
    scene = bpy.context.scene
    for m in list(scene.timeline_markers):
        scene.timeline_markers.remove(m)
    before, actions, frame_end = all_curves(), set(bpy.data.actions.keys()), scene.frame_end
    for steps_of in (api.extension_steps, preview.preview_steps):
        for parts in (1, 2, 3):
            steps = steps_of(obj, 120, model=CMU_MODEL, reduce=1.0)
            for _ in range(parts):
                next(steps)
            steps.close()
            after = all_curves()
            assert after.keys() == before.keys() and all(np.array_equal(before[k], after[k]) for k in before), \
                (steps_of.__name__, parts)
            assert set(bpy.data.actions.keys()) == actions and not len(scene.timeline_markers), steps_of.__name__
            assert scene.frame_end == frame_end and preview.pending(obj) is None, steps_of.__name__
    s = api.run_steps(api.extension_steps(obj, 120, model=CMU_MODEL))  # run to its end, it keys
    assert s["keyed_frames"] == 120 and pose_change_of_curves(before, all_curves())


def check_a_30_s_walk_eases_into_a_loop_of_its_cycle_and_says_so():
    """A walk extended by 30 s: past the measured horizon it eases into a loop of its observed gait
    cycle (the report names it): after the ease every bone's pose repeats with the cycle's period,
    and the root travels on at the observed walking speed."""
    obj, last = cmu_rig(165)
    fps = api.scene_fps(bpy.context.scene)
    s = api.extend_motion(obj, int(30 * fps), model=CMU_MODEL)
    run = s["long_run"]
    assert run["kind"] == "loop" and 0.9 <= run["period_seconds"] <= 1.3, run
    assert "eases into a loop of the action's last" in s["report"] and "loops after 1 s" in s["status"], \
        (s["report"], s["status"])
    period = run["period_seconds"] * fps  # scene frames (the scene runs at the model's rate here)
    first = last + (run["from_seconds"] + run["ease_seconds"]) * fps + 1
    frames = np.arange(first, first + 2 * period, 7.0)
    root = list(obj.pose.bones).index(obj.pose.bones["root"])
    body = [np.linalg.inv(p[:, root:root + 1]) @ p for p in (evaluated_pose(obj, frames),
                                                            evaluated_pose(obj, frames + period))]
    assert pose_change(*body)[0] < 0.5 and pose_change(*body)[1] < 1e-3, pose_change(*body)
    path = _root_path(obj, [last - fps, last, last + 20 * fps, last + 30 * fps])
    observed = np.linalg.norm((path[1] - path[0])[:2])  # metres in the last observed second
    walked = np.linalg.norm((path[3] - path[2])[:2]) / 10.0  # per second, 20 to 30 s on
    assert abs(walked / observed - 1.0) < 0.1, (walked, observed)


def check_setting_labels_fit_the_default_sidebar_width():
    """Every setting's label fits its column in a Sidebar as wide as Blender opens it (the factory
    Animation workspace's, else 220 px), measured with Blender's own font (blf); the README's
    screenshot test measures the same in 3.4's window."""
    bpy.ops.wm.read_factory_settings()
    from pvred_blender import settings
    width = default_sidebar_width()
    assert 200 <= width <= 260, width
    cut = labels_cut(width)
    assert cut == [], cut
    assert labels_cut(120), "a narrow sidebar must cut some label: the measure measures nothing"
    assert settings.SETTINGS


def pose_change_of_curves(a, b):
    """Whether any curve's keys differ between two all_curves() snapshots."""
    return a.keys() != b.keys() or any(a[k].shape != b[k].shape or not np.array_equal(a[k], b[k]) for k in a)


def all_fcurves(obj):
    return compat.action_fcurves(obj)


CHECKS = checks_of(globals())

if __name__ == "__main__":
    run_as_script(CHECKS)
