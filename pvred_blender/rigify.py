"""Rigs whose deform bones are moved by constraints (Rigify): read what the viewport shows, key the
controls the animator animates.

Reading: the scene is evaluated at each observed time and the deform bones' armature-space
rotations (constraints, IK and drivers included) are turned into pose quaternions along the
deforming chain (rig.deform_rest), as if those bones were parented to one another.
Writing: per new frame, the controls are solved from the top of the tree down (_Solver): each
control is turned by the rotation that still separates its deform bone from the prediction, the
rig re-evaluated and the pass repeated until every deform bone is within 1e-4 rad; then the root
control is moved so the hips land where predicted. The controls' values are then keyed, each
control in its own rotation mode (Rigify's shoulders are YXZ Euler). Limbs in IK at the last observed
frame are switched to FK from the first new key (their IK_FK switch keyed, constant), so the
keyed FK controls show; the report says which.
"""
import contextlib
import math

import bpy
import mathutils
import numpy as np

from . import anim, compat, gapkeys, rig
from .core import rigify_layout, rotations

_qmul = rotations.quat_multiply
_qinv = rotations.quat_conjugate


def _evaluate(scene, time):
    frame = math.floor(time + 1e-9)
    scene.frame_set(int(frame), subframe=float(time - frame))


def _rotation(matrix):
    """A matrix's rotation as a numpy quaternion (w, x, y, z)."""
    return np.array(tuple(_quaternion(matrix)))


def _rest(obj, names):
    return np.array([tuple(obj.data.bones[n].matrix_local.to_quaternion()) for n in names])


def read(obj, target, times, scene, progress=None):
    """(pose quaternions (T, N, 4) of the deform chain, the root bone's `location` (T, 3) in its
    rest frame) at scene-frame times, from the evaluated pose. progress: callable(fraction)."""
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
            if progress is not None:
                progress(i / len(times))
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


def write(obj, target, key_times, basis, root_location, end, where, hold=True, key_type=None, progress=None):
    """Key the controls so the deform chain takes the pose quaternions `basis` (F, N, 4) and the
    root bone the `location` (F, 3) at key_times, each control in its own rotation mode. where:
    (scene, view layer) the rig is evaluated in. hold: every keyed channel keeps what it showed up
    to `end` (anim.write_keys' hold_at; off when a clip is keyed from scratch). key_type: the new
    keys' keyframe type. progress: callable(fraction of the frames solved). Returns (controls
    keyed, limbs switched to FK, old keys of the controls after `end` replaced)."""
    switched = _switch_to_fk(obj, end, key_times[0], anim.curve_index(obj), where[0])
    channels = _solved(obj, target, key_times, basis, root_location, end, where[0], hold, progress)
    curves = anim.curve_index(obj)
    replaced = sum(anim.write_keys(obj, obj.pose.bones[c], prop, key_times, v, replace_after=end, curves=curves,
                                   hold_at=end if hold else None, key_type=key_type)
                   for c, (prop, v) in channels.items())
    return list(channels), list(switched), replaced


def write_gap(obj, target, key_times, basis, root_location, first, last, where, key_type=None, progress=None):
    """write() for Fill Gap: the controls keyed only strictly between first and last
    (gapkeys.write_gap_keys; every frame outside plays as before), the limbs in IK at either end
    in FK inside the gap. Returns (controls keyed, limbs switched, the frames whose old keys were
    replaced)."""
    curves = anim.curve_index(obj)
    switched = dict(ik_limbs(obj, first, where[0]), **ik_limbs(obj, last, where[0]))
    for limb in switched:
        pb = obj.pose.bones[rigify_layout.LIMB_SWITCHES[limb]]
        prop = f'["{rigify_layout.SWITCH}"]'
        gapkeys.write_gap_keys(obj, pb, prop, first, last, key_times[:1], [[1.0]], curves)
        for kp in curves[(pb.path_from_id(prop), 0)].keyframe_points:
            if first - 1e-6 <= kp.co[0] < last - 1e-6:
                kp.interpolation = "CONSTANT"
    channels = _solved(obj, target, key_times, basis, root_location, first, where[0], False, progress)
    curves = anim.curve_index(obj)
    replaced = set()
    for c, (prop, v) in channels.items():
        replaced |= gapkeys.write_gap_keys(obj, obj.pose.bones[c], prop, first, last, key_times, v, curves, key_type)
    return list(channels), list(switched), replaced


def _solved(obj, target, key_times, basis, root_location, end, scene, hold, progress):
    """{control: (its property, values (F, size))} that put the deform chain at `basis` and the
    root bone at `root_location` on key_times (_Solver), the root control's location last."""
    deform_of = {rigify_layout.CONTROL[n]: i for i, n in enumerate(target.rig.names) if n in rigify_layout.CONTROL}
    values, locations = _Solver(obj, target, deform_of, end).solve(
        key_times, _armature_rotations(obj, target, basis), _wanted_heads(obj, target, root_location), scene, hold,
        progress)
    values[rigify_layout.ROOT_CONTROL] = ("location", locations)
    return values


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


def _wanted_heads(obj, target, root_location):
    """Where the root bone's head must be (F, 3), in armature space, for its `location` keys."""
    root = obj.data.bones[target.rig.names[target.root_bone]]
    return np.array(tuple(root.head_local)) + root_location @ rotations.quat_to_rotmat(
        np.array(tuple(root.matrix_local.to_quaternion()))).T


@contextlib.contextmanager
def _scratch_action(obj):
    """A copy of the object's action plays while the block runs, then the action itself again
    (the copy removed): the solver keys its tries into the copy, so the real curves are written
    once, by write()."""
    scratch = obj.animation_data.action.copy()
    action = compat.play_instead(obj, scratch)
    try:
        yield scratch
    finally:
        compat.play_instead(obj, action)
        bpy.data.actions.remove(scratch)


SOLVE_TOLERANCE = 2e-4  # radians: the deform bones' largest miss a frame's controls may leave
SOLVE_PASSES = 8        # evaluations per frame at most
MAX_TURN = math.pi / 4  # radians: the most one try turns a control (a bone that ignores it is not spun)
# Angles come from a rotation's vector part (atan2), not from acos of its scalar part: mathutils
# works in single precision, where acos cannot tell turns under about 7e-4 rad from none.


def _turn_vector(q):
    """The turn q as axis times angle (the shorter way round)."""
    v = mathutils.Vector((q.x, q.y, q.z))
    size = v.length
    if size < 1e-12:
        return mathutils.Vector((0.0, 0.0, 0.0))
    return v * (2.0 * math.atan2(size, abs(q.w)) / size * (1.0 if q.w >= 0.0 else -1.0))


def _power(q, t):
    """q^t: the turn about q's axis by t times its angle (the shorter way round)."""
    turn = _turn_vector(q) * t
    angle = turn.length
    return mathutils.Quaternion(turn / angle, angle) if angle > 1e-12 else mathutils.Quaternion()


def _between(a, b):
    """The angle (radians) between two rotations, the shorter way round."""
    return _turn_vector(a.conjugated() @ b).length


def _frame(measured):
    """A control's parent frame (armature space) from its measured (armature, own) rotations."""
    return measured[0] @ measured[1].inverted()


def _quaternion(matrix):
    return matrix.to_3x3().normalized().to_quaternion()


class _Solver:
    """The controls' values that put the deform chain where the prediction wants it, frame by frame.

    Per frame the rig is evaluated (Blender's own constraints and drivers), and every control is
    turned, from the top of the tree down, by what still separates its deform bone from the
    prediction; its parent frame is taken to turn with the nearest control above it (its anchor).
    Rigify's spine follows its controls only part of the way and its head follows the neck only
    as far as its Follow setting: how far is learnt from each try (_learn), so after the first
    frame one evaluation per frame mostly suffices; where a miss is left, the pass repeats. The
    tries are keyed into a scratch copy of the action and evaluated by changing the frame:
    Blender evaluates animation about twice as fast as a pose set from Python (whose update copies
    the whole armature). Quaternions here are mathutils ones (per-bone arithmetic in C)."""

    def __init__(self, obj, target, deform_of, end):
        self.obj, self.target, self.end = obj, target, end
        depth = {c: len(obj.data.bones[c].parent_recursive) for c in deform_of}
        self.controls = sorted(deform_of, key=lambda c: depth[c])  # top of the tree first
        self.deform = {c: target.rig.names[deform_of[c]] for c in self.controls}
        self.column = {c: deform_of[c] for c in self.controls}
        solved = set(self.controls)
        self.anchor = {c: next((p.name for p in obj.data.bones[c].parent_recursive if p.name in solved), None)
                       for c in self.controls}
        self.gain, self.follow, self.last_turn, self.last_state, self.last_wanted = {}, {}, {}, None, None
        reader = anim.ChannelReader(obj)
        self.channel, self.at_end = {}, {}
        for c in self.controls + [rigify_layout.ROOT_CONTROL]:
            pb = obj.pose.bones[c]
            prop, size = ("location", 3) if c == rigify_layout.ROOT_CONTROL else anim.rotation_property(pb)
            self.channel[c] = (prop, size)
            self.at_end[c] = np.array([reader.channel(pb, prop, k, [end])[0] for k in range(size)])

    def solve(self, key_times, want, want_heads, scene, hold, progress=None):
        """({control: (its rotation property, values (F, size))}, the root control's locations (F, 3))."""
        frame = scene.frame_current
        values = {c: np.empty((len(key_times), self.channel[c][1])) for c in self.channel}
        # what each channel shows now: the scratch action's evaluations leave their values in the
        # channels without curves (frame_set puts nothing back there), whose hold keys must hold this
        bones = self.obj.pose.bones
        shown = {c: tuple(bones[c].path_resolve(prop)) for c, (prop, _) in self.channel.items()}
        try:
            with _scratch_action(self.obj):
                keys = self._scratch_keys(key_times, hold)
                previous = dict(self.at_end)
                state = None
                for f, t in enumerate(key_times):
                    if progress is not None:
                        progress(f / len(key_times))
                    wanted = {c: mathutils.Quaternion(tuple(want[f, self.column[c]])) for c in self.controls}
                    for _ in range(SOLVE_PASSES):
                        if state is not None:  # a try from the last evaluation (the previous frame's at first)
                            self._key_try(keys, f, self._turns(state, wanted), previous)
                        _evaluate(scene, t)
                        state = self._measure()
                        if self._miss(state, wanted) < SOLVE_TOLERANCE:
                            break
                    self._key_root(keys, f, want_heads[f])
                    for c in self.channel:
                        previous[c] = values[c][f] = [fc.keyframe_points[i[f]].co[1] for fc, i in keys[c]]
        finally:
            for c, value in shown.items():
                setattr(bones[c], self.channel[c][0], value)
            scene.frame_set(frame)
        root = values.pop(rigify_layout.ROOT_CONTROL)
        return {c: (self.channel[c][0], v) for c, v in values.items()}, root

    def _scratch_keys(self, key_times, hold):
        """Key every solved channel at key_times, holding its value at `end`, in the scratch action:
        {control: [(F-curve, index of the key at each key time), ...] per component}."""
        curves = anim.curve_index(self.obj)
        keys = {}
        for c, (prop, size) in self.channel.items():
            pb = self.obj.pose.bones[c]
            anim.write_keys(self.obj, pb, prop, key_times, np.tile(self.at_end[c], (len(key_times), 1)),
                            replace_after=self.end, curves=curves, hold_at=self.end if hold else None)
            keys[c] = []
            for k in range(size):
                fc = curves[(pb.path_from_id(prop), k)]
                co = np.empty(2 * len(fc.keyframe_points), dtype=np.float32)
                fc.keyframe_points.foreach_get("co", co)
                keys[c].append((fc, np.searchsorted(co[0::2], np.asarray(key_times, dtype=np.float32) - 1e-4)))
        return keys

    def _measure(self):
        """{control: (its armature rotation, its own (basis) rotation, its deform bone's armature rotation)}."""
        bones = self.obj.pose.bones
        return {c: (_quaternion(bones[c].matrix), _quaternion(bones[c].matrix_basis),
                    _quaternion(bones[self.deform[c]].matrix)) for c in self.controls}

    def _miss(self, state, wanted):
        """The largest angle (radians) between a deform bone and where it is wanted."""
        return max(_between(state[c][2], wanted[c]) for c in self.controls)

    def _learn(self, state):
        """From the last try and what it did: how far each deform bone turned for the turn its
        control was given (the next turn is that much longer), and how far each control's parent
        frame turned with its anchor control's turn."""
        before = self.last_state
        for c, (turned, deform_before, missed) in self.last_turn.items():
            angle = _turn_vector(turned).length
            if _between(state[c][2], self.last_wanted[c]) >= missed:
                self.gain.pop(c, None)  # the try did not help: back to a plain turn
            elif angle > 1e-3:  # smaller turns measure rounding
                moved = _between(deform_before, state[c][2])
                self.gain[c] = min(1.5, max(0.25, moved / angle))
            a = self.anchor[c]
            if a is None or before is None:
                continue
            anchor_turn = _turn_vector(state[a][0] @ before[a][0].inverted())
            size = anchor_turn.length_squared
            if size > 1e-6:
                frame_turn = _turn_vector(_frame(state[c]) @ _frame(before[c]).inverted())
                self.follow[c] = min(1.2, max(0.0, frame_turn.dot(anchor_turn) / size))

    def _turns(self, state, wanted):
        """{control: the basis rotation that puts its deform bone where wanted}, top down: its
        deform bone keeps its measured offset to it (the turn lengthened by its learnt gain), and
        its parent frame turns with its anchor control (as far as it was seen to follow)."""
        self._learn(state)
        self.last_state, self.last_wanted = state, wanted
        placed, out = {}, {}
        self.last_turn = {}
        for c in self.controls:
            arm, own, deform = state[c]
            turn = _power(wanted[c] @ deform.inverted(), 1.0 / self.gain.get(c, 1.0))  # armature space
            size = _turn_vector(turn).length
            if size > MAX_TURN:
                turn = _power(turn, MAX_TURN / size)
            self.last_turn[c] = (turn, deform, _between(deform, wanted[c]))
            placed[c] = turn @ arm  # the control's wanted armature rotation
            frame = _frame(state[c])
            a = self.anchor[c]
            if a is not None:
                frame = _power(placed[a] @ state[a][0].inverted(), self.follow.get(c, 1.0)) @ frame
            out[c] = frame.inverted() @ placed[c]
        return out

    def _key_try(self, keys, f, turns, previous):
        """Key the controls' basis rotations at key f, in each control's mode."""
        for c, q in turns.items():
            pb = self.obj.pose.bones[c]
            v = np.array(tuple(q))
            if pb.rotation_mode == "QUATERNION":
                v = v if np.dot(v, previous[c]) >= 0 else -v  # the sign closest to the key before
            else:
                v = anim.rotation_values(pb, v[None], previous[c])[1][0]
            for (fc, index), x in zip(keys[c], v):
                fc.keyframe_points[index[f]].co[1] = float(x)

    def _key_root(self, keys, f, want_head):
        """Move the root control so that the root bone's head lands at `want_head` (rotations are
        solved: a move of the root control moves the whole body)."""
        torso = self.obj.pose.bones[rigify_layout.ROOT_CONTROL]
        got = np.array(tuple(self.obj.pose.bones[self.target.rig.names[self.target.root_bone]].head))
        parent = (torso.matrix @ torso.matrix_basis.inverted()).to_3x3()
        move = parent.inverted() @ mathutils.Vector(tuple(want_head - got))
        for (fc, index), x in zip(keys[rigify_layout.ROOT_CONTROL], torso.location + move):
            fc.keyframe_points[index[f]].co[1] = float(x)
