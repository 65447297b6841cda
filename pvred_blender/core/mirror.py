"""Left-right mirroring of dataset motion (numpy): the training augmentation (`--mirror`) and the
engine's mirror averaging use these definitions.

Reflecting the world through the body's sagittal plane, x -> -x in the dataset axes (M =
diag(-1, 1, 1)), turns every rotation R into M R M, whose exp map is (e_x, -e_y, -e_z) (M R M is
a proper rotation about -M e, det M = -1). A left joint takes its right partner's mirrored
rotation, and the root's position and position steps lose their x sign. This is a motion of the
same skeleton only when each joint's rest direction is its partner's mirrored, which
mirror_permutation checks (bone lengths do not enter the rotations).
"""
import numpy as np

from . import rotations
from .errors import PVREDError

LATERAL = np.array([-1.0, 1.0, 1.0])          # M applied to a position
EXPMAP_MIRROR = np.array([1.0, -1.0, -1.0])   # -M applied to an exp map
TOLERANCE_DEGREES = 2.0


def _partner_name(name, names):
    for a, b in (("Left", "Right"), ("Right", "Left"), ("left", "right"), ("right", "left")):
        if a in name and name.replace(a, b) in names:
            return name.replace(a, b)
    # a leading l/r, of the name or after a prefix ("my_lfemur", "rig:rhand")
    seps = [i for i in (name.find("_"), name.find(":")) if i >= 0]
    for cut in (0, min(seps) + 1) if seps else (0,):
        head, tail = name[:cut], name[cut:]
        swapped = head + {"l": "r", "r": "l"}.get(tail[:1], "") + tail[1:]
        if tail[:1] in ("l", "r") and swapped in names:
            return swapped
    return name


def mirror_permutation(skeleton, tolerance_degrees=TOLERANCE_DEGREES):
    """perm[j] = the joint that takes joint j's mirrored rotation (left <-> right, others
    themselves). Raises PVREDError naming the first pair whose rest directions differ by more than
    tolerance_degrees once mirrored, or whose parents do not pair."""
    names = list(skeleton.joint_names)
    perm = np.array([names.index(_partner_name(n, names)) for n in names])
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    lengths = np.linalg.norm(offsets, axis=1)
    for j, k in enumerate(perm):
        if skeleton.parents[k] != (-1 if skeleton.parents[j] < 0 else perm[skeleton.parents[j]]):
            raise PVREDError(f"skeleton {skeleton.name}: {names[j]} and {names[k]} have unmatched parents; "
                             "it cannot be mirrored")
        if (lengths[j] == 0) != (lengths[k] == 0):
            raise PVREDError(f"skeleton {skeleton.name}: one of {names[j]} and {names[k]} has no offset; "
                             "it cannot be mirrored")
        if lengths[j] > 0:
            cos = np.dot(offsets[k], offsets[j] * LATERAL) / (lengths[j] * lengths[k])
            off = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) > tolerance_degrees
            if off and j == k:
                raise PVREDError(f"skeleton {skeleton.name}: {names[j]} (offset {offsets[j].tolist()}) lies off the "
                                 f"middle but has no partner by name (Left/Right, left/right, or a leading l/r); "
                                 f"it cannot be mirrored")
            if off:
                raise PVREDError(f"skeleton {skeleton.name}: {names[j]}'s offset {offsets[j].tolist()} does not point "
                                 f"as {names[k]}'s mirrored ({offsets[k].tolist()}); it cannot be mirrored")
    return perm


def mirror_frames(skeleton, frames, perm=None):
    """Dataset frames (..., columns) -> the same motion mirrored left to right."""
    perm = mirror_permutation(skeleton) if perm is None else perm
    frames = np.asarray(frames)
    joints = frames[..., 3:].reshape(frames.shape[:-1] + (skeleton.n_joints, 3))
    out = np.empty_like(frames)
    out[..., :3] = frames[..., :3] * LATERAL
    mirrored = np.empty_like(joints)
    mirrored[..., perm, :] = joints * EXPMAP_MIRROR
    out[..., 3:] = mirrored.reshape(frames.shape[:-1] + (-1,))
    return out


def average_frames(a, b):
    """The mean of two dataset poses (..., columns): each joint's rotation halfway between the two
    (normalised sum of hemisphere-aligned quaternions), positions averaged."""
    shape = a.shape[:-1] + (-1, 3)
    q = rotations.quat_continuity(np.stack([rotations.expmap_to_quat(a[..., 3:].reshape(shape)),
                                            rotations.expmap_to_quat(b[..., 3:].reshape(shape))]), axis=0)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., :3] = 0.5 * (a[..., :3] + b[..., :3])
    out[..., 3:] = rotations.quat_to_expmap(q[0] + q[1]).reshape(a.shape[:-1] + (-1,))
    return out
