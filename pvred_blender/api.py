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
import dataclasses
import math
import time

import bpy
import numpy as np

from . import anim, compat, continuation, preview, reading, registry, rig, rigify, scene_checks, writing
from .core import mapping as mapping_core
from .core import planning, rootmotion, rotations, selfcheck, timing
from .core.errors import PVREDError
from .core.options import MAX_SECONDS, ExtendOptions, check_extension, options_from
from .registry import (
    AUTO,
    BUNDLED,
    MIN_OBSERVED,
    MODELS_DIR,
    auto_choice,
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
__all__ = ["extend_motion", "read_clip", "keyframe_clip", "create_armature", "detect_mapping", "check_object",
           "ExtendOptions", "PVREDError", "MAX_SECONDS", "AUTO", "BUNDLED", "MIN_OBSERVED", "MODELS_DIR",
           "auto_choice", "bundled_models", "choose_model", "clear_cache", "foreign_model", "get_engine", "get_model",
           "is_cmu_armature", "is_h36m_armature", "scene_fps"]


def _where(context):
    """(scene, view layer) of the given context, else of Blender's current one."""
    context = context or bpy.context
    return context.scene, context.view_layer


def create_armature(model="h36m", name=None, *, context=None):
    """An armature object matching the model's skeleton (rest pose from its offsets); "auto"
    (the sidebar's default) makes the Human3.6M one."""
    return rig.create_armature(get_model("h36m" if model == AUTO else model), name, context or bpy.context)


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


@dataclasses.dataclass
class Call:
    """What one extend_motion call works with, found before anything is read."""
    obj: object
    frames: int
    options: ExtendOptions
    fps: float                # the scene's
    model_file: object
    engine: object
    target: object            # the Retarget onto the armature
    auto_reason: object       # why Model Auto chose the model, or None
    keyed: list               # mapped rig bones (indices) that get keys
    keyed_free: list          # named bones that follow no joint
    never_keyed: list         # mapped bones the action never keys (left as they are)
    overridden: list          # mapped bones constraints may override (names)
    step: float               # scene frames per model frame
    end: float                # the scene frame of the last observed frame
    n_observed: int           # model frames the network observes
    n_read: int               # model frames read (the self-check reads more)
    replace_after: object     # later keys of the keyed bones are replaced after this frame, or None


@dataclasses.dataclass
class Written:
    """What the write step did, for the report."""
    converted: list = dataclasses.field(default_factory=list)
    switched: list = dataclasses.field(default_factory=list)
    replaced: int = 0
    reduction: tuple = (0, 0)
    free_bones: list = dataclasses.field(default_factory=list)
    moving_parents: list = dataclasses.field(default_factory=list)
    travelling: list = dataclasses.field(default_factory=list)
    not_continued: list = dataclasses.field(default_factory=list)
    frame_end: int = None     # the scene's End frame after the call


def extend_motion(obj, frames, *, context=None, options=None, **settings):
    """Predict `frames` scene frames after the mapped bones' last key (start="end") or after the
    current frame (start="current", replacing later keys of the bones it keys) and key them.

    Settings, by keyword (or one ExtendOptions as `options`; core/options.py):
    model: "auto" (the bundled model chosen from the armature, registry.auto_choice), a bundled
    name ("h36m", "cmu", "humanoid"), a model file's path or a loaded ModelFile.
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
    scene, view_layer = _where(context)
    if options is not None and settings:
        raise PVREDError("give the settings either as an ExtendOptions or as keywords, not both")
    options = options if options is not None else options_from(settings)
    check_object(obj)
    if preview.pending(obj) is not None:  # its Discard would throw these keys away too
        raise PVREDError(f"{obj.name} shows a preview: apply or discard it first (PVRED panel)")
    scene_checks.check_scene(scene)
    frames, options = check_extension(frames, scene_fps(scene), options)
    notify = options.progress or (lambda fraction: None)
    call = _prepare(obj, frames, options, scene)
    notify(0.05)
    clock = [time.perf_counter()]
    future = planning.source_times(call.end, call.step, planning.model_frames_needed(frames, call.step)) \
        if options.unmapped == "keep" else None
    window, reader = reading.read_window(obj, call.target, timing.window_times(call.end, call.n_read, call.step),
                                         call.step, scene, future)
    notify(0.2)
    clock.append(time.perf_counter())
    plan, written, fallback_keys = _plan(call, window, reader)
    notify(0.7)
    clock.append(time.perf_counter())
    _write(call, plan, written, fallback_keys, reader, (scene, view_layer))
    notify(1.0)
    clock.append(time.perf_counter())
    return summary_of(call, plan, written, dict(zip(("read", "infer", "write"), np.diff(clock).tolist())))


def _prepare(obj, frames, o, scene):
    """The Call: model, mapping, bones to key and the observed window's extent, all checked."""
    auto_reason = target = None
    model = o.model
    if isinstance(model, str) and model == AUTO:
        model, auto_reason, target = choose_model(obj, o.mapping, o.allow_partial)
    mf = get_model(model)
    engine = get_engine(mf)
    target = target or rig.retarget_for(obj, mf.skeleton, o.mapping, o.allow_partial)
    if target.is_rigify and o.unmapped != "keep":
        raise PVREDError(f"{obj.name} is a Rigify rig: its other bones follow its controls, so unmapped must be "
                         f"'keep', got {o.unmapped!r}")
    fps = scene_fps(scene)
    keyed, keyed_free = scene_checks.bones_to_key(obj, target, o.bones, o.blend * fps, o.reduce)
    never_keyed = [] if target.is_rigify or o.bones is not None else scene_checks.never_keyed(obj, target, keyed)
    keyed = [b for b in keyed if b not in never_keyed]
    overridden = [] if target.is_rigify else scene_checks.overridden_bones(obj, target)
    scene_checks.check_curves(obj, target, o.unmapped)
    step = timing.model_step(fps, mf.meta["fps"])
    end, n_observed, n_available = reading.observation_end(obj, target, mf, o.observed, o.start, step, scene,
                                                           o.observe_range)
    n_read = min(n_available, selfcheck.history_frames(n_observed, mf.meta["fps"])) if o.self_check else n_observed
    replace_after = end if o.start == "current" or o.observe_range is not None else None
    return Call(obj, frames, o, fps, mf, engine, target, auto_reason, keyed, keyed_free, never_keyed, overridden,
                step, end, n_observed, n_read, replace_after)


def _plan(call, window, reader):
    """(the MotionPlan, the Written record so far, the keys of bones the network does not predict)."""
    obj, target, o = call.obj, call.target, call.options
    plan = planning.plan_extension(call.engine, target, window, call.frames, o.key_every, o.unmapped, o.root_motion,
                                   n_context=call.n_observed,
                                   check_min_context=registry.shortest_observed(call.model_file)
                                   if o.self_check else None)
    if o.blend:
        plan = continuation.blended(obj, target, reader, plan, call.end, o.blend * call.fps)
    free_bones = [] if target.is_rigify else reading.animated_free_bones(obj, target, reader)
    moving = [] if target.is_rigify else scene_checks.moving_root_parents(obj, target, reader, window.times)
    if o.bones is not None:  # only the named bones get keys, the fallback's too
        free_bones = [pb for pb in free_bones if pb.name in call.keyed_free]
    fallback_keys = [] if o.unmapped == "keep" else continuation.fallback_keys(
        reader, free_bones, window.times[-2:], plan.key_times, window.scene_fps, o.unmapped)
    # the moving parents' location is theirs to continue (the travel) or, In Place, to hold: not the
    # fallback's (damped, it drifted on)
    travelling, not_continued = scene_checks.travelling_parents(obj, reader, moving, call.end, call.replace_after,
                                                                o.bones, call.keyed_free)
    fallback_keys = [k for k in fallback_keys if not (k[1] == "location" and k[0].name in travelling)]
    fallback_keys += continuation.travel_keys(obj, reader, travelling, window.times, plan.key_times,
                                              window.scene_fps, hold=o.root_motion == "in_place")
    written = Written(free_bones=[pb for pb in free_bones if pb.name not in travelling], moving_parents=moving,
                      travelling=travelling, not_continued=not_continued)
    return plan, written, fallback_keys


def _write(call, plan, written, fallback_keys, reader, where):
    """Key the plan: everything is computed, now the file changes."""
    obj, target, o = call.obj, call.target, call.options
    key_type = compat.PREDICTED_KEY_TYPE if o.mark else None
    if target.is_rigify:
        written.converted, written.switched, written.replaced = rigify.write(
            obj, target, plan.key_times, plan.bone_quaternions, plan.root_location, call.end, where,
            key_type=key_type)
    else:
        written.reduction, written.replaced = writing.write_plan(
            obj, target, reader, plan, fallback_keys, call.end, call.replace_after, call.keyed, key_type, o.reduce)
    scene = where[0]
    if o.mark:  # one PVRED marker: on the first frame of the latest extension
        for marker in [m for m in scene.timeline_markers if m.name == "PVRED"]:
            scene.timeline_markers.remove(marker)
        scene.timeline_markers.new("PVRED", frame=int(plan.key_times[0]))
    # playback reaches the new keys (the scene's End frame grows with the rest of the call's undo step)
    written.frame_end = scene.frame_end = max(scene.frame_end, int(math.ceil(plan.key_times[-1] - 1e-6)))
    # found from names: kept as the sidebar's editable list (where the add-on is registered)
    if o.mapping is None and target.preset is not None and hasattr(obj, "pvred_mapping"):
        rig.store_mapping(obj, call.model_file.skeleton, target.joint_names_to_bones(), target.preset)
