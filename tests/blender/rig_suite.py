"""Checks on the rigs animators have, inside real Blender (run like suite.py, by tests/test_blender.py).

Armatures built with the real bone names, rest poses and hierarchy of each convention
(tests/rig_conventions.py), keyed with the shipped CMU walk through automatic mapping.
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)  # a script Blender runs: the repository's packages from this checkout

import bpy
import numpy as np

from pvred_blender import api, compat, report, rig
from pvred_blender.core import automap, mapping, rigify_layout, skeletons
from tests import rig_conventions
from tests.blender.blender_helpers import (
    CMU_MODEL,
    H36M_CLIP,
    angles_between,
    build_rig,
    checks_of,
    cmu_clip,
    cmu_fps,
    continues_the_walk_at,
    deform_heads,
    drawn,
    evaluated_pose,
    have_h36m_clip,
    key_leg_ik_from_fk,
    pose_change,
    refused,
    rigify_rig,
    run_as_script,
    set_fps,
    set_switches,
    world_heads,
)


def _needed_joints(skeleton):
    model = automap.model_parts(skeleton)
    out = {model.hips, model.head, model.spine[0], model.spine[-1], model.neck[0]}
    return out | {j for s in "LR" for p, j in model.sides[s].items() if p not in ("hipjoint",)}


def _world_rotations(obj, names):
    return np.array([np.array((obj.matrix_world @ obj.pose.bones[n].matrix).to_3x3().normalized()) for n in names])


def turn_errors(ref, obj, skeleton, frames):
    """Degrees between how far each mapped joint has turned since frames[0] on the dataset
    armature `ref` and how far its bone has turned on `obj` (world space, Blender's evaluated
    pose): the motion itself, whatever the rig's proportions and rest pose."""
    t = rig.retarget_for(obj, skeleton)
    # a bone standing for joints the rig lacks (one neck bone for CMU's two) turns by both: left out
    joints = [j for j, b in enumerate(t.joint_bones) if b is not None and not t._segment_joints[j]]
    model_names = [skeleton.joint_names[j] for j in joints]
    bone_names = [t.rig.names[t.joint_bones[j]] for j in joints]
    turns = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        turns.append((_world_rotations(ref, model_names), _world_rotations(obj, bone_names)))
    out = []
    for (m, b) in turns[1:]:
        dm = m @ np.swapaxes(turns[0][0], -1, -2)
        db = b @ np.swapaxes(turns[0][1], -1, -2)
        out.append(angles_between(dm, db))
    return np.array(out), model_names


def check_every_convention_is_mapped_and_driven_without_a_hand_mapping():
    """Mixamo, CMU BVH, CC_Base, Unreal's mannequin, 3ds Max Biped, VRM, plain and Blender names,
    with extra roots, twist/share bones, fingers and IK helpers: keyed from the CMU walk and
    extended by the default call, every body part is mapped (torso, neck, head, both arms and
    legs with clavicles and toes), each mapped bone turns as its joint on the dataset armature
    (within 2 degrees),
    and the mapping found is stored as the armature's bone list."""
    set_fps(cmu_fps())
    clip = cmu_clip()[:60]
    ref = api.create_armature(CMU_MODEL, "Reference")
    api.keyframe_clip(ref, clip, CMU_MODEL)
    for convention in rig_conventions.CONVENTIONS:
        spec, _ = rig_conventions.build(convention)
        obj = build_rig(spec, convention)
        api.keyframe_clip(obj, clip, CMU_MODEL)
        err, joints = turn_errors(ref, obj, skeletons.CMU, np.arange(1, 61, 6))
        assert err.max() < 2.0, (convention, err.max(), joints[int(err.max(0).argmax())])
        bpy.context.view_layer.objects.active = obj
        s = api.extend_motion(obj, 10, model=CMU_MODEL)
        assert _needed_joints(skeletons.CMU) <= set(s["mapping"]), (convention, _needed_joints(skeletons.CMU) -
                                                                    set(s["mapping"]))
        expected_source = {"mixamo": "preset mixamo", "cmu_bvh": "preset cmu_bvh"}.get(convention,
                                                                                        "automatic mapping")
        assert s["mapping_source"] == expected_source, (convention, s["mapping_source"])
        assert f"bones found by {report._readable_source(s['mapping_source'])}" in s["report"], s["report"]
        assert rig.stored_mapping(obj, skeletons.CMU) == {**{j: "" for j in skeletons.CMU.joint_names},
                                                          **s["mapping"]}
        h36m, _, _ = rig.resolve_mapping(obj, skeletons.H36M)
        assert _needed_joints(skeletons.H36M) <= set(h36m), (convention, _needed_joints(skeletons.H36M) - set(h36m))


def check_a_rig_missing_a_limb_is_refused_unless_partial_is_asked_for():
    """Plain names without the right leg: the default call refuses in one line naming the leg and
    how to map it, and changes nothing; allow_partial=True extends the bones found."""
    set_fps(cmu_fps())
    spec, _ = rig_conventions.build("plain")
    spec = [s for s in spec if not s[0].endswith(("Leg_R", "Foot_R", "Toes_R"))]
    obj = build_rig(spec, "NoRightLeg")
    found, source, _ = rig.resolve_mapping(obj, skeletons.CMU, allow_partial=True)
    assert source == "automatic mapping" and "rfemur" not in found and found["lfemur"] == "UpperLeg_L"
    api.keyframe_clip(obj, cmu_clip()[:40], CMU_MODEL, mapping=found)
    message = "automatic mapping finds no bones on 'NoRightLeg' for the right leg (rfemur, rtibia, rfoot)"
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL), message)
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL, allow_partial="yes"),
            "allow_partial must be True or False")
    refused(lambda: api.detect_mapping(obj, CMU_MODEL), message)
    assert not len(obj.pvred_mapping.pairs)
    s = api.extend_motion(obj, 10, model=CMU_MODEL, allow_partial=True)
    assert s["keyed_frames"] == 10 and "rfemur" in s["unmapped_joints"], s
    assert not mapping.missing_parts(skeletons.H36M, rig.resolve_mapping(
        build_rig(rig_conventions.build("plain")[0], "Whole"), skeletons.H36M)[0])


def check_drivers_and_constraints_on_mapped_bones_are_named():
    """A driver on a mapped bone's rotation refuses the call in one line naming the bone (new keys
    would never show) and changes nothing; a Copy Rotation constraint and an IK constraint (on
    the shin, chain of 2: shin and thigh) on mapped bones are named in the report's warning."""
    set_fps(cmu_fps())
    obj = build_rig(rig_conventions.build("plain")[0], "Plain")
    api.keyframe_clip(obj, cmu_clip()[:40], CMU_MODEL)
    fc = obj.pose.bones["Hand_L"].driver_add("rotation_quaternion", 1)
    fc.driver.expression = "0.1"
    refused(lambda: api.extend_motion(obj, 10, model=CMU_MODEL), "drivers set the rotation or location of mapped bones "
         "(Hand_L), so new keys would not show")
    obj.pose.bones["Hand_L"].driver_remove("rotation_quaternion", 1)
    obj.pose.bones["Head"].constraints.new("COPY_ROTATION").target = obj
    ik = obj.pose.bones["LowerLeg_R"].constraints.new("IK")
    ik.chain_count = 2
    s = api.extend_motion(obj, 10, model=CMU_MODEL)
    assert s["overridden_bones"] == ["UpperLeg_R", "LowerLeg_R", "Head"], s["overridden_bones"]
    assert "warning: constraints on 3 mapped bones may override the new keys (UpperLeg_R, LowerLeg_R, Head)" \
        in s["report"], s["report"]


def check_auto_picks_each_dataset_model_on_its_own_armature():
    """Model Auto (the default) on the bundled models' own armatures playing their own data picks
    that model (a real S11 walk on the Human3.6M armature, the CMU sample walk on the CMU one, and
    on the armature Add Model Armature makes for the humanoid model, which has the CMU names); a rig
    with the CMU database's BVH names gets the CMU model too; foreign rigs (Unreal, Mixamo names)
    get the licence-clean model (api.foreign_model, no Human3.6M motion); the report says which and why."""
    from pvred_blender import settings as extend_settings
    from pvred_blender.core import clips
    set_fps(cmu_fps())
    settings = bpy.context.scene.pvred
    settings.model = "auto"
    cmu_names = "the armature has the CMU data's bone names"
    cases = [("cmu", cmu_clip()[:60], None, api.foreign_model(), cmu_names),
             ("humanoid", cmu_clip()[:60], None, api.foreign_model(), cmu_names)]
    if have_h36m_clip():
        cases.append(("h36m", clips.read_clip(H36M_CLIP, skeletons.H36M.n_columns)[::2][:60], None, "h36m",
                      "the armature has its joint names"))
    for convention in ("unreal", "mixamo"):  # Mixamo's Hips, Spine, LeftUpLeg, ... are BVH names, not CMU's
        cases.append(("foreign", cmu_clip()[:60], rig_conventions.build(convention)[0], api.foreign_model(),
                      "the armature is named like neither data set"))
    cases.append(("foreign", cmu_clip()[:60], rig_conventions.build("cmu_bvh")[0], api.foreign_model(), cmu_names))
    # the licence-clean model with the most kinds of motion, where installed (it is, in a clone)
    assert api.foreign_model() == "cmu_extra", api.bundled_models()
    for _, _, _, expected, _ in cases:  # the model an animator's rig gets holds no Human3.6M motion
        assert expected == "h36m" or not any("h36m" in d for d in api.get_model(expected).meta["data"]), expected
    for model, clip, spec, expected, reason in cases:
        if spec is None:
            obj = api.create_armature(model, f"{model}_armature")
            api.keyframe_clip(obj, clip, model)
        else:
            obj = build_rig(spec, "Mannequin")
            api.keyframe_clip(obj, clip, "cmu")
        bpy.context.view_layer.objects.active = obj
        assert api.auto_choice(obj) == (expected, reason), (model, api.auto_choice(obj))
        # the sidebar's seconds are those of the model Auto picks (Human3.6M 25 fps, the others 60)
        assert extend_settings.model_fps(settings, obj) == api.get_model(expected).meta["fps"], (model, expected)
        s = api.extend_motion(obj, 10)
        assert s["model"] == expected, (model, s["report"])
        assert s["report"].endswith(f"; Auto chose {expected}: {reason}"), s["report"]
    assert extend_settings.model_fps(settings, None) == api.get_model(api.foreign_model()).meta["fps"]
    settings.model = "FILE"
    assert extend_settings.model_fps(settings, obj) is None


def _copy_armature(src, name, turn, scale):
    """A copy of src's bones whose armature space is turned by `turn` (a 3x3 Matrix) and scaled
    by 1/scale, inside an object turned back by turn^-1 and scaled by `scale`: the same bones
    in the world, as Blender's FBX importer makes Y-up rigs (turn = -90 degrees about X, 0.01)."""
    from mathutils import Matrix
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    for b in src.data.bones:
        eb = arm.edit_bones.new(b.name)
        eb.head, eb.tail = (0, 0, 0), (0, 1, 0)
        rot = turn @ b.matrix_local.to_3x3()
        eb.matrix = Matrix.Translation(turn @ b.head_local / scale) @ rot.to_4x4()
        eb.length = b.length / scale
        if b.parent is not None:
            eb.parent = arm.edit_bones[b.parent.name]
    bpy.ops.object.mode_set(mode="OBJECT")
    obj.matrix_world = turn.inverted().to_4x4() @ Matrix.Diagonal((scale, scale, scale, 1.0))
    for pb in obj.pose.bones:
        pb.rotation_mode = "QUATERNION"
    return obj


def _world_heads(obj, frames):
    out = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        out.append([tuple(obj.matrix_world @ pb.head) for pb in obj.pose.bones])
    return np.array(out)


def check_armature_transform_does_not_change_the_prediction():
    """The CMU armature, a copy built Y-up inside an object turned 90 degrees about X and scaled
    0.01 (an FBX import), and a copy turned 90 degrees about the vertical and moved: keyed with
    the same clip and extended, every bone's world position agrees with the plain rig's (turned
    and moved with the object), before and on the predicted frames, within 1 mm. The Y-up one
    looked lying down to the model before."""
    from mathutils import Matrix
    set_fps(cmu_fps())
    clip = cmu_clip()[:60]
    plain = api.create_armature(CMU_MODEL, "Plain")
    fbx = _copy_armature(plain, "FBX", Matrix.Rotation(-np.pi / 2, 3, "X"), 0.01)
    turned = _copy_armature(plain, "Turned", Matrix.Rotation(np.pi / 2, 3, "Z"), 1.0)
    turned.location = (2.0, -1.0, 0.0)
    frames = np.arange(50, 86, 5)
    for obj in (plain, fbx, turned):
        api.keyframe_clip(obj, clip, CMU_MODEL)
        bpy.context.view_layer.objects.active = obj
        api.extend_motion(obj, 25, model=CMU_MODEL)
    want = _world_heads(plain, frames)
    # the turned character walks where it faces: the plain rig's motion turned and moved with it
    turned_want = want @ np.array(Matrix.Rotation(-np.pi / 2, 3, "Z")).T + np.array([2.0, -1.0, 0.0])
    for obj, expected in ((fbx, want), (turned, turned_want)):
        err = np.linalg.norm(_world_heads(obj, frames) - expected, axis=-1)
        assert err.max() < 1e-3, (obj.name, err.max(), frames[int(err.max(1).argmax())])


def check_rigify_rig_is_extended_through_its_controls():
    """Rigify (generated by the bundled add-on), limbs in FK, the CMU walk keyed onto its FK
    controls through the deform bones: the deform bones turn as the dataset armature's joints;
    the default call continues the deform bones' walk (hip-relative error at 160-560 ms at most
    0.7 of holding the pose, the mean of four cuts), keys the controls, and no earlier frame moves."""
    set_fps(cmu_fps())
    clip = cmu_clip()[:100]
    obj = rigify_rig()
    set_switches(obj, 1.0)
    found, source, _ = rig.resolve_mapping(obj, skeletons.CMU)
    assert source == "preset rigify" and found["lfemur"] == "ORG-thigh.L" and found["thorax"] == "ORG-spine.003"
    api.keyframe_clip(obj, clip, CMU_MODEL)
    ref = api.create_armature(CMU_MODEL, "Reference")
    api.keyframe_clip(ref, clip, CMU_MODEL)
    err, joints = turn_errors(ref, obj, skeletons.CMU, np.arange(1, 81, 8))
    # every bone with a control follows its joint; the lower back turns with the hips and the
    # upper neck bends between neck and head on Rigify's spine (rigify_layout.CONTROL)
    driven_joints = [i for i, j in enumerate(joints) if found[j] in rigify_layout.CONTROL]
    assert len(driven_joints) == len(joints) - 2, joints
    assert err[:, driven_joints].max() < 1.0, (err.max(0), joints)
    bpy.data.objects.remove(ref)
    bpy.context.view_layer.objects.active = obj
    # a control the animator never keyed (held where it is: it must not move earlier frames either)
    from pvred_blender import anim
    shoulder = obj.pose.bones["shoulder.L"]
    assert shoulder.rotation_mode == "YXZ"  # Rigify's; keyframe_clip keys it in its own mode
    anim.remove_channel(obj, shoulder, *anim.rotation_property(shoulder))
    shoulder.rotation_euler = (0.0, 0.4, 0.0)
    summaries, ratio, each, moved = continues_the_walk_at(obj)
    s = summaries[0]
    assert s["mapping_source"] == "preset rigify" and "thigh_fk.L" in s["controls"], s
    assert all("22 Rigify controls (moving 23 bones)" in s["report"] and "IK to FK" not in s["report"]
               for s in summaries), [s["report"] for s in summaries]
    assert ratio.max() <= 0.7, (ratio, each)
    assert moved[0] < 1e-5, moved


def check_rigify_legs_in_ik_are_switched_to_fk():
    """The same walk with the legs in IK (their IK controls keyed from the FK walk): the default
    call continues it as well, switches the legs to FK at its first key (IK_FK keyed, constant)
    and says so; no earlier frame moves."""
    set_fps(cmu_fps())
    obj = rigify_rig()
    set_switches(obj, 1.0)
    api.keyframe_clip(obj, cmu_clip()[:100], CMU_MODEL)
    fk = deform_heads(obj, np.arange(1, 81, 5))
    key_leg_ik_from_fk(obj, np.arange(1, 101))
    ik = deform_heads(obj, np.arange(1, 81, 5))
    # the same walk to within a few cm (the IK plane follows the thigh control, not the knee)
    assert np.linalg.norm(ik - fk, axis=-1).max() < 0.1, np.linalg.norm(ik - fk, axis=-1).max()
    summaries, ratio, each, moved = continues_the_walk_at(obj)
    assert all(s["switched_to_fk"] == ["left leg", "right leg"] for s in summaries), summaries
    s = summaries[-1]
    assert "switched the left leg, right leg from IK to FK at frame 67" in s["report"], s["report"]
    assert ratio.max() <= 0.7, (ratio, each)
    assert moved[0] < 1e-5, moved
    bpy.context.scene.frame_set(70)  # the last cut (observed to frame 66) switched at frame 67
    assert obj.pose.bones["thigh_parent.L"]["IK_FK"] == 1.0
    bpy.context.scene.frame_set(66)
    assert obj.pose.bones["thigh_parent.L"]["IK_FK"] == 0.0


def check_rigify_rig_keyed_on_a_few_controls_keeps_its_earlier_frames():
    """Only the thighs and the torso keyed (the other controls never animated): the default call
    keys every control, and no bone's pose changes on any earlier frame (unkeyed controls hold
    what they showed, not the last pose the writer tried)."""
    import math
    set_fps(24)
    obj = rigify_rig()
    set_switches(obj, 1.0)
    for f in range(1, 61):
        for name, side in (("thigh_fk.L", 1), ("thigh_fk.R", -1)):
            pb = obj.pose.bones[name]
            angle = 0.25 * math.sin(f / 5)
            pb.rotation_mode = "QUATERNION"
            pb.rotation_quaternion = (math.cos(angle), side * math.sin(angle), 0, 0)
            pb.keyframe_insert("rotation_quaternion", frame=f)
        torso = obj.pose.bones["torso"]
        torso.location = (0, 0.02 * f, 0)
        torso.keyframe_insert("location", frame=f)
    frames = np.append(np.arange(1, 60, 3.5), 60.0)  # up to the last observed frame, fractional ones too
    before = evaluated_pose(obj, frames)
    modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    s = api.extend_motion(obj, 20)
    assert s["mapping_source"] == "preset rigify" and "spine_fk.002" in s["controls"], s["report"]
    deg, m = pose_change(before, evaluated_pose(obj, frames))
    assert deg < 0.01 and m < 1e-4, (deg, m)
    # every control keeps its rotation mode (Rigify's shoulders are YXZ Euler), keyed in it
    assert {pb.name: pb.rotation_mode for pb in obj.pose.bones} == modes
    assert modes["shoulder.L"] == "YXZ" and "shoulder.L" in s["controls"]
    assert compat.find_fcurve(obj, obj.pose.bones["shoulder.L"].path_from_id("rotation_euler"), 0) is not None
    _check_options_greyed_on_rigify(obj)


def _check_options_greyed_on_rigify(obj):
    """The sidebar greys out the settings a Rigify rig cannot use, and their tooltips say why."""
    from pvred_blender import settings as extend_settings
    from pvred_blender import ui
    bpy.context.view_layer.objects.active = obj
    settings = bpy.context.scene.pvred
    settings.reduce_keys = True  # its Tolerance row shows
    rows = {r[1]: r[2] for r in drawn(ui._draw_panel, bpy.context) if r[0] == "prop"}
    greyed = {name for name, enabled in rows.items() if not enabled}
    assert greyed == set(extend_settings.NOT_ON_RIGIFY), greyed
    for name in greyed:
        assert "Rigify" in bpy.ops.pvred.extend_motion.get_rna_type().properties[name].description, name
        assert "Rigify" in settings.bl_rna.properties[name].description, name
    plain = api.create_armature("cmu", "Plain")
    bpy.context.view_layer.objects.active = plain
    assert all(r[2] for r in drawn(ui._draw_panel, bpy.context)), "greyed out on a plain armature"


def _still_clip(frames, n, skeleton, idle_radians=0.0):
    """n frames holding the pose of frames[0] where it stands (the root's columns rebuilt for no
    travel or turn: a skeleton may store them as increments), with an idle sway (a slow sine of
    idle_radians on the exp maps of the joints the pose turns) when asked."""
    from pvred_blender.core import rootmotion
    clip = np.repeat(np.asarray(frames[:1], dtype=np.float64), n, axis=0)
    position, orientation = rootmotion.absolute_root(clip[:1, :6], skeleton)
    clip[:, :6] = rootmotion.relative_root(np.repeat(position, n, axis=0), np.repeat(orientation, n, axis=0),
                                           skeleton)
    sway = idle_radians * np.sin(2 * np.pi * np.arange(n) / n)[:, None]
    clip[:, 6:] += sway * (np.abs(frames[:1, 6:]) > 1e-6)  # always-zero columns stay zero
    return clip


def check_a_still_pose_is_held_within_3_mm_over_a_second():
    """A character standing still, or idling with a small sway, under the default call (Model
    Auto, the self-check on): every bone head stays within 3 mm of where it was on the last
    observed frame for the next second, on the dataset armatures, a Mixamo-named rig and a Rigify
    rig; the report says the pose was held. Self-Check off is plain PVRED, which moves."""
    from pvred_blender.core import clips
    set_fps(cmu_fps())
    fps = cmu_fps()
    cmu = cmu_clip()
    cases = [("cmu", lambda: api.create_armature("cmu", "cmu_armature"), "cmu", cmu[40:41]),
             ("mixamo", lambda: build_rig(rig_conventions.build("mixamo")[0], "Mannequin"), "cmu", cmu[40:41]),
             ("rigify", rigify_rig, "cmu", cmu[40:41])]
    if have_h36m_clip():
        h36m = clips.read_clip(H36M_CLIP, skeletons.H36M.n_columns)[::2]
        cases.insert(0, ("h36m", lambda: api.create_armature("h36m", "h36m_armature"), "h36m", h36m[30:31]))
    for label, make, model, pose in cases:
        for idle in (0.0, 0.002):  # 0.002 rad on every turned joint: the hands sway about 5 mm
            obj = make()
            n = int(1.2 * fps)
            skeleton = api.get_model(model).skeleton
            last = api.keyframe_clip(obj, _still_clip(pose, n // (2 if model == "h36m" else 1), skeleton, idle), model)
            bpy.context.view_layer.objects.active = obj
            names = [pb.name for pb in obj.pose.bones]
            s = api.extend_motion(obj, int(fps))
            assert s["still"] and "the pose is held" in s["report"], (label, idle, s["report"])
            bpy.context.scene.frame_set(int(last))
            before = world_heads(obj, names)
            worst = 0.0
            for f in range(int(last) + 1, int(last) + int(fps) + 1):
                bpy.context.scene.frame_set(f)
                worst = max(worst, float(np.linalg.norm(world_heads(obj, names) - before, axis=-1).max()))
            assert worst < 0.003, (label, idle, worst)
            bpy.data.objects.remove(obj)


CHECKS = checks_of(globals())

if __name__ == "__main__":
    run_as_script(CHECKS)
