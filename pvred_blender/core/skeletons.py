"""Skeletons of the two datasets: joint names, kinematic tree, bone offsets, column layout.

The trees are those of the published Human3.6M (Martinez et al.) and CMU (Li et al.) data tools;
the Blender checks compare this forward kinematics with the bone heads of armatures made from it.
A data frame is a row of 3 * (J + 1) numbers: one triplet of root position, then one exponential map per
joint (joint 0 = the root's global rotation). The network's pose vector is the exp maps of all
joints (the columns after the root position); the root position is never predicted.

Forward kinematics follows the dataset convention (row vectors): R_j = Rodrigues(e_j),
G_j = R_j G_parent, p_j = offset_j G_parent + p_parent. In column-vector terms (Blender, mathutils)
joint j's local rotation is therefore R_j^T = Rodrigues(-e_j): see `local_rotation_sign`.
The published code also adds mismatched channels to each offset (a legacy of a 78-channel
layout, <= 3.6 mm); that quirk is left out here on purpose, so bone lengths are exact.
"""
from dataclasses import dataclass, field

import numpy as np

from . import rotations

FORMAT_KEYS = ("name", "joint_names", "parents", "offsets", "units_to_meters", "up_axis")
ROOT_ROTATIONS = ("absolute", "increment")

# (joint name, parent index, offset from the parent in the parent's frame), Human3.6M, millimetres.
_H36M_JOINTS = (
    ('Hips', -1, (0.0, 0.0, 0.0)),
    ('RightUpLeg', 0, (-132.948591, 0.0, 0.0)),
    ('RightLeg', 1, (0.0, -442.894612, 0.0)),
    ('RightFoot', 2, (0.0, -454.206447, 0.0)),
    ('RightToeBase', 3, (0.0, 0.0, 162.767078)),
    ('RightToeBase_End', 4, (0.0, 0.0, 74.999437)),
    ('LeftUpLeg', 0, (132.948826, 0.0, 0.0)),
    ('LeftLeg', 6, (0.0, -442.894413, 0.0)),
    ('LeftFoot', 7, (0.0, -454.20659, 0.0)),
    ('LeftToeBase', 8, (0.0, 0.0, 162.767426)),
    ('LeftToeBase_End', 9, (0.0, 0.0, 74.999948)),
    ('Spine', 0, (0.0, 0.1, 0.0)),
    ('Spine1', 11, (0.0, 233.383263, 0.0)),
    ('Neck', 12, (0.0, 257.077681, 0.0)),
    ('Head', 13, (0.0, 121.134938, 0.0)),
    ('Head_End', 14, (0.0, 115.002227, 0.0)),
    ('LeftShoulder', 12, (0.0, 257.077681, 0.0)),
    ('LeftArm', 16, (0.0, 151.034226, 0.0)),
    ('LeftForeArm', 17, (0.0, 278.882773, 0.0)),
    ('LeftHand', 18, (0.0, 251.733451, 0.0)),
    ('LeftHandThumb', 19, (0.0, 0.0, 0.0)),
    ('LeftHandThumb_End', 20, (0.0, 0.0, 99.999627)),
    ('LeftWrist_End', 19, (0.0, 100.000188, 0.0)),
    ('LeftWrist_End_End', 22, (0.0, 0.0, 0.0)),
    ('RightShoulder', 12, (0.0, 257.077681, 0.0)),
    ('RightArm', 24, (0.0, 151.031437, 0.0)),
    ('RightForeArm', 25, (0.0, 278.892924, 0.0)),
    ('RightHand', 26, (0.0, 251.72868, 0.0)),
    ('RightHandThumb', 27, (0.0, 0.0, 0.0)),
    ('RightHandThumb_End', 28, (0.0, 0.0, 99.999888)),
    ('RightWrist_End', 27, (0.0, 137.499922, 0.0)),
    ('RightWrist_End_End', 30, (0.0, 0.0, 0.0)),
)

# CMU mocap in the Li et al. layout (38 joints; names of the ASF bones, *_end = end sites),
# in CMU units (1 unit = 25.4 / 0.45 mm, CMU's published factor).
_CMU_JOINTS = (
    ('root', -1, (0.0, 0.0, 0.0)),
    ('lhipjoint', 0, (0.0, 0.0, 0.0)),
    ('lfemur', 1, (1.65674, -1.80282, 0.62477)),
    ('ltibia', 2, (2.5972, -7.13576, 0.0)),
    ('lfoot', 3, (2.49236, -6.8477, 0.0)),
    ('ltoes', 4, (0.19704, -0.54136, 2.14581)),
    ('ltoes_end', 5, (0.0, 0.0, 1.11249)),
    ('rhipjoint', 0, (0.0, 0.0, 0.0)),
    ('rfemur', 7, (-1.6107, -1.80282, 0.62476)),
    ('rtibia', 8, (-2.59502, -7.12977, 0.0)),
    ('rfoot', 9, (-2.4678, -6.78024, 0.0)),
    ('rtoes', 10, (-0.23024, -0.63258, 2.13368)),
    ('rtoes_end', 11, (0.0, 0.0, 1.11569)),
    ('lowerback', 0, (0.0, 0.0, 0.0)),
    ('upperback', 13, (0.01961, 2.0545, -0.14112)),
    ('thorax', 14, (0.01021, 2.06436, -0.05921)),
    ('lowerneck', 15, (0.0, 0.0, 0.0)),
    ('upperneck', 16, (0.00713, 1.56711, 0.14968)),
    ('head', 17, (0.03429, 1.56041, -0.10006)),
    ('head_end', 18, (0.01305, 1.6256, -0.05265)),
    ('lclavicle', 15, (0.0, 0.0, 0.0)),
    ('lhumerus', 20, (3.54205, 0.90436, -0.17364)),
    ('lradius', 21, (4.86513, 0.0, 0.0)),
    ('lwrist', 22, (3.35554, 0.0, 0.0)),
    ('lhand', 23, (0.0, 0.0, 0.0)),
    ('lfingers', 24, (0.66117, 0.0, 0.0)),
    ('lfingers_end', 25, (0.53306, 0.0, 0.0)),
    ('lthumb', 23, (0.0, 0.0, 0.0)),
    ('lthumb_end', 27, (0.5412, 0.0, 0.5412)),
    ('rclavicle', 15, (0.0, 0.0, 0.0)),
    ('rhumerus', 29, (-3.49802, 0.75994, -0.32616)),
    ('rradius', 30, (-5.02649, 0.0, 0.0)),
    ('rwrist', 31, (-3.36431, 0.0, 0.0)),
    ('rhand', 32, (0.0, 0.0, 0.0)),
    ('rfingers', 33, (-0.73041, 0.0, 0.0)),
    ('rfingers_end', 34, (-0.58887, 0.0, 0.0)),
    ('rthumb', 32, (0.0, 0.0, 0.0)),
    ('rthumb_end', 36, (-0.59786, 0.0, 0.59786)),
)


@dataclass(frozen=True)
class Skeleton:
    """A kinematic tree and its data layout. Columns: 0:3 root position, then 3 per joint."""
    name: str
    joint_names: tuple
    parents: tuple
    offsets: np.ndarray = field(repr=False)
    units_to_meters: float = 1.0
    up_axis: str = "y"
    # "absolute": columns 0:6 are the root position and orientation. "increment" (Human3.6M):
    # they are the motion since the previous 50 fps frame, the position step in the previous
    # frame's root axes (see rootmotion.py).
    root_rotation: str = "absolute"

    @property
    def n_joints(self):
        return len(self.joint_names)

    @property
    def n_columns(self):
        """Columns of one data frame: root position + one exp map per joint."""
        return 3 * (self.n_joints + 1)

    @property
    def pose_columns(self):
        """Dataset columns that form the network's pose vector (all joint exp maps)."""
        return np.arange(3, self.n_columns)

    def joint_columns(self, j):
        """Dataset columns of joint j's exponential map."""
        return np.arange(3 + 3 * j, 6 + 3 * j)

    def children(self, j):
        return [k for k, p in enumerate(self.parents) if p == j]

    def to_dict(self):
        return {
            "name": self.name,
            "joint_names": list(self.joint_names),
            "parents": [int(p) for p in self.parents],
            "offsets": np.asarray(self.offsets, dtype=float).round(6).tolist(),
            "joint_columns": [self.joint_columns(j).tolist() for j in range(self.n_joints)],
            "units_to_meters": float(self.units_to_meters),
            "up_axis": self.up_axis,
            "root_rotation": self.root_rotation,
        }

    @classmethod
    def from_dict(cls, d):
        missing = [k for k in FORMAT_KEYS if k not in d]
        if missing:
            raise ValueError("skeleton is missing " + ", ".join(missing))
        texts = [d["name"], d["up_axis"], d.get("root_rotation", "absolute")]
        if not all(isinstance(t, str) for t in texts) or not isinstance(d["joint_names"], list) or \
                not all(isinstance(n, str) for n in d["joint_names"]):
            raise ValueError("skeleton name, up_axis, root_rotation and joint_names must be text")
        if not isinstance(d["parents"], list) or not all(isinstance(p, int) and not isinstance(p, bool)
                                                         for p in d["parents"]):
            raise ValueError("skeleton parents must be a list of whole numbers")
        units = d["units_to_meters"]
        if isinstance(units, bool) or not isinstance(units, (int, float)):
            raise ValueError(f"skeleton units_to_meters must be a number, got {units!r:.40}")
        names = tuple(d["joint_names"])
        parents = tuple(d["parents"])
        offsets = np.asarray(d["offsets"], dtype=np.float64)
        skel = cls(d["name"], names, parents, offsets, float(units), d["up_axis"], texts[2])
        skel.validate()
        return skel

    def validate(self):
        n = len(self.joint_names)
        if len(set(self.joint_names)) != n:
            raise ValueError("skeleton joint names are not unique")
        if len(self.parents) != n or self.offsets.shape != (n, 3):
            raise ValueError(f"skeleton has {n} joints but {len(self.parents)} parents "
                             f"and offsets of shape {self.offsets.shape}")
        for j, p in enumerate(self.parents):
            if not (p == -1 and j == 0) and not (0 <= p < j):
                raise ValueError(f"skeleton joint {j} ({self.joint_names[j]}) has parent {p}: "
                                 "parents must precede children, root first")
        if not np.all(np.isfinite(self.offsets)):
            raise ValueError("skeleton offsets are not finite")
        if not (np.isfinite(self.units_to_meters) and 1e-6 <= self.units_to_meters <= 1e3):
            raise ValueError(f"skeleton units_to_meters must be a finite number in [1e-6, 1000], "
                             f"got {self.units_to_meters!r}")
        longest = float(np.abs(self.offsets).max(initial=0.0)) * self.units_to_meters
        if longest > MAX_OFFSET_METRES:  # beyond any body: forward kinematics would overflow to NaN
            raise ValueError(f"skeleton offsets reach {longest:.3g} m, more than a body's {MAX_OFFSET_METRES:g} m")
        if self.root_rotation not in ROOT_ROTATIONS or self.up_axis != "y":
            raise ValueError(f"skeleton root_rotation {self.root_rotation!r} / up_axis {self.up_axis!r} not supported")


MAX_OFFSET_METRES = 100.0  # the longest offset a skeleton file may give one joint


def _make(name, table, units, up_axis, root_rotation):
    names = tuple(t[0] for t in table)
    parents = tuple(t[1] for t in table)
    offsets = np.array([t[2] for t in table], dtype=np.float64)
    skel = Skeleton(name, names, parents, offsets, units, up_axis, root_rotation)
    skel.validate()
    return skel


H36M = _make("h36m", _H36M_JOINTS, 0.001, "y", "increment")
CMU = _make("cmu", _CMU_JOINTS, 25.4 / 0.45 / 1000.0, "y", "absolute")
SKELETONS = {"h36m": H36M, "cmu": CMU}

# Dataset exp map e_j and the column-vector local rotation of joint j: Rodrigues(sign * e_j).
local_rotation_sign = -1.0

# Dataset axes (y up) -> Blender axes (z up): v_blender = DATASET_TO_BLENDER @ v_dataset,
# a +90 degree turn about x, so dataset +z (the subjects' forward) becomes Blender -y.
DATASET_TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def ancestors(parents, j):
    """The indices above j in a parent list (-1 = top), nearest first."""
    out, p = [], parents[j]
    while p >= 0:
        out.append(p)
        p = parents[p]
    return out


def moving(parents, mask):
    """(J,) bool: the joints whose rotation moves at least one joint of `mask` ((J,) bool), i.e.
    those with a descendant in it."""
    out = np.zeros(len(parents), dtype=bool)
    for k in np.flatnonzero(mask):
        out[ancestors(parents, k)] = True
    return out


def forward_kinematics(skeleton, expmaps, root_position=None):
    """Joint positions in the dataset convention.

    expmaps: (..., J, 3) exponential maps of all joints (joint 0 = global rotation).
    root_position: (..., 3) or None (root at the origin). Returns (..., J, 3).
    Joint 0's exp map is used as the root's orientation: for "increment" skeletons pass the
    absolute orientation (rootmotion.absolute_root) to place the body in the world.
    """
    expmaps = np.asarray(expmaps, dtype=np.float64)
    R = rotations.expmap_to_rotmat(expmaps)  # (..., J, 3, 3)
    lead = expmaps.shape[:-2]
    G = np.empty(lead + (skeleton.n_joints, 3, 3))
    P = np.empty(lead + (skeleton.n_joints, 3))
    for j, p in enumerate(skeleton.parents):
        if p < 0:
            G[..., j, :, :] = R[..., j, :, :]
            P[..., j, :] = skeleton.offsets[j] if root_position is None else skeleton.offsets[j] + root_position
        else:
            G[..., j, :, :] = R[..., j, :, :] @ G[..., p, :, :]
            P[..., j, :] = np.einsum("k,...kl->...l", skeleton.offsets[j], G[..., p, :, :]) + P[..., p, :]
    return P
