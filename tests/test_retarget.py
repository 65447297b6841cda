"""Rest-pose retargeting, bone-mapping presets and checks, fallback extrapolation (numpy only)."""
import numpy as np
import pytest

from pvred_blender.core import bonespace, clips, fallback, mapping, retarget, rotations, skeletons
from pvred_blender.core.errors import PVREDError
from tests import rig_conventions, rigs
from tests.paths import SAMPLE_CLIP


def _rig_rest(spec, rng):
    """RigRest of a rig spec with random rest rotations (any bone frame must work)."""
    names = tuple(s[0] for s in spec)
    parents = tuple(-1 if s[1] is None else names.index(s[1]) for s in spec)
    rest = rotations.expmap_to_quat(rng.normal(size=(len(spec), 3)))
    return retarget.RigRest(names, parents, rest, np.array([s[2] for s in spec]))


def _posed_heads(rig, basis):
    """Bone heads (T, N, 3) of a rig posed by basis quaternions (rotations only, root fixed)."""
    T, N = basis.shape[:2]
    D = np.empty((T, N, 4))
    H = np.empty((T, N, 3))
    for b in range(N):
        rest_inv = rotations.quat_conjugate(rig.rest_quats[b])
        local = rotations.quat_multiply(rig.rest_quats[b], rotations.quat_multiply(basis[:, b], rest_inv))
        p = rig.parents[b]
        if p < 0:
            D[:, b], H[:, b] = local, rig.heads[b]
        else:
            D[:, b] = rotations.quat_multiply(D[:, p], local)
            H[:, b] = H[:, p] + np.einsum("tij,j->ti", rotations.quat_to_rotmat(D[:, p]), rig.heads[b] - rig.heads[p])
    return H


def _motion(rng, skel=skeletons.H36M, T=20):
    e = rng.normal(size=(T, skel.n_joints, 3)) * 0.4
    e[:, 0] = rng.normal(size=(T, 3)) * 1.0
    return e


def test_model_rest_rig_is_the_plain_bone_space_conversion(rng):
    """A rig with the model's own rest pose (any bone frames): A = identity, q_b = B^-1 L B."""
    skel = skeletons.CMU
    P = retarget.model_rest_positions(skel)
    bone_frames = rotations.expmap_to_quat(rng.normal(size=(skel.n_joints, 3)))
    rig = retarget.RigRest(skel.joint_names, skel.parents, bone_frames, P)
    t = retarget.Retarget(skel, rig, list(range(skel.n_joints)))
    np.testing.assert_allclose(np.abs(t.alignment[:, 0]), 1.0, atol=1e-9)
    assert abs(t.scale - 1.0) < 1e-9
    e = clips.read_clip(SAMPLE_CLIP, 117)[::2][:30, 3:].reshape(30, -1, 3)
    q = t.from_model(e, np.tile([1.0, 0, 0, 0], (30, skel.n_joints, 1)))
    B = rig.rest_quats
    L = bonespace.dataset_to_armature_local(e)
    expect = rotations.quat_multiply(rotations.quat_conjugate(B), rotations.quat_multiply(L, B))
    np.testing.assert_allclose(np.abs(np.sum(q * expect, -1)), 1.0, atol=1e-9)
    back = t.to_model(q)
    np.testing.assert_allclose(rotations.expmap_to_rotmat(back), rotations.expmap_to_rotmat(e), atol=1e-9)


@pytest.mark.parametrize("skel", [skeletons.H36M, skeletons.CMU], ids=lambda s: s.name)
def test_other_rest_pose_gives_the_same_world_bone_directions(rng, skel):
    spec, m = rigs.mixamo_like_rig(skel)
    rig = _rig_rest(spec, rng)
    t = mapping.build(skel, rig, m)
    e = _motion(rng, skel)
    # model joints without a bone: rotation-free (as in the data: CMU's hip joints are always zero),
    # except one between mapped joints (CMU's upper neck), whose rotation the bone above takes
    between = {"upperneck"}
    for j, b in enumerate(t.joint_bones):
        if b is None and skel.joint_names[j] not in between:
            e[:, j] = 0.0
    q = t.from_model(e, np.tile([1.0, 0, 0, 0], (len(e), len(rig.names), 1)))
    model_dirs, rig_dirs = rigs.segment_directions(skel, t, rigs.model_positions_blender(skel, e), _posed_heads(rig, q))
    assert model_dirs.shape[1] >= 14
    assert rigs.angles_deg(model_dirs, rig_dirs).max() < 1e-4
    # and back: the rig's pose read as the model's rotations gives the same directions
    e_back = t.to_model(q)
    d_back, _ = rigs.segment_directions(skel, t, rigs.model_positions_blender(skel, e_back), _posed_heads(rig, q))
    assert rigs.angles_deg(d_back, model_dirs).max() < 1e-4
    # the plain conversion (ignoring the rest pose) does not: the test can fail
    naive = retarget.Retarget.__new__(retarget.Retarget)
    naive.__dict__.update(t.__dict__)
    naive.alignment = np.tile([1.0, 0, 0, 0], (skel.n_joints, 1))
    naive._segment_joints = [[] for _ in range(skel.n_joints)]
    q_naive = naive.from_model(e, np.tile([1.0, 0, 0, 0], (len(e), len(rig.names), 1)))
    _, wrong = rigs.segment_directions(skel, t, rigs.model_positions_blender(skel, e), _posed_heads(rig, q_naive))
    assert rigs.angles_deg(model_dirs, wrong).max() > 20


def test_unmapped_bone_between_keeps_its_rotation_and_children_follow(rng):
    spec, m = rigs.mixamo_like_rig()
    rig = _rig_rest(spec, rng)
    t = mapping.build(skeletons.H36M, rig, m)
    e = _motion(rng, T=5)
    other = np.tile([1.0, 0, 0, 0], (5, len(rig.names), 1))
    spine1 = rig.index("mixamorig:SpineTwist")
    other[:, spine1] = rotations.expmap_to_quat(rng.normal(size=(5, 3)) * 0.3)
    q = t.from_model(e, other)
    np.testing.assert_allclose(q[:, spine1], other[:, spine1])
    model_pos = rigs.model_positions_blender(skeletons.H36M, e)
    d_model, d_rig = rigs.segment_directions(skeletons.H36M, t, model_pos, _posed_heads(rig, q))
    # segments not crossing the bent SpineTwist still agree; the one across it (Spine -> Spine2) may not
    assert np.median(rigs.angles_deg(d_model, d_rig)) < 1e-4


def test_presets_are_detected_from_bone_names():
    spec, m = rigs.mixamo_like_rig()
    names = [s[0] for s in spec]
    parents = [names.index(s[1]) if s[1] else -1 for s in spec]
    preset, found = mapping.detect(skeletons.H36M, names, parents)
    assert preset == "mixamo" and found == m
    preset, found = mapping.detect(skeletons.H36M, list(skeletons.H36M.joint_names), skeletons.H36M.parents)
    assert preset == "dataset" and len(found) == skeletons.H36M.n_joints
    spec, _ = rig_conventions.build("cmu_bvh")
    bvh_names = [s[0] for s in spec] + ["LThumb"]
    bvh_parents = [bvh_names.index(s[1]) if s[1] else -1 for s in spec] + [bvh_names.index("LeftHand")]
    preset, found = mapping.detect(skeletons.CMU, bvh_names, bvh_parents)
    assert preset == "cmu_bvh" and not mapping.missing_parts(skeletons.CMU, found)
    assert found["lfemur"] == "LeftUpLeg" and found["thorax"] == "Spine1" and found["lthumb"] == "LThumb"


def test_a_mixamo_rig_without_end_bones_is_mixamo_not_cmu_bvh():
    """Mixamo's FBX with Ignore Leaf Bones (no HeadTop_End, Toe_End): the CMU BVH preset maps one
    bone more (a finger) but leaves Spine2, the chest, unmapped between Spine1 and the neck, where it
    would freeze; the mixamo preset maps the chest."""
    spec, _ = rig_conventions.build("mixamo")
    names = [s[0] for s in spec]
    parents = [names.index(s[1]) if s[1] else -1 for s in spec]
    keep = [i for i, n in enumerate(names) if not n.endswith("_End")]
    cut_names = [names[i] for i in keep]
    cut_parents = [cut_names.index(names[parents[i]]) if parents[i] >= 0 else -1 for i in keep]
    assert mapping.unmapped_between(cut_names, cut_parents, mapping.preset_mapping(
        skeletons.CMU, "cmu_bvh", cut_names)) == ["mixamorig:Spine2"]
    preset, found = mapping.detect(skeletons.CMU, cut_names, cut_parents)
    assert preset == "mixamo" and found["thorax"] == "mixamorig:Spine2", (preset, found.get("thorax"))


def test_a_partial_preset_gives_way_to_automatic_mapping_which_names_what_is_missing():
    """The issue's foreign naming: cmu_bvh matched 4 bones and reported success; now automatic
    mapping maps the whole body, and with the right leg gone the check names it."""
    spec, _ = rig_conventions.build("plain")
    names = [s[0] for s in spec]
    parents = [names.index(s[1]) if s[1] else -1 for s in spec]
    preset, found = mapping.detect(skeletons.CMU, names, parents)
    assert preset == "auto" and not mapping.missing_parts(skeletons.CMU, found)
    assert found["rtibia"] == "LowerLeg_R" and found["lclavicle"] == "Shoulder_L" and found["thorax"] == "Chest"
    keep = [i for i, n in enumerate(names) if not n.endswith(("Leg_R", "Foot_R", "Toes_R"))]
    cut_names = [names[i] for i in keep]
    cut_parents = [cut_names.index(names[parents[i]]) if parents[i] >= 0 else -1 for i in keep]
    _, partial = mapping.detect(skeletons.CMU, cut_names, cut_parents)
    assert mapping.missing_parts(skeletons.CMU, partial) == ["the right leg (rfemur, rtibia, rfoot)"]
    with pytest.raises(PVREDError, match=r"automatic mapping finds no bones on 'Rig' for the right leg \(rfemur"):
        mapping.check_complete(skeletons.CMU, partial, "Rig", "automatic mapping")


@pytest.mark.parametrize("edit, message", [
    (lambda m: m.update({"LeftForeArm": m["LeftArm"]}), "mapped from two joints"),
    (lambda m: m.update({"LeftArm": "mixamorig:Nope"}), "does not have"),
    (lambda m: m.update({"Elbow": "mixamorig:Hips"}), r"model does not have \(its joints: Hips, RightUpLeg, "),
    (lambda m: m.update({"LeftArm": m["LeftHand"], "LeftHand": m["LeftArm"]}), "would make a cycle: that bone"),
    (lambda m: m.update({"LeftHand": "mixamorig:RightArm", "RightArm": ""}),
     "'LeftHand' -> 'mixamorig:RightArm' is refused: that bone is not below 'mixamorig:LeftForeArm'"),
    (lambda m: m.pop("Hips"), "root"),
])
def test_bad_mappings_are_refused_with_one_line(rng, edit, message):
    spec, m = rigs.mixamo_like_rig()
    rig = _rig_rest(spec, rng)
    m = dict(m)
    edit(m)
    with pytest.raises(PVREDError, match=message) as err:
        mapping.build(skeletons.H36M, rig, m)
    assert "\n" not in str(err.value)


def test_fallback_hold_and_damped_velocity():
    t = np.array([0.0, 0.04])
    v = np.array([[0.0, 1.0], [0.04, 1.0]])  # moving at 1 unit/s in x
    future = np.array([0.08, 0.5, 5.0])
    np.testing.assert_allclose(fallback.extrapolate(t, v, future, "hold"), [[0.04, 1.0]] * 3)
    d = fallback.extrapolate(t, v, future, "damped")
    assert 0.04 + 0.035 < d[0, 0] < 0.04 + 0.04          # almost full speed at first
    limit = 0.04 + fallback.HALF_LIFE / np.log(2.0)       # then it stops: the integral of the decay
    assert abs(d[2, 0] - limit) < 1e-4 and d[1, 0] < limit
    np.testing.assert_allclose(d[:, 1], 1.0)
    q = fallback.extrapolate(t, np.array([[1.0, 0, 0, 0], [0.99, 0.1, 0, 0]]), future, "damped", unit_quaternion=True)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0)


def test_real_human36m_clip_on_the_mixamo_like_rig(rng, shared_data):
    """A real S11 walk (rotations as stored; unmapped joints are always zero in Human3.6M but the
    thumbs and hand ends, which lie below the mapped hands) keeps every mapped segment's direction."""
    import os
    skel = skeletons.H36M
    clip_path = os.path.join(shared_data, "h3.6m", "dataset", "S11", "walking_1.txt.gz")
    clip = clips.read_clip(clip_path, skel.n_columns)[::2][:100]
    e = clip[:, 3:].reshape(len(clip), -1, 3)
    spec, m = rigs.mixamo_like_rig(skel)
    rig = _rig_rest(spec, rng)
    t = mapping.build(skel, rig, m)
    q = t.from_model(e, np.tile([1.0, 0, 0, 0], (len(e), len(rig.names), 1)))
    d_model, d_rig = rigs.segment_directions(skel, t, rigs.model_positions_blender(skel, e), _posed_heads(rig, q))
    assert rigs.angles_deg(d_model, d_rig).max() < 2.0
