"""What Extend Motion will key, computed in numpy from what it read (no bpy, tested without Blender).

The Blender layer (api.extend_motion) checks its arguments, reads an ObservedWindow from the
armature's curves, calls plan_extension, and only then writes the plan's keys. Everything between
reading and writing lives here: inference, the self-check, root motion, the fallback of bones between mapped
ones, resampling to scene frames and quaternion hemisphere continuity.
"""
import math
from dataclasses import dataclass, fields, replace

import numpy as np

from . import fallback, longrun, rootmotion, rotations, seam, selfcheck, skeletons, timing
from .errors import PVREDError


@dataclass
class ObservedWindow:
    """The observed motion at the model's frame rate, read from the armature.

    times: scene-frame times of the model frames (T,), the last is `end`.
    clip: the dataset-layout clip (T, columns); the network sees its last n_context frames, the
        self-check all of them (plan_extension).
    joint_expmaps: (T, J, 3) model-joint exp maps, joint 0 the absolute root orientation.
    bone_quaternions: (T, N, 4) the rig bones' own pose quaternions (identity where not read).
    root_positions, root_orientations: (T, 3) and (T, 3, 3) in dataset axes (rootmotion's convention).
    between_future: (len(future_times), N, 4) the bones between mapped ones at the plan's source
        times (their own curves), or None when they continue by a fallback instead.
    """
    times: np.ndarray
    step: float
    scene_fps: float
    clip: np.ndarray
    joint_expmaps: np.ndarray
    bone_quaternions: np.ndarray
    root_positions: np.ndarray
    root_orientations: np.ndarray
    between_future: np.ndarray = None

    @property
    def end(self):
        return float(self.times[-1])

    def frames(self, first, stop):
        """The window of observed frames first..stop-1 (between_future kept)."""
        return replace(self, **{f.name: getattr(self, f.name)[first:stop] for f in fields(self)
                                if f.name not in ("step", "scene_fps", "between_future")})


def window_from_clip(skeleton, frames, fps):
    """The ObservedWindow of dataset-layout frames (T, columns) at the model's rate, as the Blender
    layer reads it from a rig that is the skeleton itself (one frame per scene frame, at 0..T-1;
    no rig bones): for experiments and tests of the numpy layer."""
    frames = np.asarray(frames, dtype=np.float64)
    positions, orientations = rootmotion.absolute_root(frames[:, :6], skeleton)
    expmaps = frames[:, 3:].reshape(len(frames), skeleton.n_joints, 3).copy()
    expmaps[:, 0] = rotations.rotmat_to_expmap(orientations)
    return ObservedWindow(np.arange(len(frames), dtype=np.float64), 1.0, float(fps), frames, expmaps,
                          np.zeros((len(frames), 0, 4)), positions, orientations)


@dataclass
class MotionPlan:
    """Keys to write: at key_times (scene frames), the mapped bones' quaternions (F, mapped, 4)
    in the hemisphere of each bone's last observed quaternion, and the root bone's location (F, 3);
    check: the selfcheck.Check the keys were blended by (None: self-check off, or still); still:
    the observation was still and its last pose is held (is_still)."""
    key_times: np.ndarray
    bone_quaternions: np.ndarray
    root_location: np.ndarray
    check: selfcheck.Check = None
    still: bool = False
    fallback: object = None  # longrun.Fallback: what a long extension eased into, or None


def model_frames_needed(n_scene_frames, step):
    """Model frames to predict so that the last scene frame is covered (+1: the grid starts at the
    last observed frame)."""
    return int(math.ceil(n_scene_frames / step)) + 1


def source_times(end, step, n_model):
    """Scene-frame times of the last observed model frame and of the n_model predicted ones."""
    return end + step * np.arange(n_model + 1)


def key_times(end, n_scene_frames, key_every):
    """The whole scene frames after `end` that get keys: every key_every-th, and the last one (the
    extension holds its last pose from there, not from an earlier key; Fill Gap does the same)."""
    first_new = math.floor(end) + 1
    every = np.arange(first_new, first_new + n_scene_frames, int(key_every), dtype=np.float64)
    return np.unique(np.concatenate([every, [first_new + n_scene_frames - 1.0]]))


def predicted_joints(prediction, skeleton, window):
    """Network output (n, columns) -> joint exp maps (n, J, 3) with joint 0 the absolute orientation."""
    n_model = len(prediction)
    if skeleton.root_rotation == "increment":
        start = (window.root_positions[-1], window.root_orientations[-1])
        _, orientations = rootmotion.absolute_root(prediction[:, :6], skeleton, start)
    else:
        orientations = rotations.expmap_to_rotmat(prediction[:, 3:6])
    expmaps = prediction[:, 3:].reshape(n_model, skeleton.n_joints, 3).copy()
    expmaps[:, 0] = rotations.rotmat_to_expmap(orientations)
    return expmaps


def predicted_root(window, root_expmaps, model_fps, speed=None):
    """Root positions (n, 3) for predicted root orientations (n, 3 exp maps), continued from the
    observed root velocity; speed: a factor on it per frame (n,) (a long extension that eases into
    holding slows to a stop)."""
    positions = rootmotion.continue_root(window.root_positions, window.root_orientations,
                                         rotations.expmap_to_rotmat(root_expmaps), window=int(model_fps))
    if speed is None:
        return positions
    steps = np.diff(np.concatenate([window.root_positions[-1:], positions]), axis=0)
    return window.root_positions[-1] + np.cumsum(steps * np.asarray(speed)[:, None], axis=0)


@dataclass
class Backtests:
    """The self-check's backtests: positions (3, K, H, J, 3) of CANDIDATES and truth (K, H, J, 3)
    (model skeleton, relative to the root) from K cuts, H model frames each; context: their context."""
    positions: np.ndarray
    truth: np.ndarray
    context: int


def backtests(engine, window, n_context, min_context, progress=None):
    """Step 1 of the self-check (core/selfcheck.py) of `engine` on the observed window: backtests
    from earlier frames of it, one second ahead where the window allows, with the real call's
    context length where it allows (at least min_context frames). None where the window is too
    short or the model returns no finite prediction (the real prediction then reports it)."""
    skeleton, fps = engine.model.skeleton, float(engine.model.meta["fps"])
    T = len(window.times)
    # not limited by n_model: the first frames get the same weights however many are asked for
    horizon = min(int(round(selfcheck.CHECK_SECONDS * fps)), T - min_context)
    if horizon < selfcheck.MIN_HORIZON:
        return None
    context = min(n_context, T - horizon)
    ends = selfcheck.cut_ends(T, context, horizon, fps)
    if len(ends) == 0:
        return None
    with np.errstate(all="ignore"):
        predictions = engine.predict_clip(np.stack([window.clip[e - context + 1:e + 1] for e in ends]), horizon,
                                          progress)
    if progress is not None:
        progress(1.0)
    if not np.all(np.isfinite(predictions)):
        return None
    observed = rotations.expmap_to_quat(window.joint_expmaps)
    network, linear, hold, truth = [], [], [], []
    for e, prediction in zip(ends, predictions):
        network.append(rotations.expmap_to_quat(predicted_joints(prediction, skeleton, window.frames(0, e + 1))))
        floors = selfcheck.floors_after(observed, e, horizon, engine.self_check_linear_frames)
        linear.append(floors[0])
        hold.append(floors[1])
        truth.append(observed[e + 1:e + 1 + horizon])
    return Backtests(selfcheck.relative_positions(skeleton, np.array([network, linear, hold])),
                     selfcheck.relative_positions(skeleton, np.array(truth)), context)


def self_check(engine, window, n_context, min_context, progress=None):
    """The self-check (core/selfcheck.py) of `engine` on the observed window (progress:
    callable(fraction of its backtests' frames predicted))."""
    notify = progress or (lambda fraction: None)
    tests = backtests(engine, window, n_context, min_context, lambda f: notify(0.4 * f))
    notify(0.7)  # the backtests' frames predicted and turned into positions; the weights' fit follows
    return check_of(engine, tests, lambda f: notify(0.7 + 0.3 * f))


def fitted_joints(engine):
    """Indices of the model skeleton's joints the self-check fits its weights on: all but the model
    file's seam_skip joints (hands, toes: their backtests and last velocity are noise)."""
    return np.flatnonzero(seam.blended_mask(engine.model.skeleton, engine.seam_skip))


def blended_joints(engine):
    """Indices of the joints the self-check blends: the fitted joints whose rotation moves at least
    one fitted joint. A wrist or a foot moves only the hands or toes the fit leaves out: weights
    its own motion never entered would only cost its angles (docs/benchmarks/default_per_set.md)."""
    fitted = seam.blended_mask(engine.model.skeleton, engine.seam_skip)
    return np.flatnonzero(fitted & skeletons.moving(engine.model.skeleton.parents, fitted))


def check_of(engine, tests, progress=None):
    """The selfcheck.Check of `engine`'s Backtests (step 2: the least-squares weights, fitted on
    the fitted joints' positions); no tests (None): no check, the network alone."""
    fps, shrink = float(engine.model.meta["fps"]), engine.self_check_shrink
    fitted, blended, span = fitted_joints(engine), blended_joints(engine), engine.self_check_linear_frames
    if tests is None:
        return selfcheck.Check(np.zeros((0, 3)), 0, 0, fps, shrink, blended, span)
    positions, truth = tests.positions, tests.truth
    if len(fitted) < positions.shape[-2]:  # (all joints: the arrays as they are, the same sums as before)
        positions, truth = positions[..., fitted, :], truth[..., fitted, :]
    weights = selfcheck.fit_weights(positions, truth, progress)
    return selfcheck.Check(weights, tests.positions.shape[1], tests.context, fps, shrink, blended, span)


def checked_joints(expmaps, window, check, shrink=None, progress=None):
    """Predicted joint exp maps (n, J, 3) blended with the floors by the check's weights, on the
    check's blended joints (the others keep the network's rotations); shrink: another trust table
    than the check's own; progress: callable(fraction done)."""
    notify = progress or (lambda fraction: None)
    n = len(expmaps)
    observed = rotations.expmap_to_quat(window.joint_expmaps[-1 - check.linear_span:])
    linear, hold = selfcheck.floors_after(observed, len(observed) - 1, n, check.linear_span)
    notify(0.3)
    network = rotations.expmap_to_quat(expmaps)
    q = selfcheck.combine([network, linear, hold], check.weights_for(n, shrink), lambda f: notify(0.3 + 0.5 * f))
    notify(0.8)
    if check.blended_joints is None:
        return rotations.quat_to_expmap(q)
    out = np.array(expmaps, dtype=np.float64, copy=True)
    out[:, check.blended_joints] = rotations.quat_to_expmap(q[:, check.blended_joints])
    return out


def between_bones_future(target, window, times, unmapped):
    """Quaternions (len(times), N, 4) of the bones between mapped ones at the source times: their
    own curves ("keep"), or the fallback from the same last two observed frames as their keys."""
    if unmapped == "keep":
        return window.between_future
    out = np.tile([1.0, 0.0, 0.0, 0.0], (len(times), len(target.rig.names), 1))
    fps = window.scene_fps
    for bone in target.between:
        out[:, bone] = fallback.extrapolate(window.times[-2:] / fps, window.bone_quaternions[-2:, bone],
                                            times / fps, unmapped, unit_quaternion=True)
    return out


ROOT_MOTION = ("continue", "in_place")
AXES = "xyz"


def root_in_place(positions, last, up_axis):
    """Root positions (n, 3) whose ground-plane coordinates stay at `last`'s: the character walks
    on the spot at the height the walk-on path has."""
    out = np.repeat(np.asarray(last, dtype=np.float64)[None], len(positions), axis=0)
    up = AXES.index(up_axis)
    out[:, up] = positions[:, up]
    return out


def blend_from_old(times, end, blend_frames, old_quaternions, new_quaternions, old_location, new_location):
    """Keys that start as the old motion (what the curves play at `times` now: the held pose after
    the last key, or the later keys being replaced) and reach the prediction blend_frames after
    `end` (smoothstep weights; quaternions by slerp per bone, the location linearly)."""
    w = timing.smoothstep((np.asarray(times, dtype=np.float64) - end) / float(blend_frames))
    # rotations.slerp takes the shorter arc whatever the signs
    q = rotations.slerp(old_quaternions, new_quaternions, np.broadcast_to(w[:, None], new_quaternions.shape[:-1]))
    q = rotations.in_hemisphere_of(q, new_quaternions)  # the new keys' hemisphere
    location = old_location + (new_location - old_location) * w[:, None]
    return q, location


@dataclass
class Prediction:
    """What predict returns: joints (n, J, 3) exp maps (joint 0 the absolute orientation), as keyed;
    plain: the network's own (before the self-check); check: the selfcheck.Check or None; context:
    the window's frames the network saw; still: the observation was still, so the joints are its
    last pose held (is_still)."""
    joints: np.ndarray
    plain: np.ndarray
    check: selfcheck.Check
    context: ObservedWindow
    still: bool = False


STILL_SECONDS = 0.5   # how much of the latest observation must be still ...
STILL_METRES = 0.01   # ... with every joint within this of its last position (docs/benchmarks/still_poses.md)


def is_still(skeleton, window, fps):
    """True when over the window's last STILL_SECONDS every joint of the skeleton (world
    positions, the root's travel included) stays within STILL_METRES of its last position."""
    n = min(len(window.times), max(2, int(round(STILL_SECONDS * fps)) + 1))
    recent = window.frames(len(window.times) - n, len(window.times))
    positions = skeletons.forward_kinematics(skeleton, recent.joint_expmaps, recent.root_positions)
    spread = np.linalg.norm(positions - positions[-1:], axis=-1).max() * skeleton.units_to_meters
    return bool(spread <= STILL_METRES)


def predict(engine, window, n_context, n_model, check_min_context=None, hold_still=True, progress=None):
    """The network's n_model frames from the window's last n_context frames, then (unless
    check_min_context is None) the self-check on the whole window and its blend, or, where the
    window is still (is_still) and hold_still, its last pose held: a Prediction. The one sequence
    Extend Motion, the experiments and the tests run."""
    if not 2 <= n_context <= len(window.times):
        raise PVREDError(f"n_context must be from 2 to the window's {len(window.times)} frames, got {n_context}")
    context = window.frames(len(window.times) - n_context, len(window.times))
    notify = progress or (lambda fraction: None)
    checked = check_min_context is not None and selfcheck.trusted(engine.self_check_shrink)
    share = 0.7 if checked else 1.0  # of the progress: the prediction, the self-check, its blend
    with np.errstate(all="ignore"):  # a broken model's overflow is reported below, in one line
        prediction = engine.predict_clip(context.clip, n_model, lambda f: notify(share * f))
    if not np.all(np.isfinite(prediction)):
        raise PVREDError(f"the model {engine.model.path or engine.model.name} predicted NaN or infinite values: "
                         f"its file is broken (weights or metadata), nothing was keyed")
    plain = predicted_joints(prediction, engine.model.skeleton, context)
    if check_min_context is None:
        return Prediction(plain, plain, None, context)
    if hold_still and is_still(engine.model.skeleton, window, engine.model.meta["fps"]):
        return Prediction(np.repeat(context.joint_expmaps[-1:], n_model, axis=0), plain, None, context, still=True)
    if not selfcheck.trusted(engine.self_check_shrink):  # its weights would be the network's alone
        return Prediction(plain, plain, None, context)
    check = self_check(engine, window, n_context, check_min_context, lambda f: notify(share + 0.2 * f))
    notify(share + 0.2)  # the blend of the prediction by the check's weights follows
    joints = checked_joints(plain, context, check, progress=lambda f: notify(share + 0.2 + 0.1 * f))
    return Prediction(joints, plain, check, context)


def plan_extension(engine, target, window, n_scene_frames, key_every=1, unmapped="keep", root_motion="continue",
                   n_context=None, check_min_context=None, progress=None):
    """The keys Extend Motion writes (an MotionPlan), from an ObservedWindow. root_motion:
    "continue" (the root walks on) or "in_place" (its ground-plane position held).
    n_context: the network sees the window's last n_context frames (None: all of it);
    check_min_context: run the self-check (core/selfcheck.py) on the window's earlier frames with
    backtests of at least this many frames of context (None: no check, plain PVRED). progress:
    callable(fraction of the network's frames predicted)."""
    skeleton = target.skeleton
    n_model = model_frames_needed(n_scene_frames, window.step)
    n_context = len(window.times) if n_context is None else n_context
    notify = progress or (lambda fraction: None)
    # the network's frames are most of the work; what follows them is a tenth or so of it
    prediction = predict(engine, window, n_context, n_model, check_min_context, progress=lambda f: notify(0.8 * f))
    notify(0.8)
    expmaps, check, seen = prediction.joints, prediction.check, prediction.context
    times = source_times(seen.end, seen.step, n_model)
    mapped = target.mapped
    fps = engine.model.meta["fps"]
    settled = None
    if prediction.still:  # held where it stands, every bone as it was (exactly, not through the model)
        positions = np.repeat(seen.root_positions[-1:], n_model, axis=0)
        all_quaternions = np.repeat(seen.bone_quaternions[-1:, mapped], n_model + 1, axis=0)
    else:
        # past the measured horizon: a loop of the observed cycle, or holding (core/longrun.py)
        expmaps, settled, speed = longrun.settle(skeleton, window.joint_expmaps, expmaps, fps)
        notify(0.85)
        positions = predicted_root(seen, expmaps[:, 0], fps, speed)
        between = between_bones_future(target, seen, times, unmapped)
        notify(0.9)
        all_expmaps = np.concatenate([seen.joint_expmaps[-1:], expmaps])
        all_quaternions = target.from_model(all_expmaps, between)[:, mapped]
    notify(0.95)
    if root_motion == "in_place":
        positions = root_in_place(positions, seen.root_positions[-1], skeleton.up_axis)
    all_positions = np.concatenate([seen.root_positions[-1:], positions])
    keys_at = key_times(seen.end, n_scene_frames, key_every)
    new_quaternions = timing.resample_quaternions(times, all_quaternions, keys_at)
    new_positions = timing.resample_linear(times, all_positions, keys_at)
    # continue in the hemisphere of each bone's own last observed quaternion (no flip at the seam)
    flip = np.sum(new_quaternions[0] * seen.bone_quaternions[-1, mapped], axis=-1) < 0
    new_quaternions = np.where(flip[None, :, None], -new_quaternions, new_quaternions)
    return MotionPlan(keys_at, new_quaternions, target.root_location(new_positions), check, prediction.still,
                      settled)

