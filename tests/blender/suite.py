"""Checks that run inside real Blender (3.4 executable, 4.5 and 5.0 bpy modules).

Run by tests/test_blender.py:  blender -b --factory-startup --python suite.py -- OUT.json [names]
or  python suite.py OUT.json [names]  with a bpy module. Each check_* starts from an empty
scene; results go to OUT.json as {name: "ok" | "skip: why" | traceback}.
Inputs (environment): see blender_helpers.py, which holds what the suites share.
"""
import math
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)  # a script Blender runs: the repository's packages from this checkout

import bpy
import numpy as np

from pvred_blender import anim, api, compat, rig
from pvred_blender.core import bonespace, clips, fallback, rootmotion, rotations, skeletons
from pvred_blender.core.engine import Engine
from pvred_blender.core.errors import PVREDError
from tests import rigs
from tests.blender.blender_helpers import (
    BVH_CLIP,
    BVH_DIR,
    BVH_MODEL,
    CMU_MODEL,
    H36M_CLIP,
    H36M_MODEL,
    SAMPLE_BVH,
    TMP,
    Skip,
    all_curves,
    build_rig,
    checks_of,
    cmu_clip,
    cmu_fps,
    cmu_rig,
    evaluated_pose,
    have_h36m_clip,
    import_bvh,
    need_h36m_clip,
    old_frames_stay,
    pose_change,
    quat_close,
    refused,
    run_as_script,
    set_fps,
    snapshot,
    world_heads,
)

# ---------------------------------------------------------------- skeleton helpers

def _fk_check(model, clip, step=7):
    mf = api.get_model(model)
    skel = mf.skeleton
    set_fps(mf.meta["fps"])  # one key per scene frame
    obj = api.create_armature(model)
    api.keyframe_clip(obj, clip, model, start_frame=1)
    pos, G = rootmotion.absolute_root(clip[:, :6], skel)
    e = clip[:, 3:].reshape(len(clip), -1, 3).copy()
    e[:, 0] = rotations.rotmat_to_expmap(G)
    fk = skeletons.forward_kinematics(skel, e, pos)
    fk_m = bonespace.dataset_to_blender_vector(fk, skel.units_to_meters)
    worst = 0.0
    bpy.context.scene.frame_set(0)  # frame_set to the current frame would not re-evaluate
    for k in range(0, len(clip), step):
        bpy.context.scene.frame_set(1 + k)
        heads = world_heads(obj, skel.joint_names)
        worst = max(worst, np.abs(heads - fk_m[k]).max())
    assert worst < 1e-4, worst
    # zero-length joints exist in both skeletons and got a bone of non-zero length
    assert min(b.length for b in obj.data.bones) > 0.0
    return obj


def check_fk_matches_bone_heads_cmu():
    _fk_check(CMU_MODEL, cmu_clip()[:60])


def check_fk_matches_bone_heads_h36m():
    _fk_check(H36M_MODEL, clips.read_clip(need_h36m_clip(), 99)[::2][100:160])


def check_create_armature_rest_pose():
    mf = api.get_model(CMU_MODEL)
    obj = api.create_armature(CMU_MODEL, name="Dataset")
    assert obj.name == "Dataset" and [b.name for b in obj.data.bones] == list(mf.skeleton.joint_names)
    rest = bonespace.dataset_to_blender_vector(
        skeletons.forward_kinematics(mf.skeleton, np.zeros((mf.skeleton.n_joints, 3))), mf.skeleton.units_to_meters)
    got = np.array([tuple(b.head_local) for b in obj.data.bones])
    assert np.abs(got - rest).max() < 1e-5
    for j, b in enumerate(obj.data.bones):
        p = mf.skeleton.parents[j]
        assert (b.parent.name if b.parent else None) == (mf.skeleton.joint_names[p] if p >= 0 else None)


def check_read_clip_after_keyframe_clip():
    for fps in (25, 30):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        set_fps(fps)
        clip = cmu_clip()[10:70]
        obj = api.create_armature(CMU_MODEL)
        last = api.keyframe_clip(obj, clip, CMU_MODEL, start_frame=1)
        back = api.read_clip(obj, CMU_MODEL, 1, last)
        assert back.shape == clip.shape, back.shape
        quat_close(rotations.expmap_to_quat(back[:, 3:].reshape(60, -1, 3)),
                   rotations.expmap_to_quat(clip[:, 3:].reshape(60, -1, 3)), 1e-5)
        assert np.abs(back[:, :3] - clip[:, :3]).max() < 1e-4
    if have_h36m_clip():
        bpy.ops.wm.read_factory_settings(use_empty=True)
        h = clips.read_clip(H36M_CLIP, 99)[::2][200:250]
        obj = api.create_armature(H36M_MODEL)
        last = api.keyframe_clip(obj, h, H36M_MODEL, start_frame=1)
        back = api.read_clip(obj, H36M_MODEL, 1, last)
        quat_close(rotations.expmap_to_quat(back[:, 3:].reshape(50, -1, 3)),
                   rotations.expmap_to_quat(h[:, 3:].reshape(50, -1, 3)), 1e-5)


# ---------------------------------------------------------------- extend motion

def check_extend_motion_keys_prediction():
    obj, last = cmu_rig(80)
    clip = cmu_clip()[:80]
    seen = []
    s = api.extend_motion(obj, 25, model=CMU_MODEL, progress=seen.append, self_check=False)
    assert seen == sorted(seen) and seen[0] > 0 and seen[-1] == 1.0 and len(seen) >= 4, seen
    fps = cmu_fps()
    assert s["report"].startswith(f"Extended 38 bones by 25 frames ({25 / fps:.1f} s) with model "), s["report"]
    assert f"from {50 / fps:.1f} s observed" in s["report"] and s["observed"] == 50, s["report"]
    assert s["first_frame"] == math.floor(last) + 1 and s["keyed_frames"] == 25
    # at the model's fps the new keys are the engine's prediction from the last 50 frames, exactly
    assert "self-check" not in s["report"] and "self_check" not in s, s["report"]
    pred = Engine(api.get_model(CMU_MODEL)).predict_clip(clip[-50:], 26)
    got = api.read_clip(obj, CMU_MODEL, s["first_frame"], s["last_frame"])
    quat_close(rotations.expmap_to_quat(got[:, 6:].reshape(len(got), -1, 3)),
               rotations.expmap_to_quat(pred[:25, 6:].reshape(25, -1, 3)), 1e-4)
    for pb in obj.pose.bones:
        assert pb.rotation_mode == "QUATERNION"
    fc = compat.find_fcurve(obj, obj.pose.bones["lfemur"].path_from_id("rotation_quaternion"), 0)
    keys = [k.co[0] for k in fc.keyframe_points]
    assert keys[-1] == s["last_frame"] and len(keys) == 80 + 25


def check_self_check_keys_the_checked_prediction():
    """With the self-check (the default) the keys are the numpy layer's checked prediction of the
    history read back (selfcheck.history_frames: 125 of the action's 130 frames) and its last 50
    frames (context); it says so in the report; self_check must be a bool."""
    from pvred_blender.core import planning, selfcheck
    obj, last = cmu_rig(130)
    n_read = selfcheck.history_frames(50, cmu_fps())
    assert n_read == 125
    clip = cmu_clip()[130 - n_read:130]
    engine = Engine(api.get_model(CMU_MODEL))
    s = api.extend_motion(obj, 25, model=CMU_MODEL)
    assert "own earlier motion (8 tries)" in s["report"] and s["self_check"]["cuts"] == 8, s["report"]
    window = planning.window_from_clip(engine.model.skeleton, clip, cmu_fps())
    context = window.frames(n_read - 50, n_read)
    plain = planning.predicted_joints(engine.predict_clip(clip[-50:], 26), engine.model.skeleton, context)
    check = planning.self_check(engine, window, 50, api.MIN_OBSERVED)
    reported = np.array(s["self_check"]["network_weight"])
    assert check.cuts == 8 and np.abs(check.weights_for(len(reported))[:, 0] - reported).max() < 1e-6
    checked = planning.checked_joints(plain, context, check)
    got = api.read_clip(obj, CMU_MODEL, s["first_frame"], s["last_frame"])
    quat_close(rotations.expmap_to_quat(got[:, 6:].reshape(len(got), -1, 3)),
               rotations.expmap_to_quat(checked[:25, 1:]), 1e-4)
    assert np.abs(checked - plain).max() > 1e-3  # the check changed the prediction
    before = len(compat.action_fcurves(obj)[0].keyframe_points)
    for value in ("yes", 1, None):
        try:
            api.extend_motion(obj, 5, model=CMU_MODEL, self_check=value)
        except PVREDError as err:
            assert "self_check must be True or False" in str(err), err
        else:
            raise AssertionError(f"self_check={value!r} was accepted")
    assert len(compat.action_fcurves(obj)[0].keyframe_points) == before


def check_short_clip_is_observed_whole():
    """A clip of 12 model frames is extended from all of it, and the report says so."""
    set_fps(cmu_fps())
    obj = api.create_armature(CMU_MODEL, name="ShortClip")
    clip = cmu_clip()[:12]
    api.keyframe_clip(obj, clip, CMU_MODEL)
    bpy.context.view_layer.objects.active = obj
    s = api.extend_motion(obj, 10, model=CMU_MODEL, self_check=False)
    assert s["observed"] == 12 and f"from {12 / cmu_fps():.1f} s observed" in s["report"], s["report"]
    pred = Engine(api.get_model(CMU_MODEL)).predict_clip(clip, 11)
    got = api.read_clip(obj, CMU_MODEL, s["first_frame"], s["last_frame"])
    quat_close(rotations.expmap_to_quat(got[:, 6:].reshape(len(got), -1, 3)),
               rotations.expmap_to_quat(pred[:10, 6:].reshape(10, -1, 3)), 1e-4)
    # asking for less than the action holds observes that much
    assert api.extend_motion(obj, 5, model=CMU_MODEL, observed=11)["observed"] == 11


def check_frame_rates():
    for fps in (24, 25, 30, 50, 60):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        obj, last = cmu_rig(90, fps)
        step = fps / cmu_fps()
        # the observed window is read at fractional frames: it equals the clip it was keyed from
        clip = cmu_clip()[:90]
        window = api.read_clip(obj, CMU_MODEL, 1 + step * 40, last)
        quat_close(rotations.expmap_to_quat(window[:, 3:].reshape(len(window), -1, 3)),
                   rotations.expmap_to_quat(clip[40:, 3:].reshape(50, -1, 3)), 1e-4)
        n = int(round(fps))  # one second
        s = api.extend_motion(obj, n, model=CMU_MODEL, self_check=False)
        assert s["keyed_frames"] == n and abs(s["seconds"] - 1.0) < 1e-9, s
        # the prediction, resampled back to scene frames
        pred = Engine(api.get_model(CMU_MODEL)).predict_clip(clip[-50:], int(math.ceil(n / step)) + 1)
        t_model = last + step * np.arange(len(pred) + 1)
        q_model = rotations.expmap_to_quat(np.concatenate([clip[-1:], pred])[:, 6:].reshape(len(pred) + 1, -1, 3))
        q_model = rotations.quat_continuity(q_model)
        frames = np.arange(s["first_frame"], s["last_frame"] + 1)
        expect = np.stack([np.interp(frames, t_model, q_model[:, j, c])
                           for j in range(q_model.shape[1]) for c in range(4)], -1)
        expect = expect.reshape(len(frames), -1, 4)
        expect /= np.linalg.norm(expect, axis=-1, keepdims=True)
        got = np.stack([anim.sample_rotations(anim.ChannelReader(obj), obj.pose.bones[nm], frames)
                        for nm in skeletons.CMU.joint_names[1:]], 1)
        B = np.array([tuple(b.matrix_local.to_quaternion()) for b in obj.data.bones][1:])
        got_e = bonespace.armature_local_to_dataset(
            rotations.quat_multiply(B, rotations.quat_multiply(got, rotations.quat_conjugate(B))))
        quat_close(rotations.expmap_to_quat(got_e), expect, 2e-3)


def _walk_speed(obj, frames):
    root = obj.pose.bones["root"]
    pos = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        pos.append(tuple(obj.matrix_world @ root.head))
    pos = np.array(pos)
    return np.linalg.norm(pos[-1, :2] - pos[0, :2]) / (len(frames) - 1)


def check_root_motion_continues_a_walk():
    obj, last = cmu_rig(100)
    before = _walk_speed(obj, np.arange(last - 25, last + 1))
    s = api.extend_motion(obj, 25, model=CMU_MODEL)
    after = _walk_speed(obj, np.arange(s["first_frame"] - 1, s["last_frame"] + 1))
    assert before > 0.01, before  # the sample walks (metres per frame)
    assert abs(after - before) <= 0.25 * before, (before, after)


def _euler_and_axis_angle_rig():
    obj, last = cmu_rig(70)
    reader = anim.ChannelReader(obj)
    frames = np.arange(1, math.floor(last) + 1, dtype=float)
    for name, mode in (("lfemur", "XYZ"), ("rtibia", "ZXY"), ("lhumerus", "AXIS_ANGLE"), ("thorax", "YZX")):
        pb = obj.pose.bones[name]
        q = anim.sample_rotations(reader, pb, frames[::3])
        anim.remove_channel(obj, pb, "rotation_quaternion", 4)
        pb.rotation_mode = mode
        import mathutils
        if mode == "AXIS_ANGLE":
            vals = []
            for r in q:
                axis, angle = mathutils.Quaternion(r).to_axis_angle()
                vals.append((angle,) + tuple(axis))
            anim.write_keys(obj, pb, "rotation_axis_angle", frames[::3], np.array(vals))
        else:
            vals = [tuple(mathutils.Quaternion(r).to_euler(mode)) for r in q]
            anim.write_keys(obj, pb, "rotation_euler", frames[::3], np.array(vals))
    return obj, last


def check_euler_and_axis_angle_bones_keep_their_motion():
    """Euler and axis-angle bones are keyed in their own mode (every other action of the armature
    keys them so): their earlier frames do not change, they keep their mode, and their new frames
    show what the same rig with those bones in quaternions shows."""
    obj, last = _euler_and_axis_angle_rig()
    twin = obj.copy()
    twin.animation_data.action = obj.animation_data.action.copy()
    bpy.context.scene.collection.objects.link(twin)
    reader = anim.ChannelReader(twin)
    for name in ("lfemur", "rtibia", "lhumerus", "thorax"):
        anim.convert_to_quaternion(twin, reader, twin.pose.bones[name])

    def matrices(o, frames):
        out = []
        for f in frames:
            bpy.context.scene.frame_set(f)
            out.append([np.array(o.matrix_world @ pb.matrix) for pb in o.pose.bones])
        return np.array(out)
    old = range(1, int(last) + 1)
    before = matrices(obj, old)
    api.extend_motion(obj, 10, model=CMU_MODEL)
    api.extend_motion(twin, 10, model=CMU_MODEL)
    assert np.abs(matrices(obj, old) - before).max() < 1e-5
    modes = {n: obj.pose.bones[n].rotation_mode for n in ("lfemur", "rtibia", "lhumerus", "thorax")}
    assert modes == {"lfemur": "XYZ", "rtibia": "ZXY", "lhumerus": "AXIS_ANGLE", "thorax": "YZX"}, modes
    new = range(int(last) + 1, int(last) + 11)
    assert np.abs(matrices(obj, new) - matrices(twin, new)).max() < 1e-4
    one = api.extend_motion(twin, 1, model=CMU_MODEL)  # one frame is said so, in hundredths of a second
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    assert f"by 1 frame ({1 / fps:.2f} s)" in one["report"], one["report"]


def check_start_at_current_frame_replaces_later_keys_only_on_mapped_bones():
    obj, last = cmu_rig(90)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    eb = obj.data.edit_bones.new("Prop")
    eb.head, eb.tail = (0, 0, 0), (0, 0, 0.3)
    bpy.ops.object.mode_set(mode="OBJECT")
    prop = obj.pose.bones["Prop"]
    anim.write_keys(obj, prop, "location", np.arange(1, 90.0), np.random.default_rng(0).normal(size=(89, 3)))
    before = all_curves()
    bpy.context.scene.frame_current = 60
    s = api.extend_motion(obj, 10, model=CMU_MODEL, start="current")
    assert s["first_frame"] == 61 and s["last_frame"] == 70
    after = all_curves()
    # the report says how many old keys went: those after frame 60 on the keyed bones' curves
    keyed = {obj.pose.bones[b].path_from_id() for b in s["keyed_bones"]}
    doomed = sum(int(np.count_nonzero(v[0::2] > 60)) for (owner, path, _), v in before.items()
                 if owner == obj.name and path.rsplit(".", 1)[0] in keyed)
    assert doomed > 0 and s["replaced_keys"] == doomed, (s["replaced_keys"], doomed)
    assert f"replaced {doomed} F-curve keys after frame 60" in s["report"], s["report"]
    key = (obj.name, prop.path_from_id("location"), 0)
    assert np.array_equal(before[key], after[key])  # the unmapped bone is untouched
    fc = compat.find_fcurve(obj, obj.pose.bones["lfemur"].path_from_id("rotation_quaternion"), 1)
    frames = [k.co[0] for k in fc.keyframe_points]
    assert frames[-1] == 70 and max(f for f in frames if f <= 60) == 60 and len(frames) == 70


def check_start_between_two_keys_keeps_the_frames_before_it():
    """Hand-keyed (a key every 4th frame) and Start three frames after one (64, keys at 61 and 65):
    every frame up to it plays as before. Bezier keys: at every quarter frame (the old segment is
    cut there, not re-interpolated; also with a key 0.005 frames before the start); an easing type
    (Sine, Back) or a channel whose keys end earlier and that extrapolates linearly: at every
    whole frame."""
    for interpolation in ("BEZIER", "SINE", "BACK", "extrapolated", "close"):
        obj, last = cmu_rig(90)
        for n, fc in enumerate(compat.action_fcurves(obj)):
            kp = fc.keyframe_points
            for k in range(len(kp) - 1, -1, -1):
                if int(round(kp[k].co[0])) % 4 != 1 or (interpolation == "extrapolated" and n % 2 and kp[k].co[0] > 50):
                    kp.remove(kp[k], fast=True)
            if interpolation == "extrapolated":
                fc.extrapolation = "LINEAR"  # every other curve ends at frame 49 and runs on in a line
            elif interpolation == "close":  # a key just before the start (Blender 5.0 merges such keys)
                kp.insert(63.995, fc.evaluate(63.995))
            elif interpolation != "BEZIER":
                for k in kp:
                    k.interpolation = interpolation
            fc.update()
        bpy.context.scene.frame_current = 64
        if interpolation in ("BEZIER", "close"):
            s = old_frames_stay(obj, lambda o=obj: api.extend_motion(o, 10, model=CMU_MODEL, start="current"), 1, 64)
        else:
            whole = np.arange(1, 65)
            before = evaluated_pose(obj, whole)
            bpy.context.scene.frame_current = 64
            s = api.extend_motion(obj, 10, model=CMU_MODEL, start="current")
            deg, m = pose_change(before, evaluated_pose(obj, whole))
            assert deg < 0.01 and m < 1e-4, (interpolation, deg, m)
        assert s["first_frame"] == 65 and s["replaced_keys"] > 0, s


def check_key_every_nth_frame():
    obj, last = cmu_rig(80)
    s = api.extend_motion(obj, 20, model=CMU_MODEL, key_every=4)
    fc = compat.find_fcurve(obj, obj.pose.bones["lfemur"].path_from_id("rotation_quaternion"), 0)
    new = [k.co[0] for k in fc.keyframe_points if k.co[0] > last]
    # every fourth frame, and the last one (the motion does not stop 3 frames early)
    assert np.allclose(np.diff(new), [4, 4, 4, 4, 3]) and new[-1] == last + 20 and s["keyed_frames"] == 6, new
    s = api.extend_motion(obj, 10, model=CMU_MODEL, key_every=30)  # fewer frames than Key Every: both ends
    assert s["keyed_frames"] == 2 and s["last_frame"] - s["first_frame"] == 9, s["report"]


def check_h36m_model_on_h36m_armature():
    h = clips.read_clip(need_h36m_clip(), 99)[::2][100:170]
    obj = api.create_armature(H36M_MODEL)
    last = api.keyframe_clip(obj, h, H36M_MODEL)
    s = api.extend_motion(obj, 30, model=H36M_MODEL)
    assert s["bones"] == 32 and s["last_frame"] == math.floor(last) + 30
    got = api.read_clip(obj, H36M_MODEL, s["first_frame"], s["last_frame"])
    assert np.all(np.isfinite(got))


# ---------------------------------------------------------------- operators and UI

def check_operator_and_ui():
    assert hasattr(bpy.types, "PVRED_OT_extend_motion") and hasattr(bpy.types, "PVRED_PT_dopesheet")
    assert hasattr(bpy.types, "PVRED_PT_graph") and hasattr(bpy.types, "PVRED_UL_mapping")
    assert hasattr(bpy.types, "PVRED_OT_detect_mapping") and hasattr(bpy.types, "PVRED_OT_clear_mapping")
    assert bpy.types.PVRED_PT_view3d.bl_space_type == "VIEW_3D"  # the sidebar in the 3D viewport too
    for menu in ("DOPESHEET_MT_key", "GRAPH_MT_key", "VIEW3D_MT_pose", "VIEW3D_MT_pose_context_menu"):
        funcs = getattr(bpy.types, menu)._dyn_ui_initialize()
        assert any(getattr(f, "__name__", "") == "menu_entry" for f in funcs), menu
    obj, last = cmu_rig(70)
    bpy.context.view_layer.objects.active = obj
    settings = bpy.context.scene.pvred
    settings.model, settings.model_path, settings.frames = "FILE", CMU_MODEL, 12
    r = bpy.ops.pvred.extend_motion()  # as the Key menus call it: settings from the sidebar
    assert r == {"FINISHED"}, r
    fc = compat.find_fcurve(obj, obj.pose.bones["root"].path_from_id("location"), 0)
    assert fc.keyframe_points[-1].co[0] == math.floor(last) + 12
    r = bpy.ops.pvred.create_armature(model="FILE", model_path=CMU_MODEL)
    assert r == {"FINISHED"} and len(bpy.data.armatures) == 2
    new = bpy.context.view_layer.objects.active  # the new armature, alone selected: the next click is on it
    assert new is not obj and new.type == "ARMATURE" and new.mode == "OBJECT", (new, obj)
    assert new.select_get() and not obj.select_get()


def check_bad_input_changes_nothing():
    obj, last = cmu_rig(70)

    def op(**settings):
        return bpy.ops.pvred.extend_motion(model="FILE", model_path=CMU_MODEL, **settings)
    refused(lambda: api.read_clip(obj, CMU_MODEL, 40, 10), "frame_start must be at or before frame_end, got 40 to 10")
    refused(lambda: api.read_clip(obj, CMU_MODEL, "one", 10), "must be frame numbers")
    # no active object
    bpy.context.view_layer.objects.active = None
    refused(lambda: api.extend_motion(None, 10, model=CMU_MODEL), "no active object")
    refused(lambda: op(frames=10), "no active object")
    # not an armature
    mesh = bpy.data.objects.new("Thing", bpy.data.meshes.new("Thing"))
    bpy.context.scene.collection.objects.link(mesh)
    bpy.context.view_layer.objects.active = mesh
    refused(lambda: op(frames=10), "Thing is not an armature")
    # named before a setting that cannot apply (a trial saw the preview range's error first)
    refused(lambda: op(frames=10, observed_range="PREVIEW"), "Thing is not an armature")
    bpy.context.view_layer.objects.active = obj
    # frames <= 0: refused by the API, for the operator too (its properties have soft limits only)
    refused(lambda: api.extend_motion(obj, 0, model=CMU_MODEL), "frames to predict must be between 1 and")
    refused(lambda: op(frames=0), "frames to predict must be between 1 and")  # refused, not clamped to 1
    refused(lambda: op(frames=10, key_every=0), "key every must be at least 1, got 0")
    # arguments of the wrong type or out of range: one line each, nothing changed
    longest = int(api.MAX_SECONDS * api.scene_fps(bpy.context.scene))  # two minutes
    for call, message in (
            (lambda: api.extend_motion(obj, longest + 1, model=CMU_MODEL),
             f"between 1 and {longest} (2 minutes at this scene's frame rate), got {longest + 1}"),
            (lambda: api.extend_motion(obj, float("inf"), model=CMU_MODEL), "frames to predict must be a whole number"),
            (lambda: api.extend_motion(obj, "ten", model=CMU_MODEL), "frames to predict must be a whole number"),
            (lambda: api.extend_motion(obj, 10, model=CMU_MODEL, key_every="abc"), "key every must be a whole number"),
            (lambda: api.extend_motion(obj, 10, model=CMU_MODEL, key_every=None), "key every must be a whole number"),
            (lambda: api.extend_motion(obj, 10, model=CMU_MODEL, key_every=float("nan")), "key every must be a whole"),
            (lambda: api.extend_motion(obj, 10, model=CMU_MODEL, key_every=0), "key every must be at least 1, got 0"),
            (lambda: api.extend_motion(obj, 10, model=CMU_MODEL, observed="abc"), "observed frames must be a whole"),
            (lambda: api.extend_motion(obj, 10, model=CMU_MODEL, observed=0), "observed frames must be at least 2"),
            (lambda: api.extend_motion(obj, 10, model=CMU_MODEL, progress=5), "progress must be a callable"),
            (lambda: api.extend_motion("Armature", 10, model=CMU_MODEL), "expected a Blender object"),
    ):
        refused(call, message)
    gone = api.create_armature(CMU_MODEL, name="Gone")  # made active, as Blender's Add operators do
    bpy.data.objects.remove(gone)
    refused(lambda: api.extend_motion(gone, 10, model=CMU_MODEL), "the object was removed from the file")
    bpy.context.view_layer.objects.active = obj
    # a model file that fails to load
    broken = os.path.join(TMP, "broken.npz")
    with open(CMU_MODEL, "rb") as f, open(broken, "wb") as g:
        g.write(f.read()[:5000])
    refused(lambda: bpy.ops.pvred.extend_motion(model="FILE", model_path=broken, frames=10), "truncated")
    # too few observed frames
    short, _ = None, None
    set_fps(cmu_fps())
    short = api.create_armature(CMU_MODEL, name="Short")
    api.keyframe_clip(short, cmu_clip()[:8], CMU_MODEL)
    bpy.context.view_layer.objects.active = short
    refused(lambda: op(frames=10), f"needs at least {10 / cmu_fps():.2g} s of motion up to frame")
    # no action
    bare = api.create_armature(CMU_MODEL, name="Bare")
    bpy.context.view_layer.objects.active = bare
    refused(lambda: op(frames=10), "Bare has no action")
    # no bone matches
    other = bpy.data.objects.new("Other", bpy.data.armatures.new("Other"))
    bpy.context.scene.collection.objects.link(other)
    bpy.context.view_layer.objects.active = other
    bpy.ops.object.mode_set(mode="EDIT")
    for n in ("Foo", "Bar"):
        b = other.data.edit_bones.new(n)
        b.tail = (0, 0, 1)
    bpy.ops.object.mode_set(mode="OBJECT")
    compat.ensure_action(other, "OtherAction")
    anim.write_keys(other, other.pose.bones["Foo"], "location", np.arange(1, 100.0), np.zeros((99, 3)))
    refused(lambda: op(frames=10), "automatic mapping recognises no body part among the bones of 'Other' (Foo, Bar)")
    # NaN in the curves
    bpy.context.view_layer.objects.active = obj
    fc = compat.find_fcurve(obj, obj.pose.bones["ltibia"].path_from_id("rotation_quaternion"), 2)
    fc.keyframe_points[-3].co[1] = float("nan")
    fc.update()
    refused(lambda: op(frames=10), "bone ltibia")


# The never-move matrix: every bone's evaluated pose at every quarter frame up to the prediction's
# start, and every other take's playback, are unchanged (0.01 degrees / 0.1 mm) by Extend Motion
# at 24, 30 and 60 fps (keys at fractional frames), and in a busy scene (an unkeyed mapped bone and
# one whose keys end early, a stale curve and an object key after the motion, a second extension
# after key_every=3, a second take keying bones in Euler, drivers and constraints on other bones);
# NLA strips, a shared action, an action without this object's slot and a key at a frame that is
# not a number are refused in one line and change nothing. One check per scenario: old_frames_stay
# and refused hold the common assertions.

def _never_move_at(fps):
    obj, last = cmu_rig(60, fps)
    s = old_frames_stay(obj, lambda: api.extend_motion(obj, 12, model=CMU_MODEL), 1, last)
    assert s["first_frame"] == math.floor(last) + 1, (fps, s["first_frame"], last)


def check_earlier_frames_never_move_at_24_fps():
    _never_move_at(24)


def check_earlier_frames_never_move_at_30_fps():
    _never_move_at(30)


def check_earlier_frames_never_move_at_60_fps():
    _never_move_at(60)


def check_earlier_frames_never_move_in_a_busy_scene_extended_twice():
    """An unkeyed mapped bone and one whose keys end early, a stale curve and an object key after
    the motion, drivers and constraints on other bones, a second take keying bones in Euler:
    extended with key_every=3, then again."""
    obj, last = cmu_rig(60)
    anim.remove_channel(obj, obj.pose.bones["lhumerus"], "rotation_quaternion", 4)  # never animated
    obj.pose.bones["lhumerus"].rotation_quaternion = (0.9, 0.3, 0.1, 0.0)
    ltibia = obj.pose.bones["ltibia"]
    for i in range(4):  # keys ending at frame 30
        fc = compat.find_fcurve(obj, ltibia.path_from_id("rotation_quaternion"), i)
        for kp in reversed([kp for kp in fc.keyframe_points if kp.co[0] > 30]):
            fc.keyframe_points.remove(kp)
    compat.new_fcurve(obj, 'pose.bones["Renamed"].location', 0, "Renamed").keyframe_points.insert(200, 1.0)
    obj.keyframe_insert("location", frame=200)  # an object key far after the motion
    other = obj.pose.bones["lfingers"]
    other.constraints.new("COPY_ROTATION").target = obj
    other.driver_add("scale", 0).driver.expression = "1 + frame / 1000"  # a driver on a channel not keyed
    take = bpy.data.actions.new("EulerTake")  # another take keying bones in Euler
    own = obj.animation_data.action
    obj.animation_data.action = take
    for name in ("lfemur", "rfemur", "thorax"):
        pb = obj.pose.bones[name]
        pb.rotation_mode = "XYZ"
        for f, angle in ((1, 0.0), (30, 0.6), (60, -0.4)):
            pb.rotation_euler = (angle, 0.2, 0.0)
            pb.keyframe_insert("rotation_euler", frame=f)
    obj.animation_data.action = own
    s = old_frames_stay(obj, lambda: api.extend_motion(obj, 12, model=CMU_MODEL, key_every=3), 1, last, [take])
    assert s["first_frame"] == last + 1, (s["first_frame"], last)
    old_frames_stay(obj, lambda: api.extend_motion(obj, 9, model=CMU_MODEL), 1, s["last_frame"], [take])
    assert obj.pose.bones["lfemur"].rotation_mode == "XYZ"


def _rig_over_an_nla_strip():
    obj, last = cmu_rig(60)
    track = obj.animation_data.nla_tracks.new()
    track.strips.new("walk", 1, obj.animation_data.action)
    return obj, track


def check_nla_strips_under_an_action_are_refused_and_nothing_changes():
    obj, _ = _rig_over_an_nla_strip()
    obj.animation_data.action = bpy.data.actions.new("Tweak")
    obj.keyframe_insert("location", frame=1)
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL), "plays NLA strips")


def check_nla_tweak_mode_is_refused_and_nothing_changes():
    obj, track = _rig_over_an_nla_strip()
    obj.animation_data.action = None
    track.strips[0].select = True
    obj.animation_data.use_tweak_mode = True
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL), "plays NLA strips")


def check_a_shared_action_is_refused_and_nothing_changes():
    obj, last = cmu_rig(60)
    twin = obj.copy()
    bpy.context.scene.collection.objects.link(twin)
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL), f"also animates {twin.name}")


def check_an_action_without_a_slot_for_the_object_is_refused_and_nothing_changes():
    if not compat.LAYERED_ACTIONS:
        raise Skip("actions have slots from Blender 4.4 on")
    obj, last = cmu_rig(60)
    other = api.create_armature(CMU_MODEL, "Other")
    other.animation_data_create()
    other.animation_data.action = obj.animation_data.action
    refused(lambda: api.extend_motion(other, 10, model=CMU_MODEL), "has no slot for Other")


def _key_at_frame(value):
    obj, last = cmu_rig(60)
    fc = compat.find_fcurve(obj, obj.pose.bones["ltibia"].path_from_id("rotation_quaternion"), 1)
    fc.keyframe_points[10].co[0] = value
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL), "bone ltibia: a key of its rotation_quaternion curve")


def check_a_key_at_a_nan_frame_is_refused_and_nothing_changes():
    _key_at_frame(float("nan"))


def check_a_key_at_an_infinite_frame_is_refused_and_nothing_changes():
    _key_at_frame(float("inf"))


def check_corrupted_model_files_through_the_api_and_the_operator():
    """Corrupted model files (tests/fuzz_model_files.py) given to extend_motion and to the
    operator: one line naming the file, and nothing changes; a file whose prediction overflows
    is refused before the first key."""
    from tests import fuzz_model_files
    obj, _ = cmu_rig(60)
    work = os.path.join(TMP, "fuzz_cases")
    os.makedirs(work, exist_ok=True)
    picked = {"truncated at 0.53", "bit flips 3", "meta hidden_size = 'abc'", "meta fps = 0",
              "meta output_columns = [1, 'x']", "skeleton units_to_meters = 0", "velocity_out.bias huge values",
              "metadata not JSON", "a .npy renamed .npz", "a 300 MB member", "a member claiming 4 GB",
              "cell.gate_weights.weight wrong shape"}
    cases = [(n, p) for n, p in fuzz_model_files.cases(CMU_MODEL, work) if n in picked]
    assert len(cases) == len(picked), sorted(picked - {n for n, _ in cases})
    for _, path in cases:
        stem = os.path.splitext(os.path.basename(path))[0]
        refused(lambda p=path: api.extend_motion(obj, 10, model=p), stem)
        refused(lambda p=path: bpy.ops.pvred.extend_motion(model="FILE", model_path=p, frames=10), stem)
    overflow = dict(cases)["velocity_out.bias huge values"]
    refused(lambda: api.extend_motion(obj, 10, model=overflow), "predicted NaN or infinite values")


def check_linked_action_is_refused():
    obj, last = cmu_rig(70)
    lib_path = os.path.join(TMP, f"lib_{bpy.app.version[0]}{bpy.app.version[1]}.blend")
    act = obj.animation_data.action
    act.name = "LibAction"
    act.use_fake_user = True
    bpy.data.libraries.write(lib_path, {act}, fake_user=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj, last = cmu_rig(70)
    with bpy.data.libraries.load(lib_path, link=True) as (src, dst):
        dst.actions = ["LibAction"]
    linked = dst.actions[0]
    assert linked.library is not None
    obj.animation_data.action = linked
    bpy.context.view_layer.objects.active = obj
    refused(lambda: bpy.ops.pvred.extend_motion(model="FILE", model_path=CMU_MODEL, frames=10), "is linked from")


# ---------------------------------------------------------------- other rigs (issue: any character)

def direction_errors(ref, obj, skel, frames, mapping=None):
    """Degrees between the world directions of every mapped segment on the dataset armature `ref`
    and on `obj`, frame by frame (frames x segments)."""
    t = rig.retarget_for(obj, skel, mapping)
    P, H = [], []
    bpy.context.scene.frame_set(int(frames[0]) - 1)
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        P.append(world_heads(ref, skel.joint_names))
        H.append(world_heads(obj, t.rig.names))
    md, rd = rigs.segment_directions(skel, t, np.array(P), np.array(H))
    assert md.shape[1] >= 12, md.shape
    return rigs.angles_deg(md, rd)


def _key_free_bones(obj, names, frames):
    for n in names:
        pb = obj.pose.bones[n]
        pb.rotation_mode = "XYZ"
        for k, f in enumerate(frames):
            pb.rotation_euler = (0.02 * k, 0.0, 0.01 * k)
            pb.location = (0.0, 0.001 * k, 0.0)
            pb.keyframe_insert("rotation_euler", frame=f)
            pb.keyframe_insert("location", frame=f)
        for prop in ("rotation_euler", "location"):
            for i in range(3):
                for kp in compat.find_fcurve(obj, pb.path_from_id(prop), i).keyframe_points:
                    kp.interpolation = "LINEAR"  # a steady motion up to the last key


def check_retargeted_rig_follows_the_dataset_armature():
    """Another rest pose (A-pose arms, bent knee and spine, turned 90 degrees), random bone rolls,
    Mixamo names, an unmapped bone between mapped ones: per-frame world directions of the mapped
    segments agree with the dataset armature within 2 degrees, when keyed and when extended."""
    set_fps(cmu_fps())
    clip = cmu_clip()[:80]
    ref = api.create_armature(CMU_MODEL)
    api.keyframe_clip(ref, clip, CMU_MODEL)
    spec, expected = rigs.mixamo_like_rig(skeletons.CMU)
    obj = build_rig(spec)
    assert rig.resolve_mapping(obj, skeletons.CMU)[0] == expected
    api.keyframe_clip(obj, clip, CMU_MODEL)
    err = direction_errors(ref, obj, skeletons.CMU, np.arange(1, 81, 3))
    assert err.max() < 2.0, err.max()
    _key_free_bones(obj, ["mixamorig:Prop", "mixamorig:LeftHandIndex1"], [60, 70, 80])
    # extending: the rig has no bones for some model joints (hands, upper neck), so the model sees
    # those at rest; a dataset armature keyed with what the model reads from the rig sees the same
    ref = api.create_armature(CMU_MODEL, "Reference")
    api.keyframe_clip(ref, api.read_clip(obj, CMU_MODEL, 1, 80), CMU_MODEL)
    bpy.context.view_layer.objects.active = obj
    s_rig = api.extend_motion(obj, 25, model=CMU_MODEL, unmapped="hold")
    api.extend_motion(ref, 25, model=CMU_MODEL)
    assert s_rig["mapping_source"] == "preset mixamo", s_rig["mapping_source"]
    assert set(s_rig["unmapped_bones"]) == {"mixamorig:Prop", "mixamorig:LeftHandIndex1"}, s_rig["unmapped_bones"]
    assert "mixamorig:Prop" in s_rig["report"] and "held" in s_rig["report"], s_rig["report"]
    err = direction_errors(ref, obj, skeletons.CMU, np.arange(81, 106, 2))
    assert err.max() < 2.0, err.max()
    # held: the prop's new keys repeat its last value
    reader = anim.ChannelReader(obj)
    prop = obj.pose.bones["mixamorig:Prop"]
    vals = np.array([reader.channel(prop, "rotation_euler", 0, [f])[0] for f in (80, 90, 105)])
    np.testing.assert_allclose(vals, vals[0], atol=1e-6)
    fc = compat.find_fcurve(obj, prop.path_from_id("rotation_euler"), 0)
    assert fc.keyframe_points[-1].co[0] == 105


def check_unmapped_bones_damped_or_left_alone():
    fps = cmu_fps()
    set_fps(fps)
    spec, _ = rigs.mixamo_like_rig(skeletons.CMU)
    obj = build_rig(spec)
    api.keyframe_clip(obj, cmu_clip()[:80], CMU_MODEL)
    _key_free_bones(obj, ["mixamorig:Prop"], [60, 70, 80])
    prop = obj.pose.bones["mixamorig:Prop"]
    path = prop.path_from_id("rotation_euler")
    before = {k: v for k, v in snapshot(obj).items() if k[0] == path}
    s = api.extend_motion(obj, 25, model=CMU_MODEL, unmapped="keep")
    after = {k: v.tolist() for k, v in snapshot(obj).items() if k[0] == path}
    assert after == {k: v.tolist() for k, v in before.items()}
    assert "left alone" in s["report"], s["report"]
    obj2 = build_rig(spec, "Rig2")
    api.keyframe_clip(obj2, cmu_clip()[:80], CMU_MODEL)
    _key_free_bones(obj2, ["mixamorig:Prop"], [60, 70, 80])
    api.extend_motion(obj2, 2 * fps, model=CMU_MODEL, unmapped="damped")  # two seconds
    reader = anim.ChannelReader(obj2)
    x = reader.channel(obj2.pose.bones["mixamorig:Prop"], "rotation_euler", 0,
                       [80.0, 81.0, 80.0 + 0.4 * fps, 80.0 + 2 * fps])  # 0, 1 frame, 0.4 s, 2 s after its last key
    speed = 0.02 / 10 * fps  # radians per second, from its last keys
    assert x[1] - x[0] > 0.8 * speed / fps, x    # keeps moving at first
    assert x[3] - x[2] < 0.5 * (x[2] - x[0]), x  # and slows down
    assert x[3] - x[0] < 1.01 * speed * fallback.HALF_LIFE / math.log(2.0), x  # to a stop


def check_bad_mappings_change_nothing():
    set_fps(cmu_fps())
    spec, good = rigs.mixamo_like_rig(skeletons.CMU)
    obj = build_rig(spec)
    api.keyframe_clip(obj, cmu_clip()[:80], CMU_MODEL)
    bpy.context.view_layer.objects.active = obj
    dup = dict(good, lradius=good["lhumerus"])
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, mapping=dup), "is mapped from two joints")
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, mapping=dict(good, lradius="mixamorig:Nope")),
            "does not have")
    cyc = dict(good, lhumerus=good["lwrist"], lwrist=good["lhumerus"])
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, mapping=cyc), "a cycle")
    # the sidebar's stored list: filled by the operator, then edited into a duplicate
    r = bpy.ops.pvred.detect_mapping(preset="mixamo", model="FILE", model_path=CMU_MODEL)
    assert r == {"FINISHED"}, r
    stored = {p.joint: p.bone for p in obj.pvred_mapping.pairs}
    assert {k: v for k, v in stored.items() if v} == good and len(stored) == skeletons.CMU.n_joints
    row = next(p for p in obj.pvred_mapping.pairs if p.joint == "lradius")
    row.bone = good["lhumerus"]
    refused(lambda: bpy.ops.pvred.extend_motion(model="FILE", model_path=CMU_MODEL, frames=10),
         "is mapped from two joints")
    row.bone = ""  # no bone: the joint is left out, the list is used as it is
    s = api.extend_motion(obj, 10, model=CMU_MODEL)
    assert s["mapping_source"] == "the armature's bone list" and "lradius" in s["unmapped_joints"], s
    assert bpy.ops.pvred.clear_mapping() == {"FINISHED"}  # forgotten: the next call finds the bones again
    assert not len(obj.pvred_mapping.pairs) and obj.pvred_mapping.skeleton == ""
    s = api.extend_motion(obj, 10, model=CMU_MODEL)
    assert s["mapping_source"] != "the armature's bone list", s["mapping_source"]
    refused(lambda: api.clear_mapping(bpy.data.objects.new("Empty", None)), "Empty is not an armature")


def check_bvh_import_is_extended_with_the_bundled_cmu_model():
    obj = import_bvh(SAMPLE_BVH)
    assert bpy.context.scene.render.fps == api.get_model("cmu").meta["fps"] == 60  # the sample plays at its rate
    # its Frame Time (8 decimals) gives fps_base 1.0000002; exactly 1, so that keyframe_clip keys the
    # reference on the same whole frames as the importer
    set_fps(60)
    assert {pb.rotation_mode for pb in obj.pose.bones} == {"ZYX"}  # Euler bones as the importer makes them
    clip = cmu_clip()
    ref = api.create_armature("cmu")
    api.keyframe_clip(ref, clip, "cmu")
    last = len(clip)
    err = direction_errors(ref, obj, skeletons.CMU, np.arange(1, last + 1, 8))
    assert err.max() < 2.0, err.max()
    # extending: the BVH has no bones for some model joints (thumbs, fingers), so the model sees
    # those at rest; a dataset armature keyed with what the model reads from the BVH sees the same
    bpy.data.objects.remove(ref)
    ref = api.create_armature("cmu")
    api.keyframe_clip(ref, api.read_clip(obj, "cmu", 1, last), "cmu")
    bpy.context.view_layer.objects.active = obj
    s = api.extend_motion(obj, 25, model="cmu")
    api.extend_motion(ref, 25, model="cmu")
    assert s["mapping_source"] == "preset cmu_bvh" and s["bones"] == 31, (s["mapping_source"], s["bones"])
    assert s["first_frame"] == last + 1 and s["last_frame"] == last + 25
    err = direction_errors(ref, obj, skeletons.CMU, np.arange(last + 1, last + 26, 3))
    assert err.max() < 2.0, err.max()
    # plausible: the walk goes on (the legs keep swinging), nothing explodes
    t = rig.retarget_for(obj, skeletons.CMU)
    e = np.array([t.to_model(np.stack([anim.sample_rotations(anim.ChannelReader(obj), obj.pose.bones[n], [f])[0]
                                       for n in t.rig.names])[None])[0] for f in range(last, last + 26)])
    knee = skeletons.CMU.joint_names.index("ltibia")
    swing = np.degrees(np.ptp(np.linalg.norm(e[:, knee], axis=-1)))
    assert 5.0 < swing < 150.0, swing


def check_model_trained_on_bvh_files_drives_their_armature():
    if not BVH_MODEL:
        raise Skip("no BVH-trained model given")
    obj = import_bvh(os.path.join(BVH_DIR, "take_1.bvh"))
    bpy.context.view_layer.objects.active = obj
    mf = api.get_model(BVH_MODEL)
    # no mapping needed: the bones are the model's joints
    t = rig.retarget_for(obj, mf.skeleton)
    assert t.source == "preset dataset" and None not in t.joint_bones, t.source
    # the armature, read at the model's rate, is the clip the trainer read from the file
    expect = clips.read_clip(BVH_CLIP)
    fps = bpy.context.scene.render.fps
    step = fps / mf.meta["fps"]
    got = api.read_clip(obj, BVH_MODEL, 1, 1 + step * (len(expect) - 1))
    assert got.shape == expect.shape, (got.shape, expect.shape)
    quat_close(rotations.expmap_to_quat(got[:, 3:].reshape(len(got), -1, 3)),
               rotations.expmap_to_quat(expect[:, 3:].reshape(len(got), -1, 3)), 1e-4)
    s = api.extend_motion(obj, 20, model=BVH_MODEL)
    assert s["bones"] == mf.skeleton.n_joints and not s["unmapped_joints"] and s["keyed_frames"] == 20, s


CHECKS = checks_of(globals())

if __name__ == "__main__":
    run_as_script(CHECKS)
