"""Velocity at the seam (not in the paper): the first predicted frames turned towards the motion's
own constant-velocity continuation (numpy, no bpy).

PVRED's first predicted frames move slower than the motion it observed (measured: BENCHMARKS.md,
"Velocity at the seam"). With seam_frames = s > 0 each predicted joint rotation q_t (t = 1, 2, ...
model frames after the last observed one) becomes slerp(q_t, c_t, exp(-t / s)), where c_t keeps
the angular velocity of the last two observed frames, c_t = (q_0 q_-1^-1)^t q_0. Joint 0 of a
skeleton storing the root as increments (Human3.6M) already is a velocity: it is held, c_t = q_0.
Root positions (not predicted by the network) are left as they are. s = 0 is the paper's PVRED.
Joints named in `skip` (the inference setting seam_skip) keep the network's output: the hands and
toes of 60 fps mocap are its noisiest joints, whose last velocity is a poor guess in joint angles
(docs/benchmarks/seam.md).
"""
import numpy as np

from . import rotations


def blended_mask(skeleton, skip=()):
    """(J,) bool: the skeleton's joints the seam (and the self-check) blend, all but those named in
    skip (the inference setting seam_skip). The one definition of that choice."""
    return np.array([name not in skip for name in skeleton.joint_names])


def blend(observed, predicted, skeleton, seam_frames, skip=()):
    """Dataset-layout frames: observed (..., M >= 2, columns), predicted (..., n, columns) -> the
    predicted frames with the seam blend of the module docstring (a new array); skip: names of
    joints left as predicted."""
    predicted = np.array(predicted, dtype=np.float64)
    if not seam_frames:
        return predicted
    J, n = skeleton.n_joints, predicted.shape[-2]

    def joints(frames):  # (..., T, columns) -> joint quaternions (..., T, J, 4)
        return rotations.expmap_to_quat(frames[..., 3:].reshape(frames.shape[:-1] + (J, 3)))

    last_two = joints(np.asarray(observed, dtype=np.float64)[..., -2:, :])
    q_prev, q_last = last_two[..., 0, :, :].copy(), last_two[..., 1, :, :]
    if skeleton.root_rotation == "increment":  # already a velocity: held
        q_prev[..., 0, :] = q_last[..., 0, :]
    steady = rotations.keep_turning(q_prev, q_last, n)  # (..., n, J, 4)
    t = np.arange(1, n + 1, dtype=np.float64)[:, None]  # (n, 1): frames after the last observed
    weight = np.broadcast_to(np.exp(-t / float(seam_frames)) * blended_mask(skeleton, skip), steady.shape[:-1])
    q = rotations.slerp(joints(predicted), steady, weight)
    predicted[..., 3:] = rotations.quat_to_expmap(q).reshape(predicted.shape[:-1] + (3 * J,))
    return predicted
