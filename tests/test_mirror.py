import os

import numpy as np
import pytest

from model import augment, data
from model.data import Sequence
from pvred_blender.core import clips, mirror, rootmotion, rotations, skeletons
from pvred_blender.core.errors import PVREDError

M = np.diag(mirror.LATERAL)


def _s11_walk(shared_data):
    path = os.path.join(shared_data, "h3.6m", "dataset", "S11", "walking_1.txt.gz")
    return clips.read_clip(path, skeletons.H36M.n_columns)[::2][:120]


def _path(skel, j):
    while j >= 0:
        yield j
        j = skel.parents[j]


def test_mirrored_human36m_motion_is_the_reflected_motion(shared_data):
    """A real S11 walk mirrored: every joint lands where its left/right partner was, reflected
    through x = 0, and the integrated root path and orientation are the reflected ones."""
    skel = skeletons.H36M
    frames = _s11_walk(shared_data)
    mirrored = mirror.mirror_frames(skel, frames)
    perm = mirror.mirror_permutation(skel)
    names = skel.joint_names
    assert names[perm[names.index("LeftArm")]] == "RightArm" and perm[names.index("Spine")] == names.index("Spine")
    J = skel.n_joints
    P = skeletons.forward_kinematics(skel, frames[:, 3:].reshape(-1, J, 3))
    Pm = skeletons.forward_kinematics(skel, mirrored[:, 3:].reshape(-1, J, 3))
    # joints below an offset whose length differs from its partner's (the wrist end sites,
    # 100 and 137.5 mm) land elsewhere along the same direction; the others mirrored to within
    # the 0.01 mm the dataset's left and right bone lengths differ by
    lengths = np.linalg.norm(skel.offsets, axis=1)
    same = [j for j in range(J) if all(abs(lengths[i] - lengths[perm[i]]) < 1.0 for i in _path(skel, j))]
    assert len(same) == J - 4
    np.testing.assert_allclose(Pm[:, perm[same]], (P @ M)[:, same], rtol=0, atol=0.05)
    # the walk really is asymmetric at each instant, so the check above could fail
    assert np.abs(Pm - P @ M).max() > 100.0
    pos, G = rootmotion.absolute_root(frames[:, :6], skel)
    pos_m, G_m = rootmotion.absolute_root(mirrored[:, :6], skel)
    np.testing.assert_allclose(pos_m, pos @ M, atol=1e-6 * np.abs(pos).max())
    np.testing.assert_allclose(G_m, M @ G @ M, atol=1e-9)
    np.testing.assert_allclose(mirror.mirror_frames(skel, mirrored), frames, atol=1e-12)


def test_with_mirrored_doubles_the_sequences(shared_data):
    seqs = [Sequence("S11/walking_1/even", "walking", _s11_walk(shared_data))]
    out = augment.with_mirrored(seqs, skeletons.H36M)
    assert [s.name for s in out] == ["S11/walking_1/even", "S11/walking_1/even/mirrored"]
    assert out[0] is seqs[0] and out[1].frames.shape == seqs[0].frames.shape


def test_an_asymmetric_skeleton_is_refused():
    """The CMU skeleton's upper arms point 3.6 degrees apart once mirrored (one subject's ASF)."""
    with pytest.raises(PVREDError, match="cannot be mirrored"):
        mirror.mirror_permutation(skeletons.CMU)


def _global_rotations(skel, expmaps):
    """G_j = R_j G_parent (the dataset's row-vector forward kinematics), (..., J, 3, 3)."""
    R = rotations.expmap_to_rotmat(expmaps)
    G = np.empty_like(R)
    for j, p in enumerate(skel.parents):
        G[..., j, :, :] = R[..., j, :, :] if p < 0 else R[..., j, :, :] @ G[..., p, :, :]
    return G


def test_joint_offsets_turn_each_joint_frame_by_one_constant_rotation(shared_data):
    """Real S11 walking windows with offsets on every window: per window and joint the global frame
    is turned by one rotation E_j, the same on every frame and at most the given angle; the root
    and the always-zero columns are untouched; the frame-to-frame motion of each joint keeps its size."""
    skel = skeletons.H36M
    frames = _s11_walk(shared_data)
    windows = np.stack([frames[i:i + 40, 3:] for i in (0, 30, 60)]).astype(np.float32)
    active = np.abs(frames[:, 3:]).std(axis=0) >= 1e-4
    out = augment.offset_joints(windows, skel, active, 60.0, 1.0, np.random.default_rng(3))
    assert out.shape == windows.shape and out.dtype == windows.dtype
    assert np.array_equal(out[..., ~active], windows[..., ~active])  # zero columns stay zero
    assert np.allclose(out[..., :3], windows[..., :3], atol=1e-5)     # the root
    J = skel.n_joints
    G = _global_rotations(skel, windows.reshape(3, 40, J, 3).astype(np.float64))
    Gn = _global_rotations(skel, out.reshape(3, 40, J, 3).astype(np.float64))
    # exact for the joints above which no hinge (a joint with some always-zero columns) lies
    hinge = set(np.flatnonzero(active.reshape(J, 3).any(axis=1) & ~active.reshape(J, 3).all(axis=1)))
    exact = [j for j in range(1, J) if active[3 * j] and not hinge.intersection(_path(skel, j))]
    assert {"Spine1", "Head", "LeftArm", "RightUpLeg"} <= {skel.joint_names[j] for j in exact}
    E = (Gn @ np.swapaxes(G, -1, -2))[:, :, exact]                     # (3, 40, joints, 3, 3)
    assert np.allclose(E, E[:, :1], atol=2e-4)                         # constant over the window
    angle = np.degrees(np.arccos(np.clip((np.trace(E[:, 0], axis1=-2, axis2=-1) - 1) / 2, -1, 1)))
    assert angle.max() <= 60.0 + 0.05 and angle.max() > 20.0
    step = G[:, 1:, exact] @ np.swapaxes(G[:, :-1, exact], -1, -2)     # the frame-to-frame turns
    step_new = Gn[:, 1:, exact] @ np.swapaxes(Gn[:, :-1, exact], -1, -2)
    assert np.allclose(np.trace(step, axis1=-2, axis2=-1), np.trace(step_new, axis1=-2, axis2=-1), atol=2e-4)


def test_joint_offsets_on_no_window_change_nothing(shared_data):
    skel = skeletons.H36M
    windows = _s11_walk(shared_data)[None, :30, 3:].astype(np.float32)
    active = np.ones(windows.shape[-1], bool)
    assert np.array_equal(augment.offset_joints(windows, skel, active, 90.0, 0.0, np.random.default_rng(0)), windows)


def test_resampled_walk_repeats_sooner_and_keeps_its_poses(shared_data):
    """--speeds on a real S11 walk: played 1.25 times as fast its gait cycle is 1.25 times
    shorter; at speed 2 it is every second frame exactly; at 0.5 the original frames come back at
    the even frames and each odd one lies halfway (in rotation) between its neighbours; always-zero
    columns stay exactly zero."""
    frames = clips.read_clip(os.path.join(shared_data, "h3.6m", "dataset", "S11", "walking_1.txt.gz"),
                             skeletons.H36M.n_columns)[::2]
    lfemur = skeletons.H36M.joint_names.index("LeftUpLeg")
    cycle = data.gait_cycle_frames(frames, lfemur)
    faster = augment.resampled(frames, 1.25)
    assert len(faster) == (len(frames) - 1) * 4 // 5 + 1
    assert abs(data.gait_cycle_frames(faster, lfemur) - cycle / 1.25) <= 1.0, (cycle, faster.shape)
    assert np.allclose(augment.resampled(frames, 2.0), frames[::2], atol=1e-9)
    slower = augment.resampled(frames, 0.5)
    q = rotations.expmap_to_quat(frames[:, 3:].reshape(len(frames), -1, 3))
    q_slow = rotations.expmap_to_quat(slower[:, 3:].reshape(len(slower), -1, 3))
    assert np.allclose(np.abs(np.sum(q_slow[::2] * q, axis=-1)), 1.0, atol=1e-9)
    to_prev = np.abs(np.sum(q_slow[1::2] * q[:-1], axis=-1))
    to_next = np.abs(np.sum(q_slow[1::2] * q[1:], axis=-1))
    assert np.allclose(to_prev, to_next, atol=1e-9)
    zero = np.all(frames == 0.0, axis=0)
    assert zero.sum() > 30 and np.all(faster[:, zero] == 0.0) and np.all(slower[:, zero] == 0.0)


def test_resampled_turns_through_the_half_turn_between_frames():
    """A joint turning from 170 to 190 degrees about x: its exp map jumps from +170 to -170 degrees
    (the same rotation stored the short way), and half-way lies 180 degrees, not 0."""
    frames = np.zeros((2, 6))
    frames[:, 3] = np.radians([170.0, -170.0])
    mid = augment.resampled(frames, 0.5)[1, 3:]
    assert np.isclose(np.linalg.norm(mid), np.pi) and np.allclose(mid[1:], 0.0)


@pytest.mark.parametrize("speeds", ["1", "3", "0.8,x", "0.2", "0.8,0.8"])
def test_bad_speeds_give_one_line(speeds):
    with pytest.raises(PVREDError, match="--speeds") as err:
        augment.check_speeds(speeds)
    assert "\n" not in str(err.value)


def test_prefixed_names_pair_and_an_unpaired_side_joint_is_named():
    """A BVH rig named my_lUpLeg / my_rUpLeg mirrors (a researcher's trial: a my_ prefix was
    refused, naming my_lfemur as its own mirror); a side joint with no partner by name says so."""
    import dataclasses
    S = skeletons.H36M
    short = tuple("my_" + n.replace("Left", "l").replace("Right", "r") for n in S.joint_names)
    np.testing.assert_array_equal(mirror.mirror_permutation(dataclasses.replace(S, joint_names=short)),
                                  mirror.mirror_permutation(S))
    lonely = dataclasses.replace(S, joint_names=tuple("odd" if n == "LeftUpLeg" else n for n in S.joint_names))
    with pytest.raises(PVREDError, match="RightUpLeg .* lies off the middle but has no partner by name"):
        mirror.mirror_permutation(lonely)
