"""A test rig unlike the dataset armature (numpy only; the Blender suite builds it as an armature).

From the Human3.6M skeleton: Mixamo names (`mixamorig:` prefix, Spine/Spine1/Spine2, an unmapped
Spine1 between the mapped spine bones), another rest pose (arms lowered towards an A-pose, elbows
and one knee bent, the whole body turned 90 degrees about the vertical), random bone directions
and rolls, and two bones no model covers (a finger and a prop).
"""
import numpy as np

from pvred_blender.core import bonespace, mapping, rotations, skeletons
from pvred_blender.core.retarget import model_rest_positions

PREFIX = "mixamorig:"
# rest-pose changes by Mixamo bone name, as local rotations about armature axes (axis-angle, radians)
REST_CHANGES = {"LeftArm": (0.0, 1.1, 0.4), "RightArm": (0.2, -1.2, 0.0), "LeftForeArm": (0.0, 0.0, 0.5),
                "RightLeg": (0.3, 0.0, 0.0), "Spine2": (0.15, 0.0, 0.0)}
TURN = (0.0, 0.0, np.pi / 2)  # the whole rig faces another way at rest


def rest_pose_heads(skeleton, changes, turn=TURN):
    """Joint positions (armature space, metres) of the model skeleton posed by `changes`
    ({joint: axis-angle}) and turned as a whole."""
    P0 = model_rest_positions(skeleton)
    P = np.empty_like(P0)
    G = [None] * skeleton.n_joints
    for j, p in enumerate(skeleton.parents):
        local = rotations.expmap_to_rotmat(np.asarray(changes.get(skeleton.joint_names[j], (0, 0, 0)), float))
        if p < 0:
            G[j], P[j] = local, P0[j]
        else:
            G[j] = G[p] @ local
            P[j] = P[p] + G[p] @ (P0[j] - P0[p])
    T = rotations.expmap_to_rotmat(np.asarray(turn, float))
    return P @ T.T


def mixamo_like_rig(skeleton=skeletons.H36M, seed=3):
    """[(name, parent name or None, head, tail, roll)] parents first, and the expected mapping.

    Bones for the joints of the mixamo preset table (spelled out here through the table's names),
    an unmapped SpineTwist between the Spine bone and the next mapped bone above it, a finger and
    a prop; every bone with a random direction and roll."""
    rng = np.random.default_rng(seed)
    table = mapping.PRESETS[skeleton.name]["mixamo"]
    bone_joint = {b: j for j, b in table.items()}
    heads = rest_pose_heads(skeleton, {bone_joint[b]: v for b, v in REST_CHANGES.items()})
    index = {n: i for i, n in enumerate(skeleton.joint_names)}
    parent_bone = {}
    for joint, bone in table.items():
        p = skeleton.parents[index[joint]]
        while p >= 0 and skeleton.joint_names[p] not in table:
            p = skeleton.parents[p]
        parent_bone[bone] = table[skeleton.joint_names[p]] if p >= 0 else None
    spine_kids = [b for b, p in parent_bone.items() if p == "Spine"]
    twist_head = 0.5 * (heads[index[bone_joint["Spine"]]] + heads[index[bone_joint[spine_kids[0]]]])
    for b in spine_kids:
        parent_bone[b] = "SpineTwist"
    order = [b for j, b in sorted((index[j], b) for j, b in table.items())]
    order.insert(order.index("Spine") + 1, "SpineTwist")
    spec = []

    def add(name, parent, head):
        direction = rng.normal(size=3)
        tail = head + 0.08 * direction / np.linalg.norm(direction)
        spec.append((PREFIX + name, None if parent is None else PREFIX + parent, np.asarray(head, float), tail,
                     float(rng.uniform(-np.pi, np.pi))))

    for b in order:
        add(b, parent_bone.get(b, "Spine"), twist_head if b == "SpineTwist" else heads[index[bone_joint[b]]])
    hand = heads[index[bone_joint["LeftHand"]]]
    add("LeftHandIndex1", "LeftHand", hand + [0.0, 0.03, -0.05])  # a finger
    add("Prop", "Hips", heads[index[bone_joint["Hips"]]] + [0.2, 0.0, 0.0])  # a prop
    return spec, {j: PREFIX + b for j, b in table.items()}


def segment_directions(skeleton, retarget, model_positions, rig_heads):
    """Unit directions of every mapped segment (joint -> next mapped joint below it) in the model's
    posed joints (T, J, 3) and the rig's posed bone heads (T, N, 3): two arrays (T, S, 3)."""
    pairs = []
    for jj in range(skeleton.n_joints):
        b = retarget.joint_bones[jj]
        if b is None:
            continue
        for c in _mapped_below(skeleton, retarget, jj):
            pairs.append((jj, c))
    m = np.stack([model_positions[:, c] - model_positions[:, jj] for jj, c in pairs], 1)
    r = np.stack([rig_heads[:, retarget.joint_bones[c]] - rig_heads[:, retarget.joint_bones[jj]] for jj, c in pairs], 1)
    return m / np.linalg.norm(m, axis=-1, keepdims=True), r / np.linalg.norm(r, axis=-1, keepdims=True)


def _mapped_below(skeleton, retarget, j):
    out, stack = [], list(skeleton.children(j))
    P = retarget.model_rest
    while stack:
        c = stack.pop()
        if retarget.joint_bones[c] is not None and np.linalg.norm(P[c] - P[j]) > 1e-3:
            out.append(c)
        else:
            stack.extend(skeleton.children(c))
    return out


def model_positions_blender(skeleton, expmaps):
    """Posed model joints (T, J, 3) in Blender axes, metres, root at the origin."""
    pos = skeletons.forward_kinematics(skeleton, expmaps)
    return bonespace.dataset_to_blender_vector(pos, skeleton.units_to_meters)


def angles_deg(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))
