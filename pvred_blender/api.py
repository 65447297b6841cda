"""The Python API of the extension; the operators and batch mode call these functions.

    import bpy, pvred_blender.api as p
    p.extend_motion(bpy.data.objects["Armature"], 25)           # 25 scene frames, bundled h36m model
    p.extend_motion(obj, 100, model="cmu", start="current", key_every=2)

Bad input raises PVREDError (a ValueError) with one line, before anything in the file changes.
"""
import dataclasses
import math
import os
import time

import bpy
import mathutils
import numpy as np

from . import anim, compat, rig, rigify
from .core import fallback, planning, rootmotion, rotations, selfcheck, timing
from .core import mapping as mapping_core
from .core.engine import Engine
from .core.errors import PVREDError
from .core.modelfile import ModelFile, load_model

MODELS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "models")
BUNDLED = ("h36m", "cmu", "humanoid")
AUTO = "auto"  # the bundled model chosen from the armature (choose_model)
CMU_NAMINGS = ("dataset", "cmu_bvh")  # the CMU model's own names, the CMU database's BVH names
# joints only the CMU skeleton has (its BVH names LHipJoint, RHipJoint, LowerBack, Neck1): the rest of
# the cmu_bvh names (Hips, Spine, LeftUpLeg, ...) are common BVH and Mixamo names
CMU_ONLY_JOINTS = ("lhipjoint", "rhipjoint", "lowerback", "upperneck")
# The shortest observed window, in model frames (0.4 s at 25 fps), for model files that do not
# say (observed_min): the bundled models beat holding the pose from 12 observed frames on
# (BENCHMARKS.md, "Short clips").
MIN_OBSERVED = 10
_cache = {}


def bundled_models():
    """Names of the models shipped in pvred_blender/models."""
    return [n for n in BUNDLED if os.path.isfile(os.path.join(MODELS_DIR, n + ".npz"))]


def get_model(model="h36m"):
    """A ModelFile from a bundled name, a path, or a ModelFile (loaded once and cached)."""
    if isinstance(model, ModelFile):
        return model
    if model == AUTO:
        raise PVREDError("Auto picks a bundled model when motion is extended: pick Human3.6M, CMU or Humanoid here")
    path = os.path.join(MODELS_DIR, model + ".npz") if model in BUNDLED else bpy.path.abspath(str(model))
    if model in BUNDLED and not os.path.isfile(path):
        raise PVREDError(f"the bundled {model} model is not installed ({path})")
    key = (path, os.path.getmtime(path) if os.path.isfile(path) else None)
    if key not in _cache:
        _cache[key] = load_model(path)
    return _cache[key]


def is_h36m_armature(obj):
    """True when the armature carries every Human3.6M joint name, the end joints too: the CMU
    database's BVH files share Human3.6M's body names (Hips, LeftUpLeg, Spine1, ...) but not its
    end joints (LeftWrist_End_End, ...)."""
    return set(get_model("h36m").skeleton.joint_names) <= {b.name for b in obj.data.bones}


def is_cmu_armature(obj):
    """True when a CMU naming (the CMU model's joint names, as its Add Model Armature makes them, or
    the CMU database's BVH names) maps the whole body and the joints only the CMU skeleton has
    (CMU_ONLY_JOINTS: LHipJoint, RHipJoint, LowerBack, Neck1), so a Mixamo or plain BVH rig is not one."""
    skel, names = get_model("cmu").skeleton, [b.name for b in obj.data.bones]
    for naming in CMU_NAMINGS:
        found = mapping_core.preset_mapping(skel, naming, names)
        if not mapping_core.missing_parts(skel, found) and all(j in found for j in CMU_ONLY_JOINTS):
            return True
    return False


def foreign_model():
    """The bundled model Auto gives a rig named like neither data set: the humanoid model, or the
    CMU model where the humanoid one is not installed."""
    return "humanoid" if "humanoid" in bundled_models() else "cmu"


def auto_choice(obj, mapping=None):
    """(bundled model name, why) that Model: Auto tries first on the armature: the Human3.6M model
    on an armature with every Human3.6M joint name (end joints too), the CMU model on a CMU-named
    one, and on every other rig the humanoid model (trained on CMU and Human3.6M motion on one
    skeleton: it continues motion of either kind, BENCHMARKS.md "A model for any humanoid"), or
    the CMU model where the humanoid one is not installed. With a mapping given the names are not
    looked at: the CMU skeleton's model for rigs named like neither is tried first."""
    foreign = foreign_model()
    if mapping is not None:
        return foreign, "a bone mapping was given"
    if is_h36m_armature(obj):
        return "h36m", "the armature has its joint names"
    if is_cmu_armature(obj):
        return "cmu", "the armature has the CMU data's bone names"
    return foreign, "the armature is named like neither data set"


def choose_model(obj, mapping=None, allow_partial=False):
    """(bundled model name, why, its Retarget onto the armature) for Model: Auto (auto_choice).
    If the chosen model's skeleton cannot be mapped onto the armature, the other skeleton's model
    is tried."""
    first, why = auto_choice(obj, mapping)
    order = (first, "cmu" if first == "h36m" else "h36m")
    refusal = None
    for name in order:
        try:
            target = rig.retarget_for(obj, get_model(name).skeleton, mapping, allow_partial)
            return name, why if name == order[0] else f"the {order[0]} skeleton does not map onto the armature", target
        except PVREDError as err:
            refusal = refusal or err
    raise refusal


def get_engine(model):
    """The numpy engine of a model (built once per loaded model file)."""
    mf = get_model(model)
    key = ("engine", id(mf))
    if key not in _cache:
        _cache[key] = Engine(mf)
    return _cache[key]


def scene_fps(scene):
    return scene.render.fps / scene.render.fps_base


def create_armature(model="h36m", name=None):
    """An armature object matching the model's skeleton (rest pose from its offsets); "auto"
    (the sidebar's default) makes the Human3.6M one."""
    return rig.create_armature(get_model("h36m" if model == AUTO else model), name)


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


def check_object(obj, need_action=True):
    """PVREDError with one line unless obj is an armature with an action Extend Motion can extend
    (need_action=False: an armature). The first check of every call, the operators' too."""
    if obj is None:
        raise PVREDError("no active object: select an armature")
    if not isinstance(obj, bpy.types.Object):
        raise PVREDError(f"expected a Blender object (an armature), got {type(obj).__name__}")
    try:
        object_type = obj.type
    except ReferenceError:  # a Python handle on an object deleted from the file
        raise PVREDError("the object was removed from the file: select an armature") from None
    if object_type != "ARMATURE":
        raise PVREDError(f"{obj.name} is not an armature")
    if need_action:
        ad = obj.animation_data
        if ad is None or ad.action is None:
            raise PVREDError(f"{obj.name} has no action to extend")
        if not compat.is_editable(ad.action):
            where = ad.action.library.filepath if ad.action.library is not None else "a missing library"
            raise PVREDError(f"action {ad.action.name} is linked from {where}: make it local first")
        _check_what_plays(obj)


def _check_what_plays(obj):
    """Refuse where new keys in the object's action would change frames before the prediction:
    NLA strips under it (the action's new curves override them on every frame), an action
    shared with other objects (they would move too), an action without a slot for this object."""
    ad = obj.animation_data
    if ad.use_tweak_mode or any(not t.mute and len(t.strips) for t in ad.nla_tracks):
        raise PVREDError(f"{obj.name} plays NLA strips: keys added to its action would override them on earlier "
                         f"frames too; bake the NLA (or push the action down and extend a strip's action on its own)")
    shared = compat.objects_sharing_curves(obj)
    if shared:
        raise PVREDError(f"action {ad.action.name} also animates {', '.join(shared[:3])}: extending it would move "
                         f"them too; make the action single-user first (the number beside its name)")
    if not compat.has_slot(obj):
        raise PVREDError(f"action {ad.action.name} has no slot for {obj.name} (it was made for another object): "
                         f"pick {obj.name}'s slot or give it an action of its own")


def _read_window(obj, target, times, step, future_times=None):
    """An ObservedWindow at scene-frame times (joint 0 the absolute orientation) and the channel
    reader. future_times: also sample the bones between mapped ones there (for unmapped="keep").
    A Rigify rig is read from its evaluated deform bones instead of curves."""
    reader = anim.ChannelReader(obj)
    if target.is_rigify:
        return _read_rigify_window(obj, target, times, step, future_times), reader
    bone_quaternions = _sample_bones(reader, obj, target, target.chain, times)
    location = anim.sample_location(reader, _root_bone(obj, target), times)
    initial = _root_before(obj, target, reader, times[0] - step)
    between = None if future_times is None else _sample_bones(reader, obj, target, target.between, future_times)
    return _window(target, times, step, bone_quaternions, location, initial, between), reader


def _window(target, times, step, bone_quaternions, location, initial, between):
    """The ObservedWindow of the rig's pose quaternions and root location at `times`."""
    joint_expmaps = target.to_model(bone_quaternions)
    root_positions = target.root_position(location)
    root_orientations = rotations.expmap_to_rotmat(joint_expmaps[:, 0])
    clip = np.zeros((len(times), target.skeleton.n_columns))
    clip[:, 3:] = joint_expmaps.reshape(len(times), -1)
    clip[:, :6] = rootmotion.relative_root(root_positions, root_orientations, target.skeleton, initial)
    return planning.ObservedWindow(times, step, scene_fps(bpy.context.scene), clip, joint_expmaps,
                                    bone_quaternions, root_positions, root_orientations, between)


def _read_rigify_window(obj, target, times, step, future_times):
    """The window of a driven rig: every bone of its deform chain is mapped, none lies between."""
    first_key = obj.animation_data.action.curve_frame_range[0]
    before = target.skeleton.root_rotation == "increment" and times[0] - step >= first_key - 1e-6
    read_at = np.concatenate([[times[0] - step], times]) if before else np.asarray(times)
    bone_quaternions, location = rigify.read(obj, target, read_at)
    initial = None
    if before:
        orientation = rotations.expmap_to_rotmat(target.to_model(bone_quaternions[:1])[:, 0])
        initial = (target.root_position(location[:1])[0], orientation[0])
        bone_quaternions, location = bone_quaternions[1:], location[1:]
    between = None if future_times is None else np.tile([1.0, 0, 0, 0], (len(future_times), len(target.rig.names), 1))
    return _window(target, times, step, bone_quaternions, location, initial, between)


def _root_before(obj, target, reader, time):
    """(position, orientation) of the root one model frame before the window, for skeletons that
    store the root as increments, when the root is keyed there; else None (the origin)."""
    if target.skeleton.root_rotation != "increment":
        return None
    root = _root_bone(obj, target)
    keyed = reader.keyed_range(root, [("location", 3), anim.rotation_property(root)])
    if keyed is None or time < keyed[0] - 1e-6:
        return None
    bone_quaternions = _sample_bones(reader, obj, target, target.chain, np.array([time]))
    orientation = rotations.expmap_to_rotmat(target.to_model(bone_quaternions)[:, 0])
    position = target.root_position(anim.sample_location(reader, root, np.array([time])))
    return position[0], orientation[0]


def _root_bone(obj, target):
    return obj.pose.bones[target.rig.names[target.root_bone]]


def _sample_bones(reader, obj, target, bones, times):
    """Pose quaternions (T, N, 4) of the given rig bones from their curves (identity elsewhere)."""
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(times), len(target.rig.names), 1))
    bones = list(bones)
    if bones:
        q[:, bones] = anim.sample_bone_rotations(reader, [obj.pose.bones[target.rig.names[b]] for b in bones], times)
    return q


def read_clip(obj, model, frame_start, frame_end, mapping=None):
    """The action between two scene frames as a dataset clip at the model's fps (frames, columns)."""
    mf = get_model(model)
    check_object(obj)
    target = rig.retarget_for(obj, mf.skeleton, mapping)
    step = timing.model_step(scene_fps(bpy.context.scene), mf.meta["fps"])
    times = frame_start + step * np.arange(int(math.floor((frame_end - frame_start) / step + 1e-9)) + 1)
    return _read_window(obj, target, times, step)[0].clip


def keyframe_clip(obj, clip, model, start_frame=1, mapping=None):
    """Key a dataset clip (frames x the dataset's columns, at the model's fps) onto an armature:
    quaternion keys on every mapped bone, location keys on the root's bone. mapping as in
    extend_motion. Returns the last keyed scene frame."""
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
    step = timing.model_step(scene_fps(bpy.context.scene), mf.meta["fps"])
    frames = start_frame + step * np.arange(len(clip))
    positions, orientations = rootmotion.absolute_root(clip[:, :6], skel)
    joint_expmaps = clip[:, 3:].reshape(len(clip), skel.n_joints, 3).copy()
    joint_expmaps[:, 0] = rotations.rotmat_to_expmap(orientations)
    between = _sample_bones(anim.ChannelReader(obj), obj, target, target.between, frames)
    bone_quaternions = target.from_model(joint_expmaps, between)
    compat.ensure_action(obj, f"{obj.name}Action")
    if target.is_rigify:
        bone_quaternions = rotations.quat_continuity(bone_quaternions, axis=0)
        rigify.write(obj, target, frames, bone_quaternions, target.root_location(positions), frames[0] - 1,
                     hold=False)
        return float(frames[-1])
    for b in target.mapped:
        obj.pose.bones[target.rig.names[b]].rotation_mode = "QUATERNION"
    bone_quaternions = rotations.quat_continuity(bone_quaternions[:, target.mapped], axis=0)
    _write_quaternions(obj, target, frames, bone_quaternions, target.root_location(positions),
                       replace_range=(frames[0], frames[-1]))
    return float(frames[-1])


def extend_motion(obj, frames, model=AUTO, observed=None, start="end", key_every=1, progress=None,
                  mapping=None, unmapped="keep", allow_partial=False, bones=None, observe_range=None,
                  root_motion="continue", blend=0.0, mark=True, reduce=None, self_check=True):
    """Predict `frames` scene frames after the action's last key (start="end") or after the current
    frame (start="current", replacing later keys of the bones it keys) and key them as quaternions.

    model: "auto" (the bundled model chosen from the armature, see auto_choice), a
    bundled name ("h36m", "cmu", "humanoid"), a model file's path or a loaded ModelFile.
    observed: at most this many model frames of context (default: the model's training length,
    50: 2 s at Human3.6M's 25 fps, 0.83 s at CMU's 60); a shorter action is observed whole, down
    to the model's shortest (MIN_OBSERVED model frames unless its file says).
    key_every: key every Nth scene frame. progress: optional callable(fraction).
    mapping: which bone follows which model joint: None (the armature's stored bone list, else the
    naming preset that maps the whole body, else automatic mapping from bone names and the bone
    tree), a preset name ("auto", "dataset", "cmu_bvh", "mixamo") or a {joint: bone} dict.
    Found from names, it must map the torso, head, arms and legs, else the call refuses naming
    what is missing; allow_partial=True extends only the bones found. unmapped: what animated
    bones outside the mapping do: "keep" (left alone), "hold" (keyed at their last value) or
    "damped" (damped constant velocity).
    bones: key only these mapped bones (names; the model still reads the whole body), None = all.
    observe_range: (first, last) scene frames: observe the keys in that range only and predict
    after `last`, replacing the mapped bones' later keys (instead of `start`).
    root_motion: "continue" (the root walks on at its last height) or "in_place" (its ground position
    held too).
    blend: seconds over which the new keys go from the old motion (what the curves play there now:
    the keys being replaced, or the held pose; the root's travel goes on) into the prediction
    (smoothstep; 0 = none).
    mark: the new keys get the keyframe type compat.PREDICTED_KEY_TYPE and a timeline marker
    "PVRED" sits on the first new frame.
    reduce: a tolerance in degrees: each bone keeps only the keys its Bezier curves need to play
    the prediction within it (the root's location within REDUCE_LOCATION units); None = every frame.
    self_check: test the network on the action's own earlier frames and blend its prediction with
    holding the pose and Linear continuation as far as that test says (core/selfcheck.py); it
    reads the context plus 1.25 s before the observed end (more than `observed`, which limits what
    the network sees; observe_range limits both); False = plain inference.
    Returns a summary dict; summary["report"] is the line the operator shows.
    """
    notify_progress = progress or (lambda fraction: None)
    # check: every argument, the model, the mapping and the observed window, before reading
    check_object(obj)
    frames, key_every, observed = _check_arguments(frames, key_every, start, unmapped, observed, progress,
                                                   allow_partial)
    observe_range, blend_frames = _check_options(obj, start, observe_range, root_motion, blend, mark, reduce,
                                                 self_check)
    mark, self_check = bool(mark), bool(self_check)
    auto_reason = target = None
    if isinstance(model, str) and model == AUTO:
        model, auto_reason, target = choose_model(obj, mapping, allow_partial)
    mf = get_model(model)
    engine = get_engine(mf)
    target = target or rig.retarget_for(obj, mf.skeleton, mapping, allow_partial)
    if target.is_rigify and unmapped != "keep":
        raise PVREDError(f"{obj.name} is a Rigify rig: its other bones follow its controls, so unmapped must be "
                         f"'keep', got {unmapped!r}")
    keyed, keyed_free = _bones_to_key(obj, target, bones, blend_frames, reduce)
    never_keyed = [] if target.is_rigify or bones is not None else _never_keyed(obj, target, keyed)
    keyed = [b for b in keyed if b not in never_keyed]
    overridden = [] if target.is_rigify else _overridden_bones(obj, target)
    step = timing.model_step(scene_fps(bpy.context.scene), mf.meta["fps"])
    end, n_observed, n_available = _observation_end(obj, target, mf, observed, start, step, observe_range)
    n_read = min(n_available, selfcheck.history_frames(n_observed, mf.meta["fps"])) if self_check else n_observed
    replace_after = end if start == "current" or observe_range is not None else None
    notify_progress(0.05)
    # read
    clock = [time.perf_counter()]
    n_model = planning.model_frames_needed(frames, step)
    future = planning.source_times(end, step, n_model) if unmapped == "keep" else None
    window, reader = _read_window(obj, target, timing.window_times(end, n_read, step), step, future)
    free_bones = [] if target.is_rigify else _animated_free_bones(obj, target, reader)
    moving_parents = [] if target.is_rigify else _moving_root_parents(obj, target, reader, window.times)
    notify_progress(0.2)
    clock.append(time.perf_counter())
    # plan (numpy, core/planning.py)
    plan = planning.plan_extension(engine, target, window, frames, key_every, unmapped, root_motion,
                                    n_context=n_observed, check_min_context=_shortest(mf) if self_check else None)
    if blend_frames:
        plan = _blended(obj, target, reader, plan, end, blend_frames)
    if bones is not None:  # only the named bones get keys, the fallback's too
        free_bones = [pb for pb in free_bones if pb.name in keyed_free]
    fallback_keys = [] if unmapped == "keep" else \
        _fallback_keys(reader, free_bones, window.times[-2:], plan.key_times, window.scene_fps, unmapped)
    # the moving parents' location is theirs to continue (the travel) or, In Place, to hold: not the
    # fallback's (damped, it drifted on)
    in_place = root_motion == "in_place"
    travelling, not_continued = _travelling_parents(obj, reader, moving_parents, end, replace_after, bones,
                                                    keyed_free)
    fallback_keys = [k for k in fallback_keys if not (k[1] == "location" and k[0].name in travelling)]
    fallback_keys += _travel_keys(obj, reader, travelling, window.times, plan.key_times, window.scene_fps,
                                  hold=in_place)
    notify_progress(0.7)
    clock.append(time.perf_counter())
    # write: everything is computed, now the file changes
    switched = []
    key_type = compat.PREDICTED_KEY_TYPE if mark else None
    if target.is_rigify:
        converted, switched, replaced = rigify.write(obj, target, plan.key_times, plan.bone_quaternions,
                                                     plan.root_location, end, key_type=key_type)
    else:
        reduction, replaced = _write_plan(obj, target, reader, plan, fallback_keys, end, replace_after, keyed,
                                          key_type, reduce)
        converted = []  # every bone keeps its rotation mode
    if mark:
        bpy.context.scene.timeline_markers.new("PVRED", frame=int(plan.key_times[0]))
    # found from names: kept as the sidebar's editable list (where the add-on is registered)
    if mapping is None and target.preset is not None and hasattr(obj, "pvred_mapping"):
        rig.store_mapping(obj, mf.skeleton, target.joint_names_to_bones(), target.preset)
    notify_progress(1.0)
    clock.append(time.perf_counter())
    timings = dict(zip(("read", "infer", "write"), np.diff(clock).tolist()))
    summary = _summary(mf, target, plan, frames, n_observed, converted,
                       [pb for pb in free_bones if pb.name not in travelling], unmapped, timings, switched)
    summary["keyed_bones"] = [target.rig.names[b] for b in keyed]
    summary["replaced_keys"] = replaced
    summary["never_keyed_bones"] = [target.rig.names[b] for b in never_keyed]
    if replaced:  # start at the current frame, or an observed range, over later keys: say what went
        summary["report"] += f"; replaced {replaced} F-curve keys after frame {end:g}"
    summary.update(root_motion=root_motion, blend=blend, marked=mark)
    if plan.check is not None:
        summary["self_check"] = {"cuts": plan.check.cuts, "network_weight": plan.check.weights_for(
            len(plan.check.weights))[:, 0].tolist(), "model_fps": plan.check.fps}
        summary["report"] += "; " + plan.check.summary(max(1, int(math.ceil(frames / step))))
    if never_keyed:
        shown = ", ".join(summary["never_keyed_bones"][:4]) + (", ..." if len(never_keyed) > 4 else "")
        summary["report"] += (f"; keyed {len(keyed)} of the {len(target.mapped)} bones: {len(never_keyed)} have no "
                              f"keys in the action and were left as they are ({shown})")
    elif len(keyed) < len(target.mapped):
        summary["report"] += f"; keyed {len(keyed)} of the {len(target.mapped)} bones (the others left alone)"
    if root_motion == "in_place" and target.root_bone in keyed:
        summary["report"] += "; root kept in place"
    if blend_frames:
        summary["report"] += f"; blended in over {blend:g} s"
    if reduce and not target.is_rigify:
        kept, written = reduction
        summary["reduced_keys"] = {"kept": kept, "of": written, "tolerance_degrees": reduce}
        summary["report"] += f"; kept {kept} of {written} rotation keys (within {reduce:g}\u00b0)"
    summary["moving_root_parents"] = moving_parents
    summary["travel_continued_on"] = [] if in_place else travelling
    root = target.rig.names[target.root_bone]
    if travelling and not in_place:
        summary["report"] += (f"; the travel of {', '.join(travelling)} above the root bone {root} continued "
                              f"straight on at its mean speed over the last second observed")
    if not_continued and not in_place:
        verb = "moves and is" if len(not_continued) == 1 else "move and are"
        summary["report"] += (f"; warning: {', '.join(not_continued)} above the root bone {root} {verb} not "
                              f"continued (not selected, or below another bone): the character's travel after "
                              f"the seam is not predicted")
    summary["overridden_bones"] = overridden
    if overridden:
        shown = ", ".join(overridden[:4]) + (", ..." if len(overridden) > 4 else "")
        summary["report"] += (f"; warning: constraints on {len(overridden)} mapped bones may override the new keys "
                              f"({shown})")
    if auto_reason is not None:
        summary["auto_reason"] = auto_reason
        summary["report"] += f"; Auto chose {mf.name}: {auto_reason}"
    return summary


MAX_FRAME = 1048574  # Blender's last frame (MAXFRAME)
# the most scene time one call predicts: two minutes is about 1.15 million keys on a 40-bone rig at
# 60 fps (Blender holds each in about 72 bytes); an hour at 25 fps took 1.6 GB in bpy 5.0 (measured)
MAX_SECONDS = 120.0
REDUCE_LOCATION = 1e-3  # the root's location tolerance when keys are reduced: 1 mm on a metre-scale rig


def _whole_number(value, what, lowest, highest=None, why=""):
    """value as an int in [lowest, highest], or PVREDError with one line naming `what` (and,
    after the bounds, `why`)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise PVREDError(f"{what} must be a whole number, got {value!r}")
    if not math.isfinite(value) or value != int(value):
        raise PVREDError(f"{what} must be a whole number, got {value!r}")
    if value < lowest or (highest is not None and value > highest):
        bound = f"at least {lowest}" if highest is None else f"between {lowest} and {highest}"
        raise PVREDError(f"{what} must be {bound}{why}, got {int(value)}")
    return int(value)


def _check_arguments(frames, key_every, start, unmapped, observed, progress, allow_partial=False):
    """(frames, key_every, observed) as whole numbers (observed may be None); PVREDError with one
    line for any bad argument."""
    longest = int(MAX_SECONDS * scene_fps(bpy.context.scene))
    frames = _whole_number(frames, "frames to predict", 1, longest,
                           f" ({MAX_SECONDS / 60:g} minutes at this scene's frame rate)")
    key_every = _whole_number(key_every, "key every", 1)
    if observed is not None:
        observed = _whole_number(observed, "observed frames", 2)
    if not isinstance(allow_partial, bool):
        raise PVREDError(f"allow_partial must be True or False, got {allow_partial!r}")
    if progress is not None and not callable(progress):
        raise PVREDError(f"progress must be a callable taking a fraction, got {progress!r}")
    if start not in ("end", "current"):
        raise PVREDError(f"start must be 'end' or 'current', got {start!r}")
    if unmapped not in fallback.MODES:
        raise PVREDError(f"unmapped bones must be one of {', '.join(fallback.MODES)}, got {unmapped!r}")
    return frames, key_every, observed


def _switch(value, name):
    """PVREDError with one line unless value is True or False (numpy's bools too)."""
    if not isinstance(value, (bool, np.bool_)):
        raise PVREDError(f"{name} must be True or False, got {value!r} ({type(value).__name__})")


def _check_options(obj, start, observe_range, root_motion, blend, mark, reduce=None, self_check=True):
    """(observe_range as two floats or None, blend in scene frames); PVREDError with one line."""
    if reduce is not None and (isinstance(reduce, bool) or not isinstance(reduce, (int, float, np.integer, np.floating))
                               or not math.isfinite(reduce) or not 0.0 < reduce <= 180.0):
        raise PVREDError(f"reduce must be a tolerance in degrees above 0 and at most 180, or None, got {reduce!r}")
    if root_motion not in planning.ROOT_MOTION:
        raise PVREDError(f"root_motion must be one of {', '.join(planning.ROOT_MOTION)}, got {root_motion!r}")
    _switch(mark, "mark")
    _switch(self_check, "self_check")
    if isinstance(blend, bool) or not isinstance(blend, (int, float)) or not math.isfinite(blend) or \
            not 0.0 <= blend <= MAX_SECONDS:
        raise PVREDError(f"blend must be a number of seconds from 0 to {MAX_SECONDS:g}, got {blend!r}")
    if observe_range is not None:
        try:
            if any(isinstance(x, (str, bytes, bool)) for x in observe_range):
                raise TypeError
            first, last = (float(x) for x in observe_range)
        except (TypeError, ValueError):
            raise PVREDError(f"observe_range must be two frame numbers (first, last), got {observe_range!r}") from None
        if not (math.isfinite(first) and math.isfinite(last) and first < last):
            raise PVREDError(f"observe_range must be two finite frames, the first before the last, "
                             f"got {observe_range!r}")
        if start != "end":
            raise PVREDError("give either observe_range or start='current': the prediction starts after the range's "
                             "last frame")
        observe_range = (first, last)
    return observe_range, blend * scene_fps(bpy.context.scene)


def _bones_to_key(obj, target, bones, blend_frames, reduce=None):
    """(the mapped rig bones (indices) that get keys, the named bones that follow no joint):
    all mapped bones, or the named ones. Named bones outside the mapping (a selection that
    includes fingers or IK targets) get keys only from the unmapped-bones fallback, if any."""
    if target.is_rigify and (bones is not None or blend_frames or reduce):
        raise PVREDError(f"{obj.name} is a Rigify rig: its controls are keyed together, so keying only some bones, "
                         f"blending and key reduction are not available on it")
    if bones is None:
        return list(target.mapped), []
    if isinstance(bones, str):
        raise PVREDError(f"bones must be a list of bone names, got {bones!r}")
    bones = list(dict.fromkeys(bones)) if isinstance(bones, (list, tuple, set, frozenset)) else None
    if bones is None or not all(isinstance(b, str) for b in bones):
        raise PVREDError("bones must be a list of bone names")
    if not bones:
        raise PVREDError("no bones selected: select the bones to key (Selected Only), or key all of them")
    missing = [b for b in bones if b not in obj.pose.bones]
    if missing:
        raise PVREDError(f"{obj.name} has no bone {', '.join(repr(b) for b in missing[:4])}")
    names = {target.rig.names[b]: b for b in target.mapped}
    keyed = sorted(names[b] for b in bones if b in names)
    if not keyed:
        raise PVREDError(f"none of the {len(bones)} bones given follows a model joint: select some of the "
                         f"{len(names)} mapped bones (e.g. {', '.join(list(names)[:3])}), or key all of them")
    return keyed, [b for b in bones if b not in names]


def _never_keyed(obj, target, bones):
    """The mapped bones (indices, of `bones`) with no transform curve in the action: a pose the
    animator never keyed is left as it is (the network still reads it), not given keys of its own."""
    reader = anim.ChannelReader(obj)
    paths = (*anim.ROTATION_PATHS.values(), ("rotation_euler", 3), ("location", 3))  # any mode's curves
    return [b for b in bones if not any(reader.is_animated(obj.pose.bones[target.rig.names[b]], prop, size)
                                        for prop, size in paths)]


def _blended(obj, target, reader, plan, end, blend_frames):
    """The plan's keys blended from the old motion (planning.blend_from_old): the bones'
    rotations from what their curves play at the key times now (the keys being replaced, else the
    held pose), the root's location from its old keys where it has some after `end`, else from
    the plan's own (its travel continued already: easing from the held location stopped the
    character dead at the seam, then made it lurch to catch up). Easing the rotations from their
    last velocity instead was measured and rejected (experiments/blend_half_life.py)."""
    pose_bones = [obj.pose.bones[target.rig.names[b]] for b in target.mapped]
    old_q = anim.sample_bone_rotations(reader, pose_bones, plan.key_times)
    root = _root_bone(obj, target)
    root_keys = reader.keyed_range(root, [("location", 3)])
    replacing = root_keys is not None and root_keys[1] > end + 1e-6
    old_loc = anim.sample_location(reader, root, plan.key_times) if replacing else plan.root_location
    q, location = planning.blend_from_old(plan.key_times, end, blend_frames, old_q, plan.bone_quaternions,
                                           old_loc, plan.root_location)
    return dataclasses.replace(plan, bone_quaternions=q, root_location=location)


def _keyed_range(obj, target):
    """(first, last) key frame of the mapped bones' own rotation and location curves (a Rigify
    rig: of the whole action): a stale curve, an object key or another bone's late key neither
    starts the prediction late nor makes it observe a frozen pose."""
    if target.is_rigify:
        return tuple(obj.animation_data.action.curve_frame_range)
    reader = anim.ChannelReader(obj)
    bones = [obj.pose.bones[target.rig.names[b]] for b in target.mapped]
    prefixes = {pb.path_from_id("location").rsplit(".", 1)[0]: pb.name for pb in bones}  # 'pose.bones["x"]'
    for (path, _), fc in reader.curves.items():
        owner = prefixes.get(path.rsplit(".", 1)[0]) if "." in path else None
        if owner is None or not len(fc.keyframe_points):
            continue
        co = np.empty(2 * len(fc.keyframe_points), dtype=np.float32)
        fc.keyframe_points.foreach_get("co", co)
        # an infinite frame is stored clamped to 3.4e38: beyond Blender's last frame counts as not finite
        if not np.all(np.isfinite(co)) or np.abs(co[0::2]).max() > MAX_FRAME:
            raise PVREDError(f"bone {owner}: a key of its {path.rsplit('.', 1)[1]} curve sits at a frame or has a "
                             f"value that is not a finite number: fix or delete that key first")
    ranges = [reader.keyed_range(pb, [anim.rotation_property(pb), ("location", 3)]) for pb in bones]
    ranges = [r for r in ranges if r is not None]
    if not ranges:
        raise PVREDError(f"{obj.name}: none of the {len(target.mapped)} mapped bones has keys to extend")
    first, last = min(r[0] for r in ranges), max(r[1] for r in ranges)
    if not (math.isfinite(first) and math.isfinite(last)):
        raise PVREDError(f"{obj.name}: a mapped bone has a key at a frame that is not a finite number")
    return first, last


def _shortest(mf):
    """The fewest observed model frames the model takes."""
    return int(mf.meta.get("observed_min", MIN_OBSERVED))


def _observation_end(obj, target, mf, observed, start, step, observe_range=None):
    """(the scene frame of the last observed frame, the number of observed model frames, the
    number of model frames the action holds up to that frame).

    observed (None: the model's training length) is the most the call observes; an action that
    holds less is observed whole, down to the model's shortest length (its file's observed_min,
    else MIN_OBSERVED), below which the call is refused. The action's extent is that of the
    mapped bones' keys."""
    longest = int(mf.meta["observed_length"]) if observed is None else observed
    shortest = min(longest, _shortest(mf))
    first_key, last_key = _keyed_range(obj, target)
    end = float(last_key) if start == "end" else float(bpy.context.scene.frame_current)
    if observe_range is not None:  # only the range's keys are observed
        if observe_range[1] > last_key + 1e-6:
            raise PVREDError(f"{obj.name}: the observed range ends at frame {observe_range[1]:g}, after the mapped "
                             f"bones' last key ({last_key:g}): end it at or before that frame")
        first_key, end = max(first_key, observe_range[0]), observe_range[1]
    available = int(math.floor((end - first_key) / step + 1e-6)) + 1
    if available < shortest:
        fps = mf.meta["fps"]
        raise PVREDError(f"{obj.name}: the model needs at least {shortest} observed frames at {fps:g} fps "
                         f"({shortest / fps:.1f} s, {step * (shortest - 1) + 1:.0f} scene frames up to frame {end:g}), "
                         f"the action starts at frame {first_key:g}")
    return end, min(longest, available), available


# constraints that set a bone's rotation (or its whole transform) from something else
OVERRIDING_CONSTRAINTS = {"COPY_ROTATION", "COPY_TRANSFORMS", "DAMPED_TRACK", "TRACK_TO", "LOCKED_TRACK",
                          "CHILD_OF", "ARMATURE", "ACTION", "IK", "SPLINE_IK", "STRETCH_TO", "TRANSFORM",
                          "PIVOT", "FOLLOW_PATH", "CLAMP_TO", "SHRINKWRAP"}


def _overridden_bones(obj, target):
    """Mapped bones whose shown pose is not their keys: a driver on a rotation or location channel
    refuses the call (new keys would never show); the names of bones with active constraints
    that set their rotation are returned, for a warning in the report."""
    names = [target.rig.names[b] for b in target.mapped]
    drivers = obj.animation_data.drivers if obj.animation_data is not None else []
    paths = {}
    for name in names:
        pb = obj.pose.bones[name]
        for prop in ("rotation_quaternion", "rotation_euler", "rotation_axis_angle", "location"):
            paths[pb.path_from_id(prop)] = name
    driven_bones = sorted({paths[d.data_path] for d in drivers if d.data_path in paths and not d.mute})
    if driven_bones:
        raise PVREDError(f"{obj.name}: drivers set the rotation or location of mapped bones "
                         f"({', '.join(driven_bones[:4])}), so new keys would not show: remove the drivers or map "
                         f"other bones")
    def active(c):
        return c.type in OVERRIDING_CONSTRAINTS and not c.mute and c.influence > 0

    overridden = {n for n in names if any(active(c) for c in obj.pose.bones[n].constraints)}
    for pb in obj.pose.bones:  # an IK constraint turns its bone and chain_count - 1 bones above (0: all)
        for c in pb.constraints:
            if c.type == "IK" and active(c):
                chain = [pb] + list(pb.parent_recursive)
                overridden.update(b.name for b in (chain[:c.chain_count] if c.chain_count else chain))
    return [n for n in names if n in overridden]


def _moving_root_parents(obj, target, reader, times):
    """Bones above the mapped root whose location differs between the first and last frames read
    (a parent that only turns, or comes back, is not named): the network reads and writes the root
    bone's own travel, so such a parent's is continued by itself (_travel_keys; the trial's CC_Base
    files with an RL_BoneRoot carrying the walk stopped dead at the seam before)."""
    root = _root_bone(obj, target)
    ends = np.array([times[0], times[-1]])
    return [pb.name for pb in root.parent_recursive
            if np.abs(np.diff(anim.sample_location(reader, pb, ends), axis=0)).max() > 1e-6]


TRAVEL_SECONDS = 1.0  # the moving parents' velocity: their mean over the last second observed


def _travelling_parents(obj, reader, moving, end, replace_after, bones, selected_free):
    """(the moving parents of the root (names) whose travel the call continues, those it cannot):
    a top-level bone, selected where Selected Only is on, and with no location keys of its own
    after `end` that stay (those play on); one below another bone (whose pose turns its axes), or
    not selected, is not continued."""
    travelling, not_continued = [], []
    for name in moving:
        pb = obj.pose.bones[name]
        keys = reader.keyed_range(pb, [("location", 3)])
        if replace_after is None and keys is not None and keys[1] > end + 1e-6:
            continue  # its own later keys carry it on
        if pb.parent is None and (bones is None or name in selected_free):
            travelling.append(name)
        else:
            not_continued.append(name)
    return travelling, not_continued


def _travel_keys(obj, reader, names, times, new_times, fps, hold=False):
    """[(pose bone, "location", values at new_times)]: each named parent of the root bone carried
    on straight at its mean ground velocity over the last TRAVEL_SECONDS observed (or what was
    observed), its height held (rootmotion.straight_on); hold: kept where it is (In Place). Its
    parents above it stay still (_travelling_parents keeps top-level bones only)."""
    times = np.asarray(times, dtype=np.float64)
    recent = times[times >= times[-1] - TRAVEL_SECONDS * fps - 1e-6]
    out = []
    for name in names:
        pb = obj.pose.bones[name]
        observed = anim.sample_location(reader, pb, recent)
        if hold:
            out.append((pb, "location", np.repeat(observed[-1:], len(new_times), axis=0)))
            continue
        # a top-level bone's location is in its rest axes, or the armature's (use_local_location off)
        axes = pb.bone.matrix_local.to_3x3() if pb.bone.use_local_location else mathutils.Matrix.Identity(3)
        to_world = np.array(obj.matrix_world.to_3x3() @ axes)
        out.append((pb, "location", rootmotion.straight_on(recent, observed, new_times, to_world)))
    return out


def _animated_free_bones(obj, target, reader):
    """Pose bones outside the mapping that have curves of their own."""
    mapped_names = {target.rig.names[b] for b in target.mapped}
    return [pb for pb in obj.pose.bones if pb.name not in mapped_names
            and any(reader.is_animated(pb, prop, size) for prop, size in _channels(pb))]


def _write_plan(obj, target, reader, plan, fallback_keys, end, replace_after=None, keyed=None, key_type=None,
                reduce=None):
    """Key the plan on the `keyed` mapped bones (all by default), each in its own rotation mode;
    every channel keyed holds what it showed up to `end` (anim.write_keys' hold_at); with
    `reduce`, only the keys each bone needs (anim.reduce_keys). Returns (rotation keys kept,
    rotation keys written) of the reduction ((0, 0) without it) and the number of old keys replaced."""
    curves = anim.curve_index(obj)
    keyed = set(target.mapped if keyed is None else keyed)
    kept = written = replaced = 0
    for i, b in enumerate(target.mapped):
        if b not in keyed:
            continue
        pb = obj.pose.bones[target.rig.names[b]]
        prop, size = anim.rotation_property(pb)
        previous = [reader.channel(pb, prop, k, [end])[0] for k in range(size)]
        prop, values = anim.rotation_values(pb, plan.bone_quaternions[:, i], previous)
        replaced += anim.write_keys(obj, pb, prop, plan.key_times, values, replace_after, None, curves, hold_at=end,
                                    key_type=key_type)
        if reduce:
            kept += anim.reduce_keys(obj, pb, prop, plan.key_times, values, reduce, curves, key_type)
            written += len(plan.key_times)
    if target.root_bone in keyed:
        replaced += anim.write_keys(obj, _root_bone(obj, target), "location", plan.key_times, plan.root_location,
                                    replace_after, None, curves, hold_at=end, key_type=key_type)
        if reduce:
            anim.reduce_keys(obj, _root_bone(obj, target), "location", plan.key_times, plan.root_location,
                             REDUCE_LOCATION, curves, key_type)
    for pose_bone, prop, values in fallback_keys:
        replaced += anim.write_keys(obj, pose_bone, prop, plan.key_times, values, replace_after, None, curves,
                                    hold_at=end, key_type=key_type)
    return (kept, written), replaced


def _summary(mf, target, plan, frames, n_observed, converted, free_bones, unmapped, timings, switched=()):
    """The dict extend_motion returns, with the operator's one-line report. converted: the bones
    turned to quaternions (on a driven rig: the controls keyed); switched: limbs put into FK."""
    skel = target.skeleton
    seconds = frames / scene_fps(bpy.context.scene)
    n_bones = len(target.mapped)
    missing = [skel.joint_names[j] for j, b in enumerate(target.joint_bones) if b is None]
    observed_seconds = n_observed / mf.meta["fps"]
    report = (f"Extended {n_bones} bones by {frames} frames ({seconds:.1f} s) with PVRED {mf.name} ({target.source}) "
              f"from {observed_seconds:.1f} s observed")
    if target.is_rigify:
        report += f"; keyed {len(converted)} controls"
    if switched:
        report += f"; switched the {', '.join(switched)} from IK to FK at frame {plan.key_times[0]:g}"
    if missing:
        report += f"; {len(missing)} model joints have no bone"
    if free_bones:
        what = {"keep": "left alone", "hold": "held", "damped": "continued (damped)"}[unmapped]
        shown = ", ".join(pb.name for pb in free_bones[:4]) + (", ..." if len(free_bones) > 4 else "")
        report += f"; {len(free_bones)} animated bones outside the mapping {what}: {shown}"
    return {
        "bones": n_bones, "frames": frames, "seconds": seconds, "model": mf.name,
        "first_frame": float(plan.key_times[0]), "last_frame": float(plan.key_times[-1]),
        "keyed_frames": len(plan.key_times), "observed": n_observed, "observed_seconds": observed_seconds,
        "unmapped_joints": missing,
        "converted_to_quaternion": [] if target.is_rigify else converted,
        "controls": converted if target.is_rigify else [], "switched_to_fk": list(switched),
        "mapping": target.joint_names_to_bones(),
        "mapping_source": target.source, "unmapped_bones": [pb.name for pb in free_bones],
        "unmapped_mode": unmapped, "timings": timings, "report": report,
    }


def _fallback_keys(reader, pose_bones, observed_times, new_times, fps, mode):
    """[(pose bone, property, values at new_times)] continuing each animated channel of the bones."""
    out = []
    for pb in pose_bones:
        for prop, size in _channels(pb):
            if not reader.is_animated(pb, prop, size):
                continue
            values = np.stack([reader.channel(pb, prop, i, observed_times) for i in range(size)], -1)
            if not np.all(np.isfinite(values)):
                raise PVREDError(f"bone {pb.name}: its {prop} curves give NaN or infinite values")
            out.append((pb, prop, fallback.extrapolate(observed_times / fps, values, new_times / fps, mode,
                                                       unit_quaternion=prop == "rotation_quaternion")))
    return out


def _channels(pose_bone):
    """The animatable transform channels of a pose bone: its rotation (own mode), location, scale."""
    return (anim.rotation_property(pose_bone), ("location", 3), ("scale", 3))


def _write_quaternions(obj, target, frames, q, root_location, replace_after=None, replace_range=None):
    """Quaternion keys (frames, mapped bones in index order, 4) and location keys on the root's bone."""
    curves = anim.curve_index(obj)
    for i, b in enumerate(target.mapped):
        pb = obj.pose.bones[target.rig.names[b]]
        anim.write_keys(obj, pb, "rotation_quaternion", frames, q[:, i], replace_after, replace_range, curves)
    anim.write_keys(obj, _root_bone(obj, target), "location", frames, root_location, replace_after, replace_range,
                    curves)
