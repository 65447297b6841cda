"""Left-right mirrored training motion (data augmentation, --mirror).

Reflecting the world through the body's sagittal plane, x -> -x in the dataset axes (M =
diag(-1, 1, 1)), turns every rotation R into M R M, whose exp map is (e_x, -e_y, -e_z) (M R M is
a proper rotation about the axis -M e, det M = -1). A left joint takes its right partner's
mirrored rotation, and the root's position and position steps lose their x sign. This is a valid
motion of the same skeleton only when each joint's rest direction is its partner's mirrored,
which mirror_permutation checks.
"""
import numpy as np

from pvred_blender.core.errors import PVREDError

from .data import Sequence

LATERAL = np.array([-1.0, 1.0, 1.0])          # M applied to a position
EXPMAP_MIRROR = np.array([1.0, -1.0, -1.0])   # -M applied to an exp map


def _partner_name(name, names):
    for a, b in (("Left", "Right"), ("Right", "Left"), ("left", "right"), ("right", "left")):
        if a in name and name.replace(a, b) in names:
            return name.replace(a, b)
    if name[:1] in ("l", "r") and ({"l": "r", "r": "l"}[name[0]] + name[1:]) in names:
        return {"l": "r", "r": "l"}[name[0]] + name[1:]
    return name


def mirror_permutation(skeleton, tolerance_degrees=2.0):
    """perm[j] = the joint that takes joint j's mirrored rotation (left <-> right, others
    themselves). Rotations mirror when each joint's rest direction is its partner's mirrored
    (bone lengths do not matter to them); raises PVREDError naming the first joint whose direction
    is off by more than tolerance_degrees or whose parents do not pair."""
    names = list(skeleton.joint_names)
    perm = np.array([names.index(_partner_name(n, names)) for n in names])
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    lengths = np.linalg.norm(offsets, axis=1)
    for j, k in enumerate(perm):
        if skeleton.parents[k] != (-1 if skeleton.parents[j] < 0 else perm[skeleton.parents[j]]):
            raise PVREDError(f"skeleton {skeleton.name}: {names[j]} and {names[k]} have unmatched parents; it cannot be mirrored")
        if (lengths[j] == 0) != (lengths[k] == 0):
            raise PVREDError(f"skeleton {skeleton.name}: one of {names[j]} and {names[k]} has no offset; it cannot be mirrored")
        if lengths[j] > 0:
            cos = np.dot(offsets[k], offsets[j] * LATERAL) / (lengths[j] * lengths[k])
            if np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) > tolerance_degrees:
                raise PVREDError(f"skeleton {skeleton.name}: {names[j]}'s offset {offsets[j].tolist()} does not point "
                                 f"as {names[k]}'s mirrored ({offsets[k].tolist()}); it cannot be mirrored")
    return perm


def mirror_frames(skeleton, frames, perm=None):
    """(T, columns) dataset frames -> the same motion mirrored left to right."""
    perm = mirror_permutation(skeleton) if perm is None else perm
    frames = np.asarray(frames)
    out = np.empty_like(frames)
    out[:, 0:3] = frames[:, 0:3] * LATERAL
    for j, k in enumerate(perm):
        out[:, skeleton.joint_columns(k)] = frames[:, skeleton.joint_columns(j)] * EXPMAP_MIRROR
    return out


def with_mirrored(sequences, skeleton):
    """The sequences followed by their mirrored copies (names end in '/mirrored')."""
    perm = mirror_permutation(skeleton)
    return list(sequences) + [Sequence(s.name + "/mirrored", s.action, mirror_frames(skeleton, s.frames, perm))
                              for s in sequences]
