"""Driving any armature from a model's joints: rest-pose retargeting in numpy (no bpy).

Rotations are quaternions (w, x, y, z) in armature space. For a bone b with rest rotation B_b
(`bone.matrix_local`) and pose quaternion q_b, its armature-space rotation relative to rest is
the "delta" D_b = D_parent(b) B_b q_b B_b^-1 (Blender's pose rule: pose_bone.matrix =
parent.matrix parent.bone.matrix_local^-1 bone.matrix_local matrix_basis). The model's joints get
deltas the same way from its dataset rotations (Rodrigues(-e) about dataset axes turned by C into
Blender axes: bonespace.py), on the model's own rest pose (all exp maps zero).

A rig whose rest pose differs (A-pose, other rolls, other axes) is driven through one fixed
alignment A_j per mapped joint, chosen so that A_j turns the rig's rest segments around joint j
(towards the next mapped joints below it) onto the model's:
    D_rig(b(j)) = D_model(j) A_j,
so every mapped segment points the same way in both, frame by frame. Where model joints without
a bone lie on a segment (CMU's upper neck on a one-neck rig), their rotation is given to the bone
above: its delta is turned, by the smallest rotation, so its segments follow the model's posed
ones. Bones between mapped ones keep their own rotation; reading a rig, model joints without a
bone get no rotation of their own.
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
        return skeletons.ancestors(self.parents, b)


def model_rest_positions(skeleton):
    """The model's rest joint positions (all exp maps zero) in Blender axes, metres."""
    pos = skeletons.forward_kinematics(skeleton, np.zeros((skeleton.n_joints, 3)))
    return bonespace.dataset_to_blender_vector(pos, skeleton.units_to_meters)


_qmul = rotations.quat_multiply
_qinv = rotations.quat_conjugate


def rotations_between(v, u):
    """The smallest rotations (quaternions (..., 4)) turning directions v (..., 3) onto u."""
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    c = np.sum(v * u, axis=-1)
    q = np.concatenate([(1.0 + c)[..., None], np.cross(v, u)], axis=-1)
    opposite = c < -1.0 + 1e-12
    if np.any(opposite):  # half a turn about any axis perpendicular to v
        axis = np.cross(v[opposite], [1.0, 0.0, 0.0])
        weak = np.linalg.norm(axis, axis=-1) < 1e-6
        axis[weak] = np.cross(v[opposite][weak], [0.0, 1.0, 0.0])
        q[opposite] = np.concatenate([np.zeros(axis.shape[:-1] + (1,)), axis], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def best_rotations(vs, us):
    """Rotations (T, 4) turning directions vs (T, n, 3) onto us as well as possible (Kabsch on unit
    vectors); the smallest rotation where a set's directions lie (nearly) on one line."""
    vs = vs / np.linalg.norm(vs, axis=-1, keepdims=True)
    us = us / np.linalg.norm(us, axis=-1, keepdims=True)
    if vs.shape[1] == 1:
        return rotations_between(vs[:, 0], us[:, 0])
    # one line (parallel or opposite directions, e.g. two hips) fixes no turn about it: the smallest rotation
    spread = np.linalg.norm(np.cross(vs[:, :1], vs), axis=-1).max(axis=1)
    wide = spread >= PARALLEL
    out = np.empty(vs.shape[:1] + (4,))
    if np.any(~wide):
        out[~wide] = rotations_between(vs[~wide, 0], us[~wide, 0])
    if np.any(wide):
        U, _, Vt = np.linalg.svd(np.einsum("tni,tnj->tij", vs[wide], us[wide]))
        V = np.swapaxes(Vt, -1, -2)
        d = np.sign(np.linalg.det(V @ np.swapaxes(U, -1, -2)))
        fix = np.tile(np.eye(3), (len(d), 1, 1))
        fix[:, 2, 2] = d
        out[wide] = rotations.rotmat_to_quat(V @ fix @ np.swapaxes(U, -1, -2))
    return out


def depth_levels(parents, members):
    """The members (indices into a parent list, parents first) grouped by tree depth, as
    (index array, parent index array) per level: each level's products need only the previous
    levels', so a chain of quaternion products runs one vectorised call per level."""
    depth = {}
    for m in members:
        p = parents[m]
        depth[m] = 0 if p < 0 or p not in depth else depth[p] + 1
    levels = []
    for d in range(max(depth.values(), default=-1) + 1):
        idx = [m for m in members if depth[m] == d]
        levels.append((np.array(idx), np.array([parents[m] for m in idx])))
    return levels


class Retarget:
    """The model joint <-> rig bone correspondence and the conversions through it.

    joint_bones: per model joint, the index of its rig bone or None. Checked here: the root joint
    must have a bone, no bone may serve two joints, and each mapped joint's bone must lie below
    the bone of its nearest mapped model ancestor (anything else would make a cycle or cross branches).
    """

    def __init__(self, skeleton, rig, joint_bones, source=""):
        self.skeleton, self.rig, self.source = skeleton, rig, source
        self.preset = None    # the naming preset it was found by, if any (set by the caller)
        self.is_rigify = False  # True: the bones are deform bones moved through controls (set by the caller)
        self.joint_bones = [None if b is None else int(b) for b in joint_bones]
        self._check()
        self.bone_joint = {b: j for j, b in enumerate(self.joint_bones) if b is not None}
        self.model_rest = model_rest_positions(skeleton)
        self.alignment = self._alignments()
        # per mapped joint: its direct segments, if any passes model joints without bones (else the
        # alignment alone makes them follow, and no per-frame turn is needed)
        self._segment_joints = [self._followed_segments(j) for j in range(skeleton.n_joints)]
        # bones whose rotation reaches a mapped bone: the mapped ones and their ancestors, in order
        needed = set(self.bone_joint)
        for b in list(needed):
            needed.update(rig.ancestors(b))
        self.chain = sorted(needed)
        self.between = [b for b in self.chain if b not in self.bone_joint]  # chain bones without a joint
        self.mapped = sorted(self.bone_joint)
        self.scale = self._scale()
        self._chain_levels = depth_levels(rig.parents, self.chain)
        self._joint_levels = depth_levels(skeleton.parents, range(skeleton.n_joints))
        # per model joint: the nearest joint at or above it that has a bone (its delta's source)
        self._delta_source = [j if b is not None else self._nearest_mapped_ancestor(j)
                              for j, b in enumerate(self.joint_bones)]
        self._mapped_joints = [j for j, b in enumerate(self.joint_bones) if b is not None]
        self._write_levels = [self._split_level(idx) for idx, _ in self._chain_levels]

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
            why = "would make a cycle: that bone lies above" if b in rig.ancestors(a) else \
                "is refused: that bone is not below"
            raise PVREDError(f"mapping {skel.joint_names[j]!r} -> {rig.names[b]!r} {why} {rig.names[a]!r}, "
                             f"the bone of its model parent {skel.joint_names[p]!r}")

    # -- rest alignment -----------------------------------------------------------------------
    def _segments(self, j):
        """Rest vectors (model, rig) from joint j to the nearest mapped joints of each branch below."""
        return [(u, v) for _, u, v, _ in self._segments_to(j)]

    def _segments_to(self, j):
        """(mapped joint c, model rest vector j -> c, rig rest vector, direct) for each branch below
        j; a branch passes zero-length joints, and is `direct` when none of those has a bone (then
        only j's rotation, and those of joints without bones, turn it)."""
        out = []
        stack = [(c, True) for c in self.skeleton.children(j)]
        P, H, b = self.model_rest, self.rig.heads, self.joint_bones[j]
        while stack:
            c, direct = stack.pop()
            u = P[c] - P[j]
            mapped = self.joint_bones[c] is not None
            if mapped and np.linalg.norm(u) > MIN_SEGMENT:
                v = H[self.joint_bones[c]] - H[b]
                if np.linalg.norm(v) > 1e-9:
                    out.append((c, u, v, direct))
                    continue
            stack.extend((k, direct and not mapped) for k in self.skeleton.children(c))
        return out

    def _followed_segments(self, j):
        if self.joint_bones[j] is None:
            return []
        seg = [(c, u) for c, u, _, direct in self._segments_to(j) if direct]
        crosses = any(self.skeleton.parents[c] != j for c, _ in seg)  # a joint without a bone in between
        return seg if crosses else []

    def _alignments(self):
        A = np.tile(IDENTITY, (self.skeleton.n_joints, 1))
        for j in range(self.skeleton.n_joints):
            if self.joint_bones[j] is None:
                continue
            seg = self._segments(j)
            if seg:
                A[j] = best_rotations(np.array([[v for _, v in seg]]), np.array([[u for u, _ in seg]]))[0]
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

    def _split_level(self, idx):
        """A chain level's bones for from_model: (bones without a joint, mapped bones that take
        their joint's delta as it is and those joints, [(bone, joint)] of bones turned per frame)."""
        joint = np.array([self.bone_joint.get(b, -1) for b in idx], dtype=int)
        turned = np.array([j >= 0 and bool(self._segment_joints[j]) for j in joint], dtype=bool)
        plain = (joint >= 0) & ~turned
        return idx[joint < 0], idx[plain], joint[plain], list(zip(idx[turned], joint[turned]))

    # -- conversions --------------------------------------------------------------------------
    def bone_deltas(self, basis):
        """Armature-space deltas (T, N, 4) of the chain bones from their pose quaternions."""
        B = self.rig.rest_quats
        D = np.tile(IDENTITY, basis.shape[:-1] + (1,))
        for idx, par in self._chain_levels:  # D_b = D_parent (B_b q_b B_b^-1)
            local = _qmul(B[idx], _qmul(basis[:, idx], _qinv(B[idx])))
            D[:, idx] = np.where((par < 0)[:, None], local, _qmul(D[:, np.maximum(par, 0)], local))
        return D

    def to_model(self, basis):
        """Rig pose quaternions (T, N, 4) -> the model's exp maps (T, J, 3), joint 0 absolute."""
        basis = np.asarray(basis, dtype=np.float64)
        basis = basis / np.linalg.norm(basis, axis=-1, keepdims=True)
        D = self.bone_deltas(basis)
        skel, mj = self.skeleton, self._mapped_joints
        # mapped joints: the model's delta Dm_j = D_b A_j^-1; a joint without a bone moves with
        # the nearest mapped joint above it (its local rotation is the identity)
        Dm = np.empty(basis.shape[:1] + (skel.n_joints, 4))
        Dm[:, mj] = _qmul(D[:, [self.joint_bones[j] for j in mj]], _qinv(self.alignment[mj]))
        Dm = Dm[:, self._delta_source]
        local = np.tile(IDENTITY, Dm.shape[:-1] + (1,))
        local[:, 0] = Dm[:, 0]  # the root (joint 0, always mapped): its local rotation is its delta
        child = mj[1:]
        local[:, child] = _qmul(_qinv(Dm[:, [skel.parents[j] for j in child]]), Dm[:, child])
        return bonespace.armature_local_to_dataset(local)

    def from_model(self, expmaps, basis):
        """The model's exp maps (T, J, 3) (joint 0 absolute) -> rig pose quaternions (T, N, 4):
        mapped bones from the model, every other bone keeps its quaternion from `basis`."""
        expmaps = np.asarray(expmaps, dtype=np.float64)
        out = np.array(basis, dtype=np.float64, copy=True)
        local = bonespace.dataset_to_armature_local(expmaps)
        skel = self.skeleton
        Dm = np.empty_like(local)
        for idx, par in self._joint_levels:
            Dm[:, idx] = np.where((par < 0)[:, None], local[:, idx], _qmul(Dm[:, np.maximum(par, 0)], local[:, idx]))
        P = None
        if any(self._segment_joints):  # the model's posed joints, in armature axes
            P = bonespace.dataset_to_blender_vector(skeletons.forward_kinematics(skel, expmaps), skel.units_to_meters)
        B = self.rig.rest_quats
        mj = self._mapped_joints
        W = np.empty_like(Dm)  # each mapped bone's delta, D_b = Dm_j A_j
        W[:, mj] = _qmul(Dm[:, mj], self.alignment[mj])
        D = np.tile(IDENTITY, out.shape[:-1] + (1,))
        parents = np.tile(IDENTITY, out.shape[:-1] + (1,))  # each chain bone's parent delta
        for (idx, par), (free, plain_bones, plain_joints, turned) in zip(self._chain_levels, self._write_levels):
            has = par >= 0
            parents[:, idx[has]] = D[:, par[has]]
            if len(free):  # bones between mapped ones: their own rotation below the parent's
                D[:, free] = _qmul(parents[:, free], _qmul(B[free], _qmul(out[:, free], _qinv(B[free]))))
            D[:, plain_bones] = W[:, plain_joints]
            for b, j in turned:
                D[:, b] = self._follow_segments(j, W[:, j], Dm[:, j], P)
        mapped = self.mapped  # all mapped bones at once: q_b = B^-1 D_parent^-1 D_b B
        Bm = B[mapped]
        out[:, mapped] = _qmul(_qinv(Bm), _qmul(_qinv(parents[:, mapped]), _qmul(D[:, mapped], Bm)))
        return out

    def _follow_segments(self, j, W, Dm, P):
        """Turn the bone's delta W (T, 4) by the turn that the model joints without bones between
        joint j and the next mapped joints give its segments (e.g. CMU's upper neck on a one-neck
        rig): their rotation then goes to the mapped bone above them. Only that turn: the model's
        segments as joint j alone would carry them (its delta Dm (T, 4) on the rest vectors)
        against the posed ones, so a rest pose unlike the model's (Rigify's hip bone starts
        below the thighs) adds nothing."""
        seg = self._segment_joints[j]
        if not seg:
            return W
        rigid = np.einsum("tij,nj->tni", rotations.quat_to_rotmat(Dm), np.array([u for _, u in seg]))
        posed = np.stack([P[:, c] - P[:, j] for c, _ in seg], axis=1)
        return _qmul(best_rotations(rigid, posed), W)

    def joint_names_to_bones(self):
        """{model joint: bone name} of the mapped joints."""
        return {self.skeleton.joint_names[j]: self.rig.names[b] for j, b in enumerate(self.joint_bones)
                if b is not None}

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
