"""The Python API of the extension; the operators and batch mode call these functions.

    import bpy, pvred_blender.api as p
    p.extend_motion(bpy.data.objects["Armature"], 25)           # 25 scene frames, bundled h36m model
    p.extend_motion(obj, 100, model="cmu", start="current", key_every=2)

Bad input raises PVREDError (a ValueError) with one line, before anything in the file changes.
"""
import math
import os
import time

import bpy
import numpy as np

from . import anim, compat, rig
from .core import fallback, rootmotion, rotations, timing
from .core import mapping as mapping_core
from .core.engine import Engine
from .core.errors import PVREDError
from .core.modelfile import ModelFile, load_model

MODELS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "models")
BUNDLED = ("h36m", "cmu")
_cache = {}


def bundled_models():
    """Names of the models shipped in pvred_blender/models."""
    return [n for n in BUNDLED if os.path.isfile(os.path.join(MODELS_DIR, n + ".npz"))]


def get_model(model="h36m"):
    """A ModelFile from a bundled name, a path, or a ModelFile (loaded once and cached)."""
    if isinstance(model, ModelFile):
        return model
    path = os.path.join(MODELS_DIR, model + ".npz") if model in BUNDLED else bpy.path.abspath(str(model))
    if model in BUNDLED and not os.path.isfile(path):
        raise PVREDError(f"the bundled {model} model is not installed ({path})")
    key = (path, os.path.getmtime(path) if os.path.isfile(path) else None)
    if key not in _cache:
        _cache[key] = load_model(path)
    return _cache[key]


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
    """An armature object matching the model's skeleton (rest pose from its offsets)."""
    return rig.create_armature(get_model(model), name)


def detect_mapping(obj, model="h36m", preset=None):
    """Store a model joint -> bone list on the armature (the sidebar's list; Extend Motion uses it).
    preset: None (the best match by bone names) or a preset name. Checked before it is stored."""
    _check_object(obj, need_action=False)
    skel = get_model(model).skeleton
    if preset is None:
        preset, found = mapping_core.detect(skel, [b.name for b in obj.data.bones])
    else:
        found = mapping_core.preset_mapping(skel, preset, [b.name for b in obj.data.bones])
    target = mapping_core.build(skel, rig.rig_rest(obj), found)
    rig.store_mapping(obj, skel, found, preset)
    n = len(target.bone_joint)
    return {"preset": preset, "mapping": found,
            "report": f"{obj.name}: preset {preset} maps {n} of the {skel.name} model's {skel.n_joints} joints"}


def _check_object(obj, need_action=True):
    if obj is None:
        raise PVREDError("no active object: select an armature")
    if obj.type != "ARMATURE":
        raise PVREDError(f"{obj.name} is not an armature")
    if need_action:
        ad = obj.animation_data
        if ad is None or ad.action is None:
            raise PVREDError(f"{obj.name} has no action to extend")
        if not compat.is_editable(ad.action):
            where = ad.action.library.filepath if ad.action.library is not None else "a missing library"
            raise PVREDError(f"action {ad.action.name} is linked from {where}: make it local first")


def _read_window(obj, target, times):
    """At scene-frame times: joint exp maps (T, J, 3) with joint 0 the absolute orientation, the
    chain bones' own quaternions (T, N, 4), root positions and orientations, and the channel reader."""
    reader = anim.ChannelReader(obj)
    q = _sample_bones(reader, obj, target, target.chain, times)
    e = target.to_model(q)
    loc = anim.sample_location(reader, _root_bone(obj, target), times)
    pos = target.root_position(loc)
    G = rotations.expmap_to_rotmat(e[:, 0])
    return e, q, pos, G, reader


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
    _check_object(obj)
    target = rig.retarget_for(obj, mf.skeleton, mapping)
    step = timing.model_step(scene_fps(bpy.context.scene), mf.meta["fps"])
    times = frame_start + step * np.arange(int(math.floor((frame_end - frame_start) / step + 1e-9)) + 1)
    return _clip_from_times(obj, target, times, step)[0]


def _clip_from_times(obj, target, times, step):
    """_read_window's arrays with the dataset clip (T, columns) in front (the reader last)."""
    skel = target.skeleton
    e, q, pos, G, reader = _read_window(obj, target, times)
    initial = None
    if skel.root_rotation == "increment":
        root = _root_bone(obj, target)
        first = reader.keyed_range(root, [("location", 3), anim.rotation_property(root)])
        if first is not None and times[0] - step >= first[0] - 1e-6:
            _, _, p0, G0, _ = _read_window(obj, target, np.array([times[0] - step]))
            initial = (p0[0], G0[0])
    clip = np.zeros((len(times), skel.n_columns))
    clip[:, 3:] = e.reshape(len(times), -1)
    clip[:, :6] = rootmotion.relative_root(pos, G, skel, initial)
    return clip, e, q, pos, G, reader


def keyframe_clip(obj, clip, model, start_frame=1, mapping=None):
    """Key a dataset clip (frames x the dataset's columns, at the model's fps) onto an armature:
    quaternion keys on every mapped bone, location keys on the root's bone. mapping as in
    extend_motion. Returns the last keyed scene frame."""
    mf = get_model(model)
    _check_object(obj, need_action=False)
    skel = mf.skeleton
    clip = np.asarray(clip, dtype=np.float64)
    if clip.ndim != 2 or clip.shape[1] != skel.n_columns:
        raise PVREDError(f"clip has shape {clip.shape}, expected (frames, {skel.n_columns}) for the {skel.name} skeleton")
    if not np.all(np.isfinite(clip)):
        raise PVREDError("clip contains NaN or infinite values")
    target = rig.retarget_for(obj, skel, mapping)
    step = timing.model_step(scene_fps(bpy.context.scene), mf.meta["fps"])
    frames = start_frame + step * np.arange(len(clip))
    pos, G = rootmotion.absolute_root(clip[:, :6], skel)
    e = clip[:, 3:].reshape(len(clip), skel.n_joints, 3).copy()
    e[:, 0] = rotations.rotmat_to_expmap(G)
    q = target.from_model(e, _sample_bones(anim.ChannelReader(obj), obj, target, target.between, frames))
    compat.ensure_action(obj, f"{obj.name}Action")
    mapped = target.mapped
    for b in mapped:
        obj.pose.bones[target.rig.names[b]].rotation_mode = "QUATERNION"
    q = rotations.quat_continuity(q[:, mapped], axis=0)
    _write_quaternions(obj, target, frames, q, target.root_location(pos), replace_range=(frames[0], frames[-1]))
    return float(frames[-1])


def extend_motion(obj, frames, model="h36m", observed=None, start="end", key_every=1, progress=None,
                  mapping=None, unmapped="keep"):
    """Predict `frames` scene frames after the action's last key (start="end") or after the current
    frame (start="current", replacing later keys of the bones it keys) and key them as quaternions.

    observed: model frames of context (default: the model's training length, 50 = 2 s).
    key_every: key every Nth scene frame. progress: optional callable(fraction).
    mapping: which bone follows which model joint: None (the armature's stored bone list, else the
    preset that matches its bone names), a preset name ("dataset", "cmu_bvh", "mixamo") or a
    {joint: bone} dict. unmapped: what animated bones outside the mapping do: "keep" (left alone),
    "hold" (keyed at their last value) or "damped" (damped constant velocity).
    Returns a summary dict; summary["report"] is the line the operator shows.
    """
    report = progress or (lambda f: None)
    _check_object(obj)
    try:
        frames = int(frames)
    except (TypeError, ValueError):
        raise PVREDError(f"frames to predict must be a whole number, got {frames!r}") from None
    if frames <= 0:
        raise PVREDError(f"frames to predict must be at least 1, got {frames}")
    if int(key_every) < 1:
        raise PVREDError(f"key every must be at least 1, got {key_every}")
    if start not in ("end", "current"):
        raise PVREDError(f"start must be 'end' or 'current', got {start!r}")
    if unmapped not in fallback.MODES:
        raise PVREDError(f"unmapped bones must be one of {', '.join(fallback.MODES)}, got {unmapped!r}")
    mf = get_model(model)
    engine = get_engine(mf)
    skel = mf.skeleton
    target = rig.retarget_for(obj, skel, mapping)
    scene = bpy.context.scene
    fps = scene_fps(scene)
    step = timing.model_step(fps, mf.meta["fps"])
    n_obs = int(observed or mf.meta["observed_length"])
    if n_obs < 2:
        raise PVREDError(f"observed frames must be at least 2, got {n_obs}")
    action = obj.animation_data.action
    first_key, last_key = action.curve_frame_range
    end = float(last_key) if start == "end" else float(scene.frame_current)
    needed = step * (n_obs - 1)
    if end - needed < first_key - 1e-6:
        raise PVREDError(f"{obj.name}: the model needs {n_obs} observed frames at {mf.meta['fps']} fps "
                         f"({needed + 1:.0f} scene frames up to frame {end:g}), the action starts at frame {first_key:g}")
    report(0.05)
    t0 = time.perf_counter()
    times = timing.window_times(end, n_obs, step)
    clip, obs_e, obs_q, obs_pos, obs_G, reader = _clip_from_times(obj, target, times, step)
    report(0.2)
    t1 = time.perf_counter()
    n_model = int(math.ceil(frames / step)) + 1
    pred = engine.predict_clip(clip, n_model)
    report(0.7)
    t2 = time.perf_counter()
    if skel.root_rotation == "increment":
        _, pred_G = rootmotion.absolute_root(pred[:, :6], skel, (obs_pos[-1], obs_G[-1]))
    else:
        pred_G = rotations.expmap_to_rotmat(pred[:, 3:6])
    pred_pos = rootmotion.continue_root(obs_pos, obs_G, pred_G, window=int(mf.meta["fps"]))
    pred_e = pred[:, 3:].reshape(n_model, skel.n_joints, 3).copy()
    pred_e[:, 0] = rotations.rotmat_to_expmap(pred_G)
    # the model's time grid starts at the last observed frame
    src_t = end + step * np.arange(n_model + 1)
    all_e = np.concatenate([obs_e[-1:], pred_e])
    # bones between mapped ones move as they will be keyed: their own curves, or their fallback
    # (from the same last two observed frames as their keys)
    if unmapped == "keep":
        other = _sample_bones(reader, obj, target, target.between, src_t)
    else:
        other = np.tile([1.0, 0.0, 0.0, 0.0], (len(src_t), len(target.rig.names), 1))
        for b in target.between:
            other[:, b] = fallback.extrapolate(times[-2:] / fps, obs_q[-2:, b], src_t / fps, unmapped, unit_quaternion=True)
    mapped = target.mapped
    all_q = target.from_model(all_e, other)[:, mapped]
    all_pos = np.concatenate([obs_pos[-1:], pred_pos])
    first_new = math.floor(end) + 1
    dst_t = np.arange(first_new, first_new + frames, int(key_every), dtype=np.float64)
    q_new = timing.resample_quaternions(src_t, all_q, dst_t)
    pos_new = timing.resample_linear(src_t, all_pos, dst_t)
    # the new keys continue in the hemisphere of each bone's own last observed quaternion
    flip = np.sum(q_new[0] * obs_q[-1, mapped], axis=-1) < 0
    q_keys = np.where(flip[None, :, None], -q_new, q_new)
    names = target.rig.names
    mapped_names = {names[b] for b in mapped}
    free = [pb for pb in obj.pose.bones if pb.name not in mapped_names]
    animated_free = [pb for pb in free if any(reader.is_animated(pb, prop, size) for prop, size in _channels(pb))]
    fallback_keys = _fallback_keys(reader, animated_free, times[-2:], dst_t, fps, unmapped) if unmapped != "keep" else []
    # everything is computed: now change the file
    converted = []
    for b in mapped:
        pb = obj.pose.bones[names[b]]
        if anim.convert_to_quaternion(obj, reader, pb):
            converted.append(pb.name)
    replace_after = end if start == "current" else None
    _write_quaternions(obj, target, dst_t, q_keys, target.root_location(pos_new), replace_after=replace_after)
    curves = anim.curve_index(obj)
    for pb, prop, values in fallback_keys:
        anim.write_keys(obj, pb, prop, dst_t, values, replace_after, None, curves)
    report(1.0)
    t3 = time.perf_counter()
    seconds = frames / fps
    n_bones = len(mapped)
    missing = [skel.joint_names[j] for j, b in enumerate(target.joint_bones) if b is None]
    summary = {
        "bones": n_bones, "frames": frames, "seconds": seconds, "model": mf.name,
        "first_frame": float(dst_t[0]), "last_frame": float(dst_t[-1]), "keyed_frames": len(dst_t),
        "observed": n_obs, "unmapped_joints": missing, "converted_to_quaternion": converted,
        "mapping": {skel.joint_names[j]: names[b] for j, b in enumerate(target.joint_bones) if b is not None},
        "mapping_source": target.source, "unmapped_bones": [pb.name for pb in animated_free],
        "unmapped_mode": unmapped, "timings": {"read": t1 - t0, "infer": t2 - t1, "write": t3 - t2},
        "report": f"Extended {n_bones} bones by {frames} frames ({seconds:.1f} s) with PVRED {mf.name} ({target.source})",
    }
    if missing:
        summary["report"] += f"; {len(missing)} model joints have no bone"
    if animated_free:
        what = {"keep": "left alone", "hold": "held", "damped": "continued (damped)"}[unmapped]
        shown = ", ".join(pb.name for pb in animated_free[:4]) + (", ..." if len(animated_free) > 4 else "")
        summary["report"] += f"; {len(animated_free)} animated bones outside the mapping {what}: {shown}"
    return summary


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
    anim.write_keys(obj, _root_bone(obj, target), "location", frames, root_location, replace_after, replace_range, curves)
