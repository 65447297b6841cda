"""Rigs whose deform bones are moved by constraints (Rigify): read what the viewport shows, key the
controls the animator animates.

Reading: the scene is evaluated at each observed time and the deform bones' armature-space
rotations (constraints, IK and drivers included) are turned into pose quaternions along the
deforming chain (rig.deform_rest), as if those bones were parented to one another.
Writing: per new frame, the controls are set from the top of the tree down: each control is
turned by the rotation that still separates its deform bone from the prediction (measured after
the controls above it were set and the rig re-evaluated), then the root control is moved so the
hips land where predicted. The controls' values are then keyed. Limbs in IK at the last observed
frame are switched to FK from the first new key (their IK_FK switch keyed, constant), so the
keyed FK controls show; the report says which.
"""
import math

import mathutils
import numpy as np

from . import anim, rig
from .core import rigify_layout, rotations

_qmul = rotations.quat_multiply
_qinv = rotations.quat_conjugate


def _evaluate(scene, time):
    frame = math.floor(time + 1e-9)
    scene.frame_set(int(frame), subframe=float(time - frame))


def _rotation(matrix):
    return np.array(tuple(matrix.to_3x3().normalized().to_quaternion()))


def _rest(obj, names):
    return np.array([tuple(obj.data.bones[n].matrix_local.to_quaternion()) for n in names])


def read(obj, target, times, scene):
    """(pose quaternions (T, N, 4) of the deform chain, the root bone's `location` (T, 3) in its
    rest frame) at scene-frame times, from the evaluated pose."""
    frame = scene.frame_current
    names = target.rig.names
    B = _rest(obj, names)
    parents = np.array(target.rig.parents)
    root = names[target.root_bone]
    root_rest = obj.data.bones[root]
    q_arm = np.empty((len(times), len(names), 4))
    heads = np.empty((len(times), 3))
    try:
        for i, t in enumerate(times):
            _evaluate(scene, t)
            q_arm[i] = [_rotation(obj.pose.bones[n].matrix) for n in names]
            heads[i] = tuple(obj.pose.bones[root].head)
    finally:
        scene.frame_set(frame)
    # the pose quaternion each bone would have under its chain parent: B^-1 B_p Q_p^-1 Q (root: B^-1 Q)
    basis = _qmul(_qinv(B), q_arm)
    child = parents >= 0
    p = parents[child]
    basis[:, child] = _qmul(_qinv(B[child]), _qmul(B[p], _qmul(_qinv(q_arm[:, p]), q_arm[:, child])))
    location = (heads - np.array(tuple(root_rest.head_local))) @ rotations.quat_to_rotmat(
        np.array(tuple(root_rest.matrix_local.to_quaternion())))
    return rotations.quat_continuity(basis), location


def _armature_rotations(obj, target, basis):
    """Armature-space rotations (F, N, 4) of the deform chain from its pose quaternions: the
    retarget's deltas (in upright axes, rig.upright_rotation) turned back into the armature's
    axes, times each bone's rest rotation."""
    up = rig.upright_rotation(obj)
    deltas = _qmul(_qinv(up), _qmul(target.bone_deltas(basis), up))
    return _qmul(deltas, _rest(obj, target.rig.names))


def _control_levels(obj, controls):
    """The controls grouped by their depth in Blender's bone tree, top first."""
    depth = {c: len(obj.data.bones[c].parent_recursive) for c in controls}
    return [[c for c in controls if depth[c] == d] for d in sorted(set(depth.values()))]


def ik_limbs(obj, time, scene):
    """{limb ("left leg", ...): its IK_FK value} of the limbs whose switch is below 1 (IK, or
    blended) at `time`."""
    frame = scene.frame_current
    _evaluate(scene, time)
    try:
        values = {limb: float(obj.pose.bones[bone].get(rigify_layout.SWITCH, 1.0))
                  for limb, bone in rigify_layout.LIMB_SWITCHES.items() if bone in obj.pose.bones}
        return {limb: v for limb, v in values.items() if v < 1.0 - 1e-6}
    finally:
        scene.frame_set(frame)


def write(obj, target, key_times, basis, root_location, end, where, hold=True, key_type=None):
    """Key the controls so the deform chain takes the pose quaternions `basis` (F, N, 4) and the
    root bone the `location` (F, 3) at key_times. where: (scene, view layer) the rig is evaluated
    in. hold: every keyed channel keeps what it showed up to `end` (anim.write_keys' hold_at; off
    when a clip is keyed from scratch). key_type: the new keys' keyframe type. Returns (controls
    keyed, limbs switched to FK, old keys of the controls after `end` replaced)."""
    names = target.rig.names
    deform_of = {rigify_layout.CONTROL[n]: i for i, n in enumerate(names) if n in rigify_layout.CONTROL}
    controls = list(deform_of)
    reader = anim.ChannelReader(obj)
    for c in controls + [rigify_layout.ROOT_CONTROL]:
        anim.convert_to_quaternion(obj, reader, obj.pose.bones[c])
    curves = anim.curve_index(obj)
    switched = _switch_to_fk(obj, end, key_times[0], curves, where[0])
    keyed_q, keyed_loc = _solve_controls(obj, target, key_times, basis, root_location, deform_of, where)
    torso = obj.pose.bones[rigify_layout.ROOT_CONTROL]
    reader = anim.ChannelReader(obj)  # the converted controls' quaternion curves
    replaced = 0
    for c in controls:
        pb = obj.pose.bones[c]
        last = np.array([reader.channel(pb, "rotation_quaternion", i, [end])[0] for i in range(4)])
        q = rotations.quat_continuity(np.concatenate([last[None], keyed_q[c]]))[1:]
        replaced += anim.write_keys(obj, pb, "rotation_quaternion", key_times, q, replace_after=end, curves=curves,
                                    hold_at=end if hold else None, key_type=key_type)
    replaced += anim.write_keys(obj, torso, "location", key_times, keyed_loc, replace_after=end, curves=curves,
                                hold_at=end if hold else None, key_type=key_type)
    return controls + [torso.name], list(switched), replaced


def _switch_to_fk(obj, end, first_new, curves, scene):
    """The limbs in IK at `end` switched to FK from the first new key (their IK_FK switch keyed,
    constant); returns {limb: its value at end}."""
    switched = ik_limbs(obj, end, scene)
    for limb, at_end in switched.items():
        pb = obj.pose.bones[rigify_layout.LIMB_SWITCHES[limb]]
        prop = f'["{rigify_layout.SWITCH}"]'
        anim.write_keys(obj, pb, prop, [end, first_new], [[at_end], [1.0]], replace_after=end, curves=curves)
        for kp in curves[(pb.path_from_id(prop), 0)].keyframe_points:
            if kp.co[0] >= end - 1e-6:
                kp.interpolation = "CONSTANT"
    return switched


def _solve_controls(obj, target, key_times, basis, root_location, deform_of, where):
    """({control: its quaternions (F, 4)}, the root control's locations (F, 3)) that put the deform
    chain in `basis` and the root bone at `root_location`, found frame by frame from the top of the
    tree down; the controls' shown values are put back afterwards."""
    scene, view_layer = where
    frame = scene.frame_current
    names = target.rig.names
    want = _armature_rotations(obj, target, basis)
    root = obj.data.bones[names[target.root_bone]]
    want_head = np.array(tuple(root.head_local)) + root_location @ rotations.quat_to_rotmat(
        np.array(tuple(root.matrix_local.to_quaternion()))).T
    controls = list(deform_of)
    levels = _control_levels(obj, controls)
    torso = obj.pose.bones[rigify_layout.ROOT_CONTROL]
    keyed_q = {c: np.empty((len(key_times), 4)) for c in controls}
    keyed_loc = np.empty((len(key_times), 3))
    # what unkeyed controls show: setting the poses below changes them, and frame_set does not put
    # back a channel without a curve; their hold key at `end` must hold this, not the last pose set
    shown = {c: tuple(obj.pose.bones[c].rotation_quaternion) for c in controls}
    shown_torso = (tuple(torso.location), tuple(torso.rotation_quaternion), tuple(torso.scale))
    try:
        for f, t in enumerate(key_times):
            _evaluate(scene, t)
            for level in levels:
                for c in level:
                    pb, d = obj.pose.bones[c], obj.pose.bones[names[deform_of[c]]]
                    err = mathutils.Quaternion(_qmul(want[f, deform_of[c]], _qinv(_rotation(d.matrix))))
                    # the control turned by err in armature space: only its rotation changes (its
                    # location and scale channels, usually unkeyed, must not pick up rounding)
                    now = mathutils.Quaternion(_rotation(pb.matrix))
                    pb.rotation_quaternion = pb.rotation_quaternion @ (now.inverted() @ err @ now)
                view_layer.update()
            got = np.array(tuple(obj.pose.bones[names[target.root_bone]].head))
            rotation, scale = torso.rotation_quaternion.copy(), torso.scale.copy()
            torso.matrix = mathutils.Matrix.Translation(want_head[f] - got) @ torso.matrix
            torso.rotation_quaternion, torso.scale = rotation, scale  # only its location moves
            view_layer.update()
            keyed_loc[f] = tuple(torso.location)
            for c in controls:
                keyed_q[c][f] = tuple(obj.pose.bones[c].rotation_quaternion)
    finally:
        for c, q in shown.items():
            obj.pose.bones[c].rotation_quaternion = q
        torso.location, torso.rotation_quaternion, torso.scale = shown_torso
        scene.frame_set(frame)
    return keyed_q, keyed_loc
