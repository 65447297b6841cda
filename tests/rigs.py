"""A test rig unlike the dataset armature (numpy only; the Blender suite builds it as an armature).

From the Human3.6M skeleton: Mixamo names (`mixamorig:` prefix, Spine/Spine1/Spine2, an unmapped
Spine1 between the mapped spine bones), another rest pose (arms lowered towards an A-pose, elbows
and one knee bent, the whole body turned 90 degrees about the vertical), random bone directions
and rolls, and two bones no model covers (a finger and a prop).
"""
import numpy as np

from pvred_blender.core import bonespace, rotations, skeletons
from pvred_blender.core.retarget import model_rest_positions

PREFIX = "mixamorig:"
# Human3.6M joint -> Mixamo bone (the mixamo preset's table, spelled out to test it)
H36M_TO_MIXAMO = {"Hips": "Hips", "Spine": "Spine", "Spine1": "Spine2", "Neck": "Neck", "Head": "Head",
                  **{s + p: s + p for s in ("Left", "Right")
                     for p in ("UpLeg", "Leg", "Foot", "ToeBase", "Shoulder", "Arm", "ForeArm", "Hand")}}
# rest-pose changes, as local rotations about armature axes (axis-angle vectors, radians)
REST_CHANGES = {"LeftArm": (0.0, 1.1, 0.4), "RightArm": (0.2, -1.2, 0.0), "LeftForeArm": (0.0, 0.0, 0.5),
                "RightLeg": (0.3, 0.0, 0.0), "Spine1": (0.15, 0.0, 0.0)}
TURN = (0.0, 0.0, np.pi / 2)  # the whole rig faces another way at rest


def rest_pose_heads(skeleton=skeletons.H36M, changes=REST_CHANGES, turn=TURN):
    """Joint positions (armature space, metres) of the model skeleton posed by `changes` and turned."""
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


def mixamo_like_rig(seed=3):
    """[(name, parent name or None, head, tail, roll)] in parent-first order, and the mapping."""
    rng = np.random.default_rng(seed)
    skel = skeletons.H36M
    heads = rest_pose_heads()
    j = {n: i for i, n in enumerate(skel.joint_names)}
    spec = []

    def add(name, parent, head):
        direction = rng.normal(size=3)
        tail = head + 0.08 * direction / np.linalg.norm(direction)
        spec.append((PREFIX + name, None if parent is None else PREFIX + parent, head, tail, float(rng.uniform(-np.pi, np.pi))))

    add("Hips", None, heads[j["Hips"]])
    add("Spine", "Hips", heads[j["Spine"]])
    add("Spine1", "Spine", 0.5 * (heads[j["Spine"]] + heads[j["Spine1"]]))  # no model joint
    add("Spine2", "Spine1", heads[j["Spine1"]])
    add("Neck", "Spine2", heads[j["Neck"]])
    add("Head", "Neck", heads[j["Head"]])
    for side in ("Left", "Right"):
        add(side + "UpLeg", "Hips", heads[j[side + "UpLeg"]])
        add(side + "Leg", side + "UpLeg", heads[j[side + "Leg"]])
        add(side + "Foot", side + "Leg", heads[j[side + "Foot"]])
        add(side + "ToeBase", side + "Foot", heads[j[side + "ToeBase"]])
        add(side + "Shoulder", "Spine2", heads[j[side + "Shoulder"]])
        add(side + "Arm", side + "Shoulder", heads[j[side + "Arm"]])
        add(side + "ForeArm", side + "Arm", heads[j[side + "ForeArm"]])
        add(side + "Hand", side + "ForeArm", heads[j[side + "Hand"]])
    add("LeftHandIndex1", "LeftHand", heads[j["LeftHand"]] + [0.0, 0.03, -0.05])  # a finger
    add("Prop", "Hips", heads[j["Hips"]] + [0.2, 0.0, 0.0])                       # a prop
    mapping = {k: PREFIX + v for k, v in H36M_TO_MIXAMO.items()}
    return spec, mapping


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
