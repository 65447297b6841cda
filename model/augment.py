"""Training-time augmentation (not in the paper): left-right mirrored motion (--mirror; the
mirroring itself is pvred_blender/core/mirror.py), constant per-joint rotation offsets
(--joint-offset-degrees), the error a foreign rig's rest-pose calibration puts into the input, and
the same motion played faster or slower (--speeds): a user's clip need not move at the pace of
the data set's actors."""
import numpy as np

from pvred_blender.core import rotations
from pvred_blender.core.errors import PVREDError
from pvred_blender.core.mirror import mirror_frames, mirror_permutation

from .data import Sequence


def with_mirrored(sequences, skeleton):
    """The sequences followed by their mirrored copies (names end in '/mirrored')."""
    perm = mirror_permutation(skeleton)
    return list(sequences) + [Sequence(s.name + "/mirrored", s.action, mirror_frames(skeleton, s.frames, perm))
                              for s in sequences]


def resampled(frames, speed):
    """frames (T, 3 + 3J): root position, then joint exp maps, played `speed` times as fast (1.25:
    a quarter faster, 0.8 slower), at the same frame rate: floor((T - 1) / speed) + 1 frames, the
    first and (where it falls on the grid) the last kept. Joint rotations are interpolated between
    neighbouring frames on the quaternion sphere (rotations.nlerp, so a hinge's always-zero axes
    stay zero), root positions linearly."""
    frames = np.asarray(frames, dtype=np.float64)
    T, C = frames.shape
    t = np.arange(0.0, T - 1 + 1e-9, float(speed))
    i = np.minimum(np.floor(t).astype(int), T - 2)
    w = t - i
    out = np.empty((len(t), C))
    out[:, :3] = (1.0 - w)[:, None] * frames[i, :3] + w[:, None] * frames[i + 1, :3]
    q = rotations.expmap_to_quat(frames[:, 3:].reshape(T, -1, 3))
    out[:, 3:] = rotations.quat_to_expmap(rotations.nlerp(q[i], q[i + 1], w[:, None])).reshape(len(t), C - 3)
    return out


def check_speeds(speeds):
    """--speeds ("0.8,1.25") as distinct floats, each in [0.5, 2] and not 1 (1 is the data itself;
    beyond 0.5-2 the motion stops looking human); bad input ends the run in one line."""
    values = []
    for item in (speeds or "").split(","):
        if not item.strip():
            continue
        try:
            v = float(item)
        except ValueError:
            raise PVREDError(f"--speeds must be comma-separated numbers, got {speeds!r}") from None
        if not 0.5 <= v <= 2.0 or v == 1.0:
            raise PVREDError(f"--speeds: each speed must lie between 0.5 and 2 and not be 1, got {item.strip()}")
        if v in values:
            raise PVREDError(f"--speeds: {item.strip()} is given twice")
        values.append(v)
    return values


def speeds_label(speeds):
    """The speeds as the model file records them: "0.8,1.25"."""
    return ",".join(f"{v:g}" for v in speeds)


def with_speeds(sequences, speeds):
    """The sequences followed by copies played at each of `speeds` (names end in '/speed1.25');
    a sequence of one frame has no motion to play and gets none."""
    return list(sequences) + [Sequence(f"{s.name}/speed{v:g}", s.action, resampled(s.frames, v))
                              for v in speeds for s in sequences if len(s.frames) >= 2]


def offset_joints(batch, skeleton, active, max_degrees, fraction, rng):
    """Windows (B, T, 3J) of joint exp maps with a constant calibration error per window and joint.

    A rig whose rest alignment is off by E_j (a constant rotation of joint j's global frame) hands
    the model G'_j = E_j G_j in the dataset's row-vector convention (G_j = R_j G_parent), i.e. the
    local rotations R'_j = E_j R_j E_parent^-1. The same E holds for the observed and the predicted
    frames, so the network learns to continue motion through an offset it must infer. A share
    `fraction` of the windows get offsets, each with a random axis and an angle uniform in
    [0, max_degrees]; the root (joint 0) keeps E = I (its rotation is the heading, and Human3.6M
    stores it as increments), and joints whose columns are all always zero (`active` False) take
    their parent's E, so they stay zero. Hinge joints (knees, elbows: some columns always zero)
    get offsets too, and then lose the components their columns cannot carry: the network can
    never predict those, and the same projection applies to the observed and the predicted frames.
    """
    batch = np.asarray(batch)
    B, T, C = batch.shape
    J = skeleton.n_joints
    chosen = np.flatnonzero(rng.random(B) < fraction)
    axes = rng.normal(size=(len(chosen), J, 3))
    angles = np.radians(max_degrees) * rng.random((len(chosen), J, 1))
    if not len(chosen):
        return batch
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    E = rotations.expmap_to_rotmat(axes * angles)  # (b, J, 3, 3)
    active = np.asarray(active, bool)
    joint_active = active.reshape(J, 3).any(axis=1)
    for j in range(J):
        if j == 0:
            E[:, 0] = np.eye(3)
        elif not joint_active[j]:
            E[:, j] = E[:, skeleton.parents[j]]
    R = rotations.expmap_to_rotmat(batch[chosen].reshape(len(chosen), T, J, 3).astype(np.float64))
    parent_E = E[:, [max(p, 0) for p in skeleton.parents]]
    parent_E[:, 0] = np.eye(3)
    R_new = E[:, None] @ R @ np.swapaxes(parent_E, -1, -2)[:, None]
    out = batch.copy()
    out[chosen] = rotations.rotmat_to_expmap(R_new).reshape(len(chosen), T, C).astype(batch.dtype)
    out[..., ~active] = batch[..., ~active]
    return out
