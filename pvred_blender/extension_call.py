"""One Extend Motion call, part by part (api.extension_steps runs them): what the call works
with, found and checked before anything is read (Call, prepare); the plan and the keys of bones
the network does not predict (plan); the keys written (write, the only part that changes the
file; Written records what it did, for the report)."""
import dataclasses
import math

from . import compat, continuation, reading, registry, rig, rigify, scene_checks, writing
from .core import longrun, planning, selfcheck, timing
from .core.errors import PVREDError
from .core.options import ExtendOptions
from .reading import scene_fps
from .registry import AUTO, choose_model, get_engine, get_model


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
    controls: list = dataclasses.field(default_factory=list)  # the Rigify controls keyed
    switched: list = dataclasses.field(default_factory=list)
    replaced: int = 0
    reduction: tuple = (0, 0)
    free_bones: list = dataclasses.field(default_factory=list)
    moving_parents: list = dataclasses.field(default_factory=list)
    travelling: list = dataclasses.field(default_factory=list)
    not_continued: list = dataclasses.field(default_factory=list)
    frame_end: int = None     # the scene's End frame after the call


def model_and_target(obj, o):
    """(the ModelFile, its Retarget onto the armature, why Model Auto chose it or None) for the
    settings' model, mapping and allow_partial: Extend Motion's and Fill Gap's first step."""
    auto_reason = target = None
    model = o.model
    if isinstance(model, str) and model == AUTO:
        model, auto_reason, target = choose_model(obj, o.mapping, o.allow_partial)
    mf = get_model(model)
    return mf, target or rig.retarget_for(obj, mf.skeleton, o.mapping, o.allow_partial), auto_reason


def prepare(obj, frames, o, scene):
    """The Call: model, mapping, bones to key and the observed window's extent, all checked."""
    mf, target, auto_reason = model_and_target(obj, o)
    engine = get_engine(mf)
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
    # the self-check reads more history, unless the model's trust table lets it change nothing
    checked = o.self_check and selfcheck.trusted(engine.self_check_shrink)
    n_read = min(n_available, selfcheck.history_frames(n_observed, mf.meta["fps"])) if checked else n_observed
    if longrun.needs_fallback(planning.model_frames_needed(frames, step), mf.meta["fps"]):  # its cycle is looked for
        n_read = max(n_read, min(n_available, int(round(longrun.HISTORY_SECONDS * mf.meta["fps"]))))
    replace_after = end if o.start == "current" or o.observe_range is not None else None
    return Call(obj, frames, o, fps, mf, engine, target, auto_reason, keyed, keyed_free, never_keyed, overridden,
                step, end, n_observed, n_read, replace_after)


def plan(call, window, reader, progress):
    """(the MotionPlan, the Written record so far, the keys of bones the network does not predict)."""
    obj, target, o = call.obj, call.target, call.options
    plan = planning.plan_extension(call.engine, target, window, call.frames, o.key_every, o.unmapped, o.root_motion,
                                   n_context=call.n_observed,
                                   check_min_context=registry.shortest_observed(call.model_file)
                                   if o.self_check else None, progress=progress)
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


def write(call, plan, written, fallback_keys, reader, where, progress):
    """Key the plan: everything is computed, now the file changes."""
    obj, target, o = call.obj, call.target, call.options
    key_type = compat.PREDICTED_KEY_TYPE if o.mark else None
    if target.is_rigify:
        written.controls, written.switched, written.replaced = rigify.write(
            obj, target, plan.key_times, plan.bone_quaternions, plan.root_location, call.end, where,
            key_type=key_type, progress=progress)
    else:
        written.reduction, written.replaced = writing.write_plan(
            obj, target, reader, plan, fallback_keys, call.end, call.replace_after, call.keyed, key_type, o.reduce,
            progress)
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
