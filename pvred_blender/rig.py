"""Armatures for model skeletons, and the joint <-> bone correspondence the extension drives."""
import bpy
import numpy as np

from .core import mapping as mapping_core
from .core import retarget, rigify_layout, rotations
from .core.errors import PVREDError

MIN_BONE_LENGTH = 0.02  # metres; Blender deletes zero-length bones


def _tail(skeleton, heads, j):
    """Tail: towards the children (their mean head), else along the parent's direction."""
    kids = [k for k in skeleton.children(j) if np.linalg.norm(heads[k] - heads[j]) > 1e-6]
    if kids:
        target = np.mean([heads[k] for k in kids], axis=0)
        if np.linalg.norm(target - heads[j]) > MIN_BONE_LENGTH:
            return target
    p = skeleton.parents[j]
    direction = np.array([0.0, 0.0, 1.0])
    while p >= 0:
        d = heads[j] - heads[p]
        if np.linalg.norm(d) > 1e-6:
            direction = d / np.linalg.norm(d)
            break
        j, p = p, skeleton.parents[p]
    return heads[j] + direction * max(MIN_BONE_LENGTH, 0.05)


def create_armature(model_file, name, context):
    """A new armature object whose bones are the model's joints, in the model's rest pose, linked
    into the context's active collection, made the active and only selected object in Object Mode
    (as Blender's own Add operators leave a new object: the next click extends it)."""
    skel = model_file.skeleton
    name = name or f"{skel.name}_armature"
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    (getattr(context, "collection", None) or context.scene.collection).objects.link(obj)
    heads = retarget.model_rest_positions(skel)
    view_layer = context.view_layer
    previous = view_layer.objects.active
    if previous is not None and previous.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        bones = []
        for j, jname in enumerate(skel.joint_names):
            eb = arm.edit_bones.new(jname)
            eb.head = heads[j].tolist()
            eb.tail = _tail(skel, heads, j).tolist()
            eb.roll = 0.0
            eb.use_connect = False
            if skel.parents[j] >= 0:
                eb.parent = bones[skel.parents[j]]
            bones.append(eb)
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    for pb in obj.pose.bones:
        pb.rotation_mode = "QUATERNION"
    for other in view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    return obj


def upright_rotation(obj):
    """The smallest rotation (quaternion) turning the armature's axes so that the world's up is +Z.

    The model's root rotation is relative to gravity, and the extension works in armature axes:
    an armature whose space is Y-up inside an object turned 90 degrees about X (how Blender's FBX
    importer brings Mixamo, Unreal and Character Creator rigs in) would look lying down to the
    model. Only the tilt is removed, never the heading: a character turned about the vertical
    (in the object, or in its armature space) is predicted exactly as one facing the other way,
    and scale only changes units (the retarget's scale follows the rig's size)."""
    m = np.array(obj.matrix_world.to_3x3(), dtype=np.float64)
    if abs(np.linalg.det(m)) < 1e-12:
        raise PVREDError(f"{obj.name!r} has a zero scale: give the armature object a non-zero scale")
    up = np.linalg.solve(m, [0.0, 0.0, 1.0])  # the world's up, in armature axes
    return retarget.rotations_between(up, np.array([0.0, 0.0, 1.0]))


def rig_rest(obj):
    """The armature's bones at rest, parents before children, in upright armature axes
    (armature space turned by upright_rotation: the pose quaternions are unchanged by it)."""
    bones = list(obj.data.bones)
    depth = {b.name: len(b.parent_recursive) for b in bones}
    bones.sort(key=lambda b: depth[b.name])  # stable: keeps Blender's order within a depth
    names = tuple(b.name for b in bones)
    where = {n: i for i, n in enumerate(names)}
    parents = tuple(where[b.parent.name] if b.parent is not None else -1 for b in bones)
    rest = np.array([tuple(b.matrix_local.to_quaternion()) for b in bones], dtype=np.float64).reshape(-1, 4)
    heads = np.array([tuple(b.head_local) for b in bones], dtype=np.float64).reshape(-1, 3)
    up = upright_rotation(obj)
    rest = rotations.quat_multiply(np.broadcast_to(up, rest.shape), rest)
    heads = heads @ rotations.quat_to_rotmat(up).T
    return retarget.RigRest(names, parents, rest, heads)


def stored_mapping(obj, skeleton):
    """{joint: bone} kept on the armature object for this skeleton (sidebar list), or None."""
    m = getattr(obj, "pvred_mapping", None)
    if m is None or m.skeleton != skeleton.name or not len(m.pairs):
        return None
    return {p.joint: p.bone for p in m.pairs}


def store_mapping(obj, skeleton, mapping, preset=""):
    """Write a full {joint: bone} list (every model joint, "" where unmapped) onto the object."""
    m = obj.pvred_mapping
    m.pairs.clear()
    for joint in skeleton.joint_names:
        p = m.pairs.add()
        p.joint, p.bone = joint, mapping.get(joint, "") or ""
    m.skeleton, m.preset = skeleton.name, preset


def clear_mapping(obj):
    """Forget the bone list stored on the object (Extend Motion then finds the bones each call)."""
    m = getattr(obj, "pvred_mapping", None)
    if m is not None:
        m.pairs.clear()
        m.skeleton = m.preset = ""


def preset_source(preset):
    """Where a mapping came from, for reports."""
    return "automatic mapping" if preset == "auto" else f"preset {preset}"


def resolve_mapping(obj, skeleton, mapping=None, allow_partial=False, rest=None):
    """({joint: bone}, where it came from, the preset name or None). mapping: None (the object's stored list, else the
    naming preset that maps the whole body, else automatic mapping), a preset name, or a
    {joint: bone} dict. A mapping found from names (None without a stored list, or a preset
    name) must map the torso, head, arms and legs unless allow_partial; a stored list or a
    dict is the user's own choice and is taken as it is. rest: the armature's rig_rest, if read."""
    rest = rest or rig_rest(obj)
    if mapping is None:
        stored = stored_mapping(obj, skeleton)
        if stored is not None:
            return stored, "the armature's bone list", None
        preset, found = mapping_core.detect(skeleton, rest.names, rest.parents)
    elif isinstance(mapping, str):
        preset, found = mapping, mapping_core.preset_mapping(skeleton, mapping, rest.names, rest.parents)
    elif isinstance(mapping, dict):
        return dict(mapping), "the given mapping", None
    else:
        raise PVREDError(f"mapping must be None, a preset name or a {{joint: bone}} dict, got {type(mapping).__name__}")
    if not allow_partial:
        mapping_core.check_complete(skeleton, found, obj.name, preset_source(preset), rest.names)
    return found, preset_source(preset), preset


def deform_rest(rest, skeleton, joint_to_bone):
    """A RigRest of only the mapped bones, each parented to the bone of its nearest mapped model
    ancestor: the deforming chain the user sees on a rig whose deform bones are moved by
    constraints (Rigify's thighs hang from ORG- bones, not from the hips' deform bone)."""
    order = [(skeleton.joint_names.index(j), b) for j, b in joint_to_bone.items()
             if b and j in skeleton.joint_names and b in rest.names]
    order.sort()
    joint_of = {j: i for i, (j, _) in enumerate(order)}
    parents = []
    for j, _ in order:
        p = skeleton.parents[j]
        while p >= 0 and p not in joint_of:
            p = skeleton.parents[p]
        parents.append(joint_of[p] if p >= 0 else -1)
    idx = [rest.names.index(b) for _, b in order]
    return retarget.RigRest(tuple(b for _, b in order), tuple(parents), rest.rest_quats[idx], rest.heads[idx])


def retarget_for(obj, skeleton, mapping=None, allow_partial=False):
    """The Retarget driving obj's bones from the model's joints (checked: PVREDError if bad);
    its `preset` is the preset name where the mapping was found from bone names, else None, and
    `is_rigify` says the mapped bones are a Rigify rig's deform bones, moved through its controls."""
    rest = rig_rest(obj)
    joint_to_bone, source, preset = resolve_mapping(obj, skeleton, mapping, allow_partial, rest)
    mapped = [b for b in joint_to_bone.values() if b]
    is_rigify = (rigify_layout.is_rigify(rest.names) and bool(mapped)
                 and all(b in rigify_layout.READ_BONES for b in mapped))
    if is_rigify:
        rest = deform_rest(rest, skeleton, joint_to_bone)
    target = mapping_core.build(skeleton, rest, joint_to_bone, source)
    target.preset, target.is_rigify = preset, is_rigify
    return target
