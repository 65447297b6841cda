"""Armatures for model skeletons, and the joint <-> bone correspondence the extension drives."""
from dataclasses import dataclass

import bpy
import numpy as np

from .core import bonespace, skeletons
from .core.errors import PVREDError

MIN_BONE_LENGTH = 0.02  # metres; Blender deletes zero-length bones


def rest_positions(skeleton):
    """Rest-pose joint positions in Blender axes and metres (all rotations zero)."""
    zero = np.zeros((skeleton.n_joints, 3))
    pos = skeletons.forward_kinematics(skeleton, zero)
    return bonespace.dataset_to_blender_vector(pos, skeleton.units_to_meters)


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


def create_armature(model_file, name=None, context=None):
    """A new armature object whose bones are the model's joints, in the model's rest pose."""
    context = context or bpy.context
    skel = model_file.skeleton
    name = name or f"{skel.name}_armature"
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    context.scene.collection.objects.link(obj)
    heads = rest_positions(skel)
    view_layer = context.view_layer
    previous = view_layer.objects.active
    prev_mode = previous.mode if previous is not None else "OBJECT"
    if previous is not None and prev_mode != "OBJECT":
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
    view_layer.objects.active = previous if previous is not None else obj
    if previous is not None and prev_mode != "OBJECT":
        bpy.ops.object.mode_set(mode=prev_mode)
    return obj


@dataclass
class BoneMap:
    """Which pose bone drives each model joint (None: not on this armature)."""
    skeleton: skeletons.Skeleton
    bone_names: list          # per joint: a bone name or None
    rest_quats: np.ndarray    # (J, 4) bone.matrix_local rotation (identity for unmapped joints)
    root_rest_head: np.ndarray

    @property
    def mapped(self):
        return [j for j, b in enumerate(self.bone_names) if b is not None]

    @property
    def missing(self):
        return [self.skeleton.joint_names[j] for j, b in enumerate(self.bone_names) if b is None]


def bone_map(obj, skeleton):
    """Match the model's joints to the armature's bones by name."""
    names = [n if n in obj.data.bones else None for n in skeleton.joint_names]
    if all(n is None for n in names):
        shown = ", ".join(skeleton.joint_names[:6]) + (", ..." if skeleton.n_joints > 6 else "")
        raise PVREDError(f"no bone of {obj.name} matches the {skeleton.name} model's skeleton (missing bones: {shown})")
    if names[0] is None:
        raise PVREDError(f"{obj.name} has no bone {skeleton.joint_names[0]!r}, the {skeleton.name} model's root")
    rest = np.tile([1.0, 0.0, 0.0, 0.0], (skeleton.n_joints, 1))
    for j, n in enumerate(names):
        if n is not None:
            rest[j] = tuple(obj.data.bones[n].matrix_local.to_quaternion())
    root_head = np.array(obj.data.bones[names[0]].head_local)
    return BoneMap(skeleton, names, rest, root_head)
