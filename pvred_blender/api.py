"""The Python API of the extension; the operators and batch mode call these functions.

    import bpy, pvred_blender.api as p
    p.extend_motion(bpy.data.objects["Armature"], 25)           # 25 scene frames, Model Auto
    p.extend_motion(obj, 100, model="cmu", start="current", key_every=2)

A facade: model files and Model Auto (registry), scene checks (scene_checks), reading
(reading), planning (core/planning.py, numpy), keys the network does not predict
(continuation), writing (writing) and the report (report). Bad input raises PVREDError (a
ValueError) with one line, before anything in the file changes. bpy.context is read here only,
once per call, where the caller gives no context.
"""
import math
import time

import bpy
import numpy as np

from . import anim, compat, extension_call, fill_call, preview, reading, registry, rig, rigify, scene_checks, writing
from .core import mapping as mapping_core
from .core import planning, rootmotion, rotations, timing
from .core.errors import PVREDError
from .core.options import (
    MAX_GAP_SECONDS,
    MAX_SECONDS,
    ExtendOptions,
    FillOptions,
    check_extension,
    check_fill,
    options_from,
    read_range,
)
from .registry import (
    AUTO,
    BUNDLED,
    MIN_OBSERVED,
    MODELS_DIR,
    bundled_models,
    choose_model,
    clear_cache,
    foreign_model,
    get_engine,
    get_model,
    is_cmu_armature,
    is_h36m_armature,
)
from .report import summary_of
from .scene_checks import check_object

scene_fps = reading.scene_fps
__all__ = ["extend_motion", "fill_gap", "gap_in_view", "FillOptions", "MAX_GAP_SECONDS", "read_clip", "keyframe_clip",
           "create_armature", "detect_mapping", "clear_mapping", "check_object", "ExtendOptions", "PVREDError",
           "MAX_SECONDS", "AUTO", "BUNDLED", "MIN_OBSERVED", "MODELS_DIR",
           "auto_choice", "bundled_models", "choose_model", "clear_cache", "foreign_model", "get_engine", "get_model",
           "is_cmu_armature", "is_h36m_armature", "scene_fps"]


def auto_choice(obj, mapping=None):
    """(bundled model name, why) Model: Auto would try first on the armature (registry.auto_choice),
    without extending anything; anything but an armature is refused in one line."""
    check_object(obj, need_action=False)
    return registry.auto_choice(obj, mapping)


def _where(context):
    """(scene, view layer) of the given context, else of Blender's current one."""
    context = context or bpy.context
    return context.scene, context.view_layer


def create_armature(model="h36m", name=None, *, context=None):
    """An armature object matching the model's skeleton (rest pose from its offsets); "auto"
    (the sidebar's default) makes the Human3.6M one."""
    return rig.create_armature(get_model("h36m" if model == AUTO else model), name, context or bpy.context)


def clear_mapping(obj):
    """Forget the bone list stored on the armature (the sidebar's list): Extend Motion and Fill Gap
    then find the bones each call (a naming preset, else automatic mapping)."""
    check_object(obj, need_action=False)
    rig.clear_mapping(obj)
    return {"report": f"{obj.name}: the bone list is cleared; each call finds the bones again"}


def detect_mapping(obj, model="h36m", preset=None, allow_partial=False):
    """Store a model joint -> bone list on the armature (the sidebar's list; Extend Motion uses it).
    preset: None (the naming preset that maps the whole body, else automatic mapping) or a preset
    name. Checked before it is stored: the torso, head, arms and legs must be mapped unless
    allow_partial."""
    check_object(obj, need_action=False)
    if model == AUTO:  # the model Auto would extend this armature's motion with
        model = choose_model(obj, None if preset is None else preset, allow_partial)[0]
    skel = get_model(model).skeleton
    rest = rig.rig_rest(obj)
    if preset is None:
        preset, found = mapping_core.detect(skel, rest.names, rest.parents)
    else:
        found = mapping_core.preset_mapping(skel, preset, rest.names, rest.parents)
    how = rig.preset_source(preset)
    if not allow_partial:
        mapping_core.check_complete(skel, found, obj.name, how, rest.names)
    target = mapping_core.build(skel, rest, found)
    rig.store_mapping(obj, skel, found, preset)
    n = len(target.bone_joint)
    return {"preset": preset, "mapping": found,
            "report": f"{obj.name}: {how} maps {n} of the {skel.name} model's {skel.n_joints} joints"}


def read_clip(obj, model, frame_start, frame_end, mapping=None, *, context=None):
    """The action between two scene frames as a dataset clip at the model's fps (frames, columns)."""
    scene, _ = _where(context)
    frame_start, frame_end = read_range(frame_start, frame_end)
    mf = get_model(model)
    check_object(obj)
    target = rig.retarget_for(obj, mf.skeleton, mapping)
    step = timing.model_step(scene_fps(scene), mf.meta["fps"])
    times = frame_start + step * np.arange(int(math.floor((frame_end - frame_start) / step + 1e-9)) + 1)
    return reading.read_window(obj, target, times, step, scene)[0].clip


def keyframe_clip(obj, clip, model, start_frame=1, mapping=None, *, context=None):
    """Key a dataset clip (frames x the dataset's columns, at the model's fps) onto an armature:
    quaternion keys on every mapped bone, location keys on the root's bone. mapping as in
    extend_motion. Returns the last keyed scene frame."""
    where = _where(context)
    mf = get_model(model)
    check_object(obj, need_action=False)
    skel = mf.skeleton
    clip = np.asarray(clip, dtype=np.float64)
    if clip.ndim != 2 or clip.shape[1] != skel.n_columns:
        raise PVREDError(f"clip has shape {clip.shape}, expected (frames, {skel.n_columns}) "
                         f"for the {skel.name} skeleton")
    if not np.all(np.isfinite(clip)):
        raise PVREDError("clip contains NaN or infinite values")
    target = rig.retarget_for(obj, skel, mapping)
    step = timing.model_step(scene_fps(where[0]), mf.meta["fps"])
    key_times = start_frame + step * np.arange(len(clip))
    positions, orientations = rootmotion.absolute_root(clip[:, :6], skel)
    joint_expmaps = clip[:, 3:].reshape(len(clip), skel.n_joints, 3).copy()
    joint_expmaps[:, 0] = rotations.rotmat_to_expmap(orientations)
    between = reading.sample_bones(anim.ChannelReader(obj), obj, target, target.between, key_times)
    bone_quaternions = target.from_model(joint_expmaps, between)
    compat.ensure_action(obj, f"{obj.name}Action")
    if target.is_rigify:
        bone_quaternions = rotations.quat_continuity(bone_quaternions, axis=0)
        rigify.write(obj, target, key_times, bone_quaternions, target.root_location(positions), key_times[0] - 1,
                     where, hold=False)
        return float(key_times[-1])
    for b in target.mapped:
        obj.pose.bones[target.rig.names[b]].rotation_mode = "QUATERNION"
    bone_quaternions = rotations.quat_continuity(bone_quaternions[:, target.mapped], axis=0)
    writing.write_quaternions(obj, target, key_times, bone_quaternions, target.root_location(positions),
                              replace_range=(key_times[0], key_times[-1]))
    return float(key_times[-1])


def extend_motion(obj, frames, *, context=None, options=None, **settings):
    """Predict `frames` scene frames after the mapped bones' last key (start="end") or after the
    current frame (start="current", replacing later keys of the bones it keys) and key them.

    Settings, by keyword (or one ExtendOptions as `options`; core/options.py):
    model: "auto" (the bundled model chosen from the armature, registry.auto_choice), a bundled
    name ("h36m", "cmu", "cmu_extra", "humanoid"), a model file's path or a loaded ModelFile.
    observed: at most this many model frames of context (default: the model's training length); a
    shorter action is observed whole, down to the model's shortest. key_every: key every Nth scene
    frame. progress: callable(fraction). mapping: which bone follows which model joint: None (the
    armature's stored bone list, else a naming preset that maps the whole body, else automatic
    mapping), a preset name ("auto", "dataset", "cmu_bvh", "mixamo") or a {joint: bone} dict; found
    from names it must map the torso, head, arms and legs unless allow_partial=True. unmapped:
    "keep", "hold" or "damped" for animated bones outside the mapping. bones: key only these mapped
    bones (names). observe_range: (first, last) scene frames observed; the prediction starts after
    `last`. root_motion: "continue" or "in_place". blend: seconds of easing from the old motion.
    mark: keyframe type compat.PREDICTED_KEY_TYPE and a "PVRED" marker. reduce: a tolerance in
    degrees for key reduction (None: every frame). self_check: test the network on the action's
    own earlier frames and lean on holding or Linear continuation as far as that test says.
    context: whose scene and view layer (default bpy.context). Returns a summary dict;
    summary["report"] is the line the operator shows.
    """
    return run_steps(extension_steps(obj, frames, context=context, options=options, **settings))


def run_steps(steps):
    """Run a steps generator (extension_steps) to its end; returns what it returns."""
    while True:
        try:
            next(steps)
        except StopIteration as done:
            return done.value


# The share of a call's progress each part ends at: reading, the network (with the self-check),
# writing (key reduction included). Within each, progress moves on as the part's own work does.
READ_DONE, PLAN_DONE = 0.2, 0.7


def extension_steps(obj, frames, *, context=None, options=None, **settings):
    """extend_motion as a generator: it yields the fraction done between its parts (prepare, read,
    plan, write) and returns the summary. Nothing in the file changes before the last part, so a
    caller that stops early (the operator, when Esc is pressed) leaves the scene as it was.
    options.progress is called at least every 10% of the work, within the parts too."""
    scene, view_layer = _where(context)
    options = _call_options(obj, scene, options, settings, ExtendOptions, "extend")
    frames, options = check_extension(frames, scene_fps(scene), options)
    notify = options.progress or (lambda fraction: None)
    call = extension_call.prepare(obj, frames, options, scene)
    notify(0.05)
    yield 0.05
    clock = [time.perf_counter()]
    future = planning.source_times(call.end, call.step, planning.model_frames_needed(frames, call.step)) \
        if options.unmapped == "keep" else None
    window, reader = reading.read_window(obj, call.target, timing.window_times(call.end, call.n_read, call.step),
                                         call.step, scene, future, progress=_within(notify, 0.05, READ_DONE))
    notify(READ_DONE)
    yield READ_DONE
    clock.append(time.perf_counter())
    action = obj.animation_data.action
    plan, written, fallback_keys = extension_call.plan(call, window, reader, _within(notify, READ_DONE, PLAN_DONE))
    notify(PLAN_DONE)
    yield PLAN_DONE
    _unchanged(obj, action, "Extend Motion", "extend")
    clock.append(time.perf_counter())
    extension_call.write(call, plan, written, fallback_keys, reader, (scene, view_layer),
                         _within(notify, PLAN_DONE, 1.0))
    notify(1.0)
    clock.append(time.perf_counter())
    return summary_of(call, plan, written, dict(zip(("read", "infer", "write"), np.diff(clock).tolist())))


def _call_options(obj, scene, options, settings, kind, doing):
    """The checks every keying call starts with, and its settings as one `kind` of options."""
    if options is not None and settings:
        raise PVREDError(f"give the settings either as an {kind.__name__} or as keywords, not both")
    options = options if options is not None else options_from(settings, kind)
    check_object(obj, doing=doing)
    if preview.pending(obj) is not None:  # its Discard would throw these keys away too
        raise PVREDError(f"{obj.name} shows a preview: apply or discard it first (PVRED panel)")
    scene_checks.check_scene(scene)
    return options


def _unchanged(obj, action, name, doing):
    """Before the write: a click runs in parts, and another window may have changed the object."""
    check_object(obj, doing=doing)
    if obj.animation_data.action is not action:
        raise PVREDError(f"{obj.name}'s action changed while {name} ran: nothing was keyed, run it again")


def _within(notify, start, end):
    """progress(fraction of one part) as the call's progress between `start` and `end`."""
    return lambda fraction: notify(start + (end - start) * min(max(float(fraction), 0.0), 1.0))


def fill_gap(obj, first, last, *, context=None, options=None, **settings):
    """Key the scene frames strictly between `first` and `last` with motion that joins the
    armature's motion up to `first` and from `last` on, which never changes (every frame outside
    the gap plays as before). The fill: a cubic Hermite curve through both ends with the motion's
    own slopes, corrected by the bundled in-between network of the model's skeleton
    (core/inbetween.py); gaps up to MAX_GAP_SECONDS.

    Settings, by keyword (or one FillOptions as `options`): model, mapping, allow_partial, bones,
    key_every, mark and reduce as in extend_motion; method: "auto" (the network where the
    skeleton has one) or "hermite" (the curve alone); gap_model: an in-between model file
    (model/train_gap.py) instead of the bundled one; progress: callable(fraction). Returns a
    summary dict; summary["report"] is the line the operator shows."""
    return run_steps(fill_steps(obj, first, last, context=context, options=options, **settings))


def gap_in_view(obj, frame, bones=None, scene_fps=None, *, model=AUTO, mapping=None):
    """(first, last) of the gap the Fill Gap button fills around `frame` (fill_call.gap_in_view), from
    the mapped bones' keys (a prop's keys do not split the body's gap), on Rigify all controls'."""
    check_object(obj, doing="fill")
    _, target, _ = extension_call.model_and_target(obj, FillOptions(model=model, mapping=mapping))
    counted = None if target.is_rigify else {target.rig.names[b] for b in target.mapped}
    return fill_call.gap_in_view(obj, frame, bones, scene_fps, counted)


def fill_steps(obj, first, last, *, context=None, options=None, **settings):
    """fill_gap as a generator (as extension_steps): nothing changes before its last part."""
    scene, view_layer = _where(context)
    options = _call_options(obj, scene, options, settings, FillOptions, "fill")
    (first, last), options = check_fill(first, last, scene_fps(scene), options)
    notify = options.progress or (lambda fraction: None)
    call = fill_call.prepare(obj, first, last, options, scene)
    notify(0.05)
    yield 0.05
    clock = [time.perf_counter()]
    ends, reader = fill_call.read(call, scene, progress=_within(notify, 0.05, READ_DONE))
    notify(READ_DONE)
    yield READ_DONE
    clock.append(time.perf_counter())
    action = obj.animation_data.action
    bones, location = fill_call.plan(call, ends, reader)
    notify(PLAN_DONE)
    yield PLAN_DONE
    _unchanged(obj, action, "Fill Gap", "fill")
    clock.append(time.perf_counter())
    removed = fill_call.write(call, bones, location, reader, (scene, view_layer), _within(notify, PLAN_DONE, 1.0))
    notify(1.0)
    clock.append(time.perf_counter())
    return fill_call.summary_of(call, removed, dict(zip(("read", "fill", "write"), np.diff(clock).tolist())))
