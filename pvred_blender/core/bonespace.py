"""Dataset joint rotations <-> Blender pose-bone rotations, in numpy (no bpy).

A dataset exp map e_j is, in column-vector terms, the local rotation Rodrigues(-e_j) of joint j
about axes parallel to the dataset's world axes (skeletons.py). A Blender pose bone's
`rotation_quaternion` q_b acts in the bone's rest frame B_j (`bone.matrix_local`), so the same
rotation in armature axes is B q_b B^-1 (blender-api.md section 7). With C the dataset -> Blender
axis turn:   q_b = B^-1 C Rodrigues(-e) C^-1 B   and back. Quaternions are (w, x, y, z).
"""
import numpy as np

from . import rotations
from .skeletons import DATASET_TO_BLENDER

_C = rotations.rotmat_to_quat(DATASET_TO_BLENDER)


def dataset_to_basis(expmaps, rest_quats):
    """expmaps (..., J, 3) in the dataset convention, rest_quats (J, 4) -> basis quaternions (..., J, 4)."""
    rest = np.asarray(rest_quats, dtype=np.float64)
    q_dataset = rotations.expmap_to_quat(-np.asarray(expmaps, dtype=np.float64))
    q_arm = rotations.quat_multiply(_C, rotations.quat_multiply(q_dataset, rotations.quat_conjugate(_C)))
    return rotations.quat_multiply(rotations.quat_conjugate(rest), rotations.quat_multiply(q_arm, rest))


def basis_to_dataset(basis_quats, rest_quats):
    """Inverse of dataset_to_basis: basis quaternions (..., J, 4) -> dataset exp maps (..., J, 3) (|e| <= pi)."""
    rest = np.asarray(rest_quats, dtype=np.float64)
    q = np.asarray(basis_quats, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    q_arm = rotations.quat_multiply(rest, rotations.quat_multiply(q, rotations.quat_conjugate(rest)))
    q_dataset = rotations.quat_multiply(rotations.quat_conjugate(_C), rotations.quat_multiply(q_arm, _C))
    return -rotations.quat_to_expmap(q_dataset)


def dataset_to_blender_vector(v, units_to_meters):
    return np.asarray(v, dtype=np.float64) @ DATASET_TO_BLENDER.T * units_to_meters


def blender_to_dataset_vector(v, units_to_meters):
    return np.asarray(v, dtype=np.float64) @ DATASET_TO_BLENDER / units_to_meters


def root_location_from_position(position_dataset, rest_quat, rest_head, units_to_meters):
    """The root pose bone's `location` (in its rest frame) that puts its head at a dataset position."""
    head = dataset_to_blender_vector(position_dataset, units_to_meters) - np.asarray(rest_head, float)
    R = rotations.quat_to_rotmat(rest_quat)
    return head @ R  # R^T head


def root_position_from_location(location, rest_quat, rest_head, units_to_meters):
    R = rotations.quat_to_rotmat(rest_quat)
    head = np.asarray(location, float) @ R.T + np.asarray(rest_head, float)
    return blender_to_dataset_vector(head, units_to_meters)
