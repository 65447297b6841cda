"""Driving any armature from a model's joints: rest-pose retargeting in numpy (no bpy).

Rotations are quaternions (w, x, y, z) in armature space. For a bone b with rest rotation B_b
(`bone.matrix_local`) and pose quaternion q_b, its armature-space rotation relative to rest is
the "delta" D_b = D_parent(b) B_b q_b B_b^-1 (blender-api.md section 7). The model's joints get
deltas the same way from its dataset rotations (Rodrigues(-e) about dataset axes turned by C into
Blender axes: bonespace.py), on the model's own rest pose (all exp maps zero).

A rig whose rest pose differs (A-pose, other rolls, other axes) is driven through one fixed
alignment A_j per mapped joint, chosen so that A_j turns the rig's rest segments around joint j
(towards the next mapped joints below it) onto the model's:
    D_rig(b(j)) = D_model(j) A_j,
so every mapped segment points the same way in both, frame by frame. Bones between mapped ones
keep their own rotation; model joints without a bone get no rotation of their own.
"""
from dataclasses import dataclass

import numpy as np

from . import bonespace, rotations, skeletons
from .errors import PVREDError

MIN_SEGMENT = 1e-3   # metres: shorter model segments carry no direction
PARALLEL = 1e-3      # radians: segments closer than this count as one direction

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass
class RigRest:
    """A target armature's bones at rest, parents before children."""
    names: tuple
    parents: tuple          # index into names, -1 for a top bone
    rest_quats: np.ndarray  # (N, 4) rotation of bone.matrix_local
    heads: np.ndarray       # (N, 3) bone.head_local (armature space)

    def index(self, name):
        try:
            return self.names.index(name)
        except ValueError:
            return None

    def ancestors(self, b):
        out, p = [], self.parents[b]
        while p >= 0:
            out.append(p)
            p = self.parents[p]
        return out


def model_rest_positions(skeleton):
    """The model's rest joint positions (all exp maps zero) in Blender axes, metres."""
    pos = skeletons.forward_kinematics(skeleton, np.zeros((skeleton.n_joints, 3)))
    return bonespace.dataset_to_blender_vector(pos, skeleton.units_to_meters)


def _qmul(a, b):
    return rotations.quat_multiply(a, b)


def _qinv(q):
    return rotations.quat_conjugate(q)


def rotation_between(v, u):
    """The smallest rotation (quaternion) turning direction v onto direction u."""
    v = v / np.linalg.norm(v)
    u = u / np.linalg.norm(u)
    c = float(np.dot(v, u))
    if c < -1.0 + 1e-12:  # opposite: half a turn about any axis perpendicular to v
        axis = np.cross(v, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(v, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return np.concatenate([[0.0], axis])
    q = np.concatenate([[1.0 + c], np.cross(v, u)])
    return q / np.linalg.norm(q)


def best_rotation(vs, us):
    """The rotation turning directions vs (n, 3) onto us as well as possible (Kabsch on unit
    vectors); the smallest rotation when the directions are (nearly) one."""
    vs = vs / np.linalg.norm(vs, axis=1, keepdims=True)
    us = us / np.linalg.norm(us, axis=1, keepdims=True)
    spread = max(np.arccos(np.clip(np.dot(vs[0], v), -1, 1)) for v in vs)
    if len(vs) == 1 or spread < PARALLEL:
        return rotation_between(vs.mean(axis=0), us.mean(axis=0))
    U, _, Vt = np.linalg.svd(vs.T @ us)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return rotations.rotmat_to_quat(R)


class Retarget:
    """The model joint <-> rig bone correspondence and the conversions through it.

    joint_bones: per model joint, the index of its rig bone or None. Checked here: the root joint
    must have a bone, no bone may serve two joints, and each mapped joint's bone must lie below
    the bone of its nearest mapped model ancestor (anything else would make a cycle or cross branches).
    """

    def __init__(self, skeleton, rig, joint_bones):
        self.skeleton, self.rig = skeleton, rig
        self.joint_bones = [None if b is None else int(b) for b in joint_bones]
        self._check()
        self.bone_joint = {b: j for j, b in enumerate(self.joint_bones) if b is not None}
        self.model_rest = model_rest_positions(skeleton)
        self.alignment = self._alignments()
        # bones whose rotation reaches a mapped bone: the mapped ones and their ancestors, in order
        needed = set(self.bone_joint)
        for b in list(needed):
            needed.update(rig.ancestors(b))
        self.chain = sorted(needed)
        self.scale = self._scale()

    # -- checks -------------------------------------------------------------------------------
    def _nearest_mapped_ancestor(self, j):
        p = self.skeleton.parents[j]
        while p >= 0 and self.joint_bones[p] is None:
            p = self.skeleton.parents[p]
        return p

    def _check(self):
        skel, rig, jb = self.skeleton, self.rig, self.joint_bones
        if len(jb) != skel.n_joints:
            raise PVREDError(f"mapping has {len(jb)} entries for the {skel.n_joints} joints of the {skel.name} model")
        if jb[0] is None:
            raise PVREDError(f"the mapping gives no bone to {skel.joint_names[0]!r}, the {skel.name} model's root")
        seen = {}
        for j, b in enumerate(jb):
            if b is None:
                continue
            if b in seen:
                raise PVREDError(f"bone {rig.names[b]!r} is mapped from two joints, {skel.joint_names[seen[b]]!r} "
                                 f"and {skel.joint_names[j]!r}: each bone can follow one joint")
            seen[b] = j
        for j, b in enumerate(jb):
            if b is None or j == 0:
                continue
            p = self._nearest_mapped_ancestor(j)
            a = jb[p]
            if a in rig.ancestors(b):
                continue
            why = "a cycle: it lies above" if b in rig.ancestors(a) else "it is not below"
            raise PVREDError(f"mapping {skel.joint_names[j]!r} -> {rig.names[b]!r} makes {why} {rig.names[a]!r}, "
                             f"the bone of its model parent {skel.joint_names[p]!r}")

    # -- rest alignment -----------------------------------------------------------------------
    def _segments(self, j):
        """Rest vectors (model, rig) from joint j to the nearest mapped joints of each branch below."""
        out = []
        stack = list(self.skeleton.children(j))
        P, H, b = self.model_rest, self.rig.heads, self.joint_bones[j]
        while stack:
            c = stack.pop()
            u = P[c] - P[j]
            if self.joint_bones[c] is not None and np.linalg.norm(u) > MIN_SEGMENT:
                v = H[self.joint_bones[c]] - H[b]
                if np.linalg.norm(v) > 1e-9:
                    out.append((u, v))
                    continue
            stack.extend(self.skeleton.children(c))
        return out

    def _alignments(self):
        A = np.tile(IDENTITY, (self.skeleton.n_joints, 1))
        for j in range(self.skeleton.n_joints):
            if self.joint_bones[j] is None:
                continue
            seg = self._segments(j)
            if seg:
                A[j] = best_rotation(np.array([v for _, v in seg]), np.array([u for u, _ in seg]))
            else:  # a leaf: keep its parent's alignment
                p = self._nearest_mapped_ancestor(j)
                A[j] = A[p] if p >= 0 else IDENTITY
        return A

    def _scale(self):
        """Rig size / model size over the mapped segments (root motion is scaled by it)."""
        model = rig = 0.0
        for j in range(self.skeleton.n_joints):
            if self.joint_bones[j] is not None:
                for u, v in self._segments(j):
                    model += np.linalg.norm(u)
                    rig += np.linalg.norm(v)
        return rig / model if model > 0 else 1.0

    # -- conversions --------------------------------------------------------------------------
    def _bone_deltas(self, basis):
        """Armature-space deltas (T, N, 4) of the chain bones from their pose quaternions."""
        B = self.rig.rest_quats
        D = np.tile(IDENTITY, basis.shape[:-1] + (1,))
        for b in self.chain:
            local = _qmul(B[b], _qmul(basis[:, b], _qinv(B[b])))
            p = self.rig.parents[b]
            D[:, b] = local if p < 0 else _qmul(D[:, p], local)
        return D

    def to_model(self, basis):
        """Rig pose quaternions (T, N, 4) -> the model's exp maps (T, J, 3), joint 0 absolute."""
        basis = np.asarray(basis, dtype=np.float64)
        basis = basis / np.linalg.norm(basis, axis=-1, keepdims=True)
        D = self._bone_deltas(basis)
        skel = self.skeleton
        Dm = np.empty(basis.shape[:1] + (skel.n_joints, 4))
        local = np.empty_like(Dm)
        for j, p in enumerate(skel.parents):
            b = self.joint_bones[j]
            if b is None:
                Dm[:, j] = Dm[:, p]
                local[:, j] = IDENTITY
                continue
            Dm[:, j] = _qmul(D[:, b], _qinv(self.alignment[j]))
            local[:, j] = Dm[:, j] if p < 0 else _qmul(_qinv(Dm[:, p]), Dm[:, j])
        return bonespace.armature_local_to_dataset(local)

    def from_model(self, expmaps, basis):
        """The model's exp maps (T, J, 3) (joint 0 absolute) -> rig pose quaternions (T, N, 4):
        mapped bones from the model, every other bone keeps its quaternion from `basis`."""
        expmaps = np.asarray(expmaps, dtype=np.float64)
        out = np.array(basis, dtype=np.float64, copy=True)
        local = bonespace.dataset_to_armature_local(expmaps)
        skel = self.skeleton
        Dm = np.empty_like(local)
        for j, p in enumerate(skel.parents):
            Dm[:, j] = local[:, j] if p < 0 else _qmul(Dm[:, p], local[:, j])
        B = self.rig.rest_quats
        D = np.tile(IDENTITY, out.shape[:-1] + (1,))
        for b in self.chain:
            p = self.rig.parents[b]
            parent = D[:, p] if p >= 0 else np.tile(IDENTITY, (len(out), 1))
            j = self.bone_joint.get(b)
            if j is None:
                D[:, b] = _qmul(parent, _qmul(B[b], _qmul(out[:, b], _qinv(B[b]))))
            else:
                D[:, b] = _qmul(Dm[:, j], self.alignment[j])
                out[:, b] = _qmul(_qinv(B[b]), _qmul(_qinv(parent), _qmul(D[:, b], B[b])))
        return out

    # -- root position ------------------------------------------------------------------------
    @property
    def root_bone(self):
        return self.joint_bones[0]

    def root_location(self, positions):
        """Dataset root positions (T, 3) -> the root bone's `location` (its rest frame)."""
        b = self.root_bone
        head = bonespace.dataset_to_blender_vector(positions, self.skeleton.units_to_meters) * self.scale
        return (head - self.rig.heads[b]) @ rotations.quat_to_rotmat(self.rig.rest_quats[b])

    def root_position(self, location):
        """Inverse of root_location."""
        b = self.root_bone
        R = rotations.quat_to_rotmat(self.rig.rest_quats[b])
        head = np.asarray(location, float) @ R.T + self.rig.heads[b]
        return bonespace.blender_to_dataset_vector(head / self.scale, self.skeleton.units_to_meters)
