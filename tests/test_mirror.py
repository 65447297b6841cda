import os

import numpy as np
import pytest

from model import augment
from model.data import Sequence
from pvred_blender.core import clips, mirror, rootmotion, skeletons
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
