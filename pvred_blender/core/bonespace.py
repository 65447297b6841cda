"""Dataset joint rotations <-> rotations about Blender's armature axes, in numpy (no bpy).

A dataset exp map e_j is, in column-vector terms, the local rotation Rodrigues(-e_j) of joint j
about axes parallel to the dataset's world axes (skeletons.py). With C the dataset -> Blender
axis turn, the same rotation about armature axes is L_j = C Rodrigues(-e_j) C^-1. A pose bone's
`rotation_quaternion` q_b acts in its rest frame B_b (`bone.matrix_local`), so on an armature
whose rest pose is the model's own, q_b = B_b^-1 L_j B_b (from Blender's pose rule, retarget.py's
docstring); retarget.py
does this for any rest pose. Quaternions are (w, x, y, z).
"""
import numpy as np

from . import rotations
from .skeletons import DATASET_TO_BLENDER

_C = rotations.rotmat_to_quat(DATASET_TO_BLENDER)


def dataset_to_armature_local(expmaps):
    """Dataset exp maps (..., 3) -> local rotations about armature axes, quaternions (..., 4)."""
    q_dataset = rotations.expmap_to_quat(-np.asarray(expmaps, dtype=np.float64))
    return rotations.quat_multiply(_C, rotations.quat_multiply(q_dataset, rotations.quat_conjugate(_C)))


def armature_local_to_dataset(quats):
    """Inverse of dataset_to_armature_local (|e| <= pi)."""
    q = np.asarray(quats, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q_dataset = rotations.quat_multiply(rotations.quat_conjugate(_C), rotations.quat_multiply(q, _C))
    return -rotations.quat_to_expmap(q_dataset)


def dataset_to_blender_vector(v, units_to_meters):
    return np.asarray(v, dtype=np.float64) @ DATASET_TO_BLENDER.T * units_to_meters


def blender_to_dataset_vector(v, units_to_meters):
    return np.asarray(v, dtype=np.float64) @ DATASET_TO_BLENDER / units_to_meters
