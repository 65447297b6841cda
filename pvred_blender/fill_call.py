"""One Fill Gap call (api.fill_gap), part by part as Extend Motion's: what it works with, found and
checked before anything is read (FillCall, prepare); the motion on both sides of the gap read at
the in-between model's rate (read); the fill (core/inbetween.py) as the rig's keys (plan); the
keys written strictly inside the gap (write, the only part that changes the file)."""
import dataclasses
import math

import bpy
import numpy as np

from . import anim, compat, extension_call, gapkeys, reading, registry, rigify, scene_checks, writing
from .core import inbetween, rotations, timing
from .core.errors import PVREDError
from .core.modelfile import research_only
from .core.options import MAX_GAP_SECONDS, gap_too_long
from .report import MODEL_NAMES
from .writing import REDUCE_LOCATION


@dataclasses.dataclass
class FillCall:
    obj: object
    first: float
    last: float
    options: object
    fps: float
    model_file: object
    gap_model: object         # the in-between network, or None (the Hermite fill)
    target: object
    auto_reason: object
    keyed: list               # mapped rig bones (indices) that get keys
    root_keyed: bool          # the root bone's location is animated: it gets keys too
    step: float               # scene frames per in-between model frame
    context: int
    key_times: np.ndarray


def prepare(obj, first, last, o, scene):
    """The FillCall: model, mapping, bones to key, the gap's checks and its key times."""
    mf, target, auto_reason = extension_call.model_and_target(obj, o)
    gap_model = None if o.method == "hermite" else _gap_model(o.gap_model, mf)
    keyed, _ = scene_checks.bones_to_key(obj, target, o.bones, reduce=o.reduce)
    never = [] if target.is_rigify else scene_checks.never_keyed(obj, target, keyed)
    keyed = [b for b in keyed if b not in never]
    if not keyed:
        raise PVREDError(f"{obj.name}: none of the mapped bones is animated: there is no motion to fill between")
    first_key, last_key = reading.keyed_range(obj, target, doing="fill")
    if first_key > first + 1e-6:
        raise PVREDError(f"{obj.name}: no keys at or before frame {first:g} (the mapped bones' keys start at "
                         f"{first_key:g}): a gap needs motion on both sides")
    if last_key < last - 1e-6:
        raise PVREDError(f"{obj.name}: no keys at or after frame {last:g} (the mapped bones' keys end at "
                         f"{last_key:g}): use Extend Motion to continue past the last key")
    fps = reading.scene_fps(scene)
    gap_fps = gap_model.fps if gap_model is not None else float(mf.meta["fps"])
    step = timing.model_step(fps, gap_fps)
    context = gap_model.context if gap_model is not None else inbetween.HERMITE_CONTEXT
    inside = np.arange(math.floor(first + 1e-6) + 1, math.ceil(last - 1e-6), dtype=np.float64)
    # every Nth frame, and always the last one: the gap's end then follows its last key at once (a
    # Rigify limb switched to FK for the gap shows its solved pose up to there)
    key_times = np.unique(np.concatenate([inside[::o.key_every], inside[-1:]]))
    root_keyed = target.is_rigify or (target.root_bone in keyed and anim.ChannelReader(obj).is_animated(
        reading.root_bone(obj, target), "location", 3))
    return FillCall(obj, first, last, o, fps, mf, gap_model, target, auto_reason, keyed, root_keyed, step, context,
                    key_times)


def _gap_model(given, model_file):
    """The in-between network: the one given (a path or a GapModel), checked against the model's
    skeleton, else the bundled one of that skeleton (None where there is none)."""
    if given is None:
        return registry.gap_model_for(model_file)
    gap = given if isinstance(given, inbetween.GapModel) else inbetween.load_gap_model(bpy.path.abspath(str(given)))
    skel = model_file.skeleton
    if not registry.same_joints(gap.skeleton, skel):
        raise PVREDError(f"the in-between model {gap.name} is for the {gap.skeleton.name} skeleton, the model "
                         f"{model_file.name} for {skel.name}: give one of the same skeleton")
    return gap


def read(call, scene, progress=None):
    """(the GapEnds, the channel reader)."""
    c, s = call.context, call.step
    both = np.concatenate(inbetween.end_times(call.first, call.last, s, c))
    # one window, one world frame for both sides (increment skeletons rebuild the root from its steps)
    window, reader = reading.read_window(call.obj, call.target, both, s, scene, progress=progress)
    q = rotations.quat_continuity(rotations.expmap_to_quat(window.joint_expmaps), axis=0)
    p = window.root_positions
    span = (call.last - call.first) / s
    return inbetween.GapEnds(q[:c], p[:c], q[c:], p[c:], span, call.fps / s), reader


def plan(call, ends, reader):
    """(the mapped bones' quaternions (F, mapped, 4), the root bone's location (F, 3)) at key_times."""
    obj, target = call.obj, call.target
    s = (call.key_times - call.first) / (call.last - call.first)
    q, p = inbetween.fill(ends, target.skeleton, s, call.gap_model)
    between = reading.sample_bones(reader, obj, target, target.between, call.key_times)
    bones = target.from_model(rotations.quat_to_expmap(q), between)[:, target.mapped]
    if not target.is_rigify:
        bones = _in_the_keys_hemispheres(bones, _channel_ends(obj, target, reader, call.first, call.last))
    return bones, target.root_location(p)


def _channel_ends(obj, target, reader, first, last):
    """(2, mapped, 4): each mapped bone's rotation as its channel holds it at first and last, in
    the channel's own sign (a quaternion channel's components; other modes as quaternions)."""
    ends = reading.sample_bones(reader, obj, target, target.mapped, [first, last])[:, target.mapped]
    for i, b in enumerate(target.mapped):
        pb = obj.pose.bones[target.rig.names[b]]
        if pb.rotation_mode == "QUATERNION":
            ends[:, i] = np.array([reader.channel(pb, "rotation_quaternion", k, [first, last]) for k in range(4)]).T
    return ends


def _in_the_keys_hemispheres(bones, ends):
    """The fill's quaternions (F, mapped, 4) continuing each bone's channel at the gap's start
    (ends[0]); where its channel at the end (ends[1]) is in the other hemisphere (the components
    Blender interpolates change sign across the gap), the second half flips to meet it."""
    bones = rotations.quat_continuity(np.concatenate([ends[:1], bones]), axis=0)[1:]
    flip = np.sum(bones[-1] * ends[1], axis=-1) < 0
    bones[len(bones) // 2:, flip] *= -1.0
    return bones


def write(call, bones, location, reader, where, progress=None):
    """Key the fill; returns the number of frames inside the gap whose old keys were removed."""
    obj, target, o = call.obj, call.target, call.options
    key_type = compat.PREDICTED_KEY_TYPE if o.mark else None
    if target.is_rigify:
        return len(rigify.write_gap(obj, target, call.key_times, bones, location, call.first, call.last, where,
                                    key_type, progress)[2])
    curves = anim.curve_index(obj)
    removed = set()
    for i, pb in writing.keyed_bones(obj, target, call.keyed, progress):
        prop, values = writing.rotation_keys(pb, bones[:, i], reader, call.first)
        removed |= gapkeys.write_gap_keys(obj, pb, prop, call.first, call.last, call.key_times, values, curves,
                                          key_type)
        if o.reduce:
            anim.reduce_keys(obj, pb, prop, call.key_times, values, o.reduce, curves, key_type,
                             within=(call.first, call.last))
    if call.root_keyed:
        root = reading.root_bone(obj, target)
        removed |= gapkeys.write_gap_keys(obj, root, "location", call.first, call.last, call.key_times, location,
                                          curves, key_type)
        if o.reduce:
            anim.reduce_keys(obj, root, "location", call.key_times, location, REDUCE_LOCATION, curves, key_type,
                             within=(call.first, call.last))
    return len(removed)


def summary_of(call, removed, timings):
    """The dict fill_gap returns; "report" is the operator's line, "status" its short form.
    removed: the frames inside the gap whose old keys were replaced."""
    n = len(call.keyed)
    seconds = (call.last - call.first) / call.fps
    skeleton = MODEL_NAMES.get(call.target.skeleton.name, call.target.skeleton.name)
    how = f"the {skeleton} in-between network" if call.gap_model is not None else \
        "a curve through the gap's ends with the motion's own slopes"
    auto = f", Auto: {registry.AUTO_SHORT.get(call.auto_reason, call.auto_reason)}" if call.auto_reason else ""
    inside = f"{call.key_times[0]:g}-{call.key_times[-1]:g}" if len(call.key_times) > 1 else f"{call.key_times[0]:g}"
    report = (f"Filled frames {inside} ({seconds:.2f} s between the keys at {call.first:g} and {call.last:g}) on "
              f"{n} bones of {call.obj.name} with {how} (the {skeleton} skeleton{auto})")
    if removed:
        report += f"; the old keys on {removed} frames inside the gap were replaced"
    if call.gap_model is not None and research_only(call.gap_model):
        report += "; research use only (trained on Human3.6M)"
    extras = (["old keys replaced"] if removed else []) + \
        (["research use only"] if call.gap_model is not None and research_only(call.gap_model) else [])
    status = f"Filled frames {inside} on {n} bones" + (f" ({', '.join(extras)})" if extras else "")
    return {"report": report, "status": status, "first": call.first, "last": call.last, "bones": n,
            "keys": len(call.key_times), "model": call.model_file.name,
            "method": "network" if call.gap_model is not None else "hermite",
            "gap_model": call.gap_model.name if call.gap_model is not None else None,
            "replaced": removed, "timings": timings}


TRANSFORMS = ("rotation_quaternion", "rotation_euler", "rotation_axis_angle", "location")


def gap_in_view(obj, frame, bones=None, scene_fps=None, counted=None):
    """The gap the Fill Gap button fills around `frame` (the current frame): (first, last). The keys
    on either side of the frame where it is inside a gap; else (the frame on a key, or outside the
    keys) the two selected key frames, where just two are selected. New keys come selected (Extend
    Motion's, a script's), so a longer selection is more likely left over than meant, and a
    current frame in a gap is what the animator pointed at. Only the bones' transform curves count
    (of `bones`, names, where given: Selected Only; of `counted`, names, where given: the mapped
    bones); custom properties and objects' keys do not. scene_fps: a selected range longer than
    Fill Gap fills is refused here, saying it was the selection's. obj: an armature with an action
    (api.gap_in_view checks it first)."""
    if bones is not None and not len(bones):
        raise PVREDError("no bones selected: select the bones whose gap to fill, or turn off Selected Only (the PVRED "
                         "panel)")
    times, selected = [], []
    for fc in compat.action_fcurves(obj):
        path = fc.data_path
        if not (path.startswith('pose.bones["') and path.rsplit(".", 1)[-1] in TRANSFORMS):
            continue
        name = path.split('"')[1]
        if (bones is not None and name not in bones) or (counted is not None and name not in counted):
            continue
        kp = fc.keyframe_points
        co = np.empty(2 * len(kp), dtype=np.float64)
        kp.foreach_get("co", co)
        chosen = np.empty(len(kp), dtype=bool)
        kp.foreach_get("select_control_point", chosen)
        times.append(co[0::2])
        selected.append(co[0::2][chosen])
    if not times or not sum(len(t) for t in times):
        raise PVREDError(f"{obj.name} has no bone keys{' on the selected bones' if bones else ''}: there is no gap "
                         f"to fill")
    every = np.unique(np.concatenate(times))
    chosen = np.unique(np.concatenate(selected))
    on_a_key = np.any(np.abs(every - frame) < 1e-6)
    before, after = every[every < frame - 1e-6], every[every > frame + 1e-6]
    if not on_a_key and len(before) and len(after):
        return float(before[-1]), float(after[0])
    if len(chosen) == 2:
        seconds = gap_too_long(chosen[0], chosen[-1], scene_fps) if scene_fps else None
        if seconds is not None:
            raise PVREDError(f"the selected keys span frames {chosen[0]:g} to {chosen[-1]:g} ({seconds:.1f} s): Fill "
                             f"Gap fills at most {MAX_GAP_SECONDS:g} s; select the keys at the two ends of one gap, "
                             f"or put the current frame inside the gap")
        return float(chosen[0]), float(chosen[-1])
    if on_a_key:
        raise PVREDError(f"frame {frame:g} has a key: put the current frame inside a gap between keys, or select the "
                         f"keys at both of its ends (after a fill, its redo panel changes it)")
    past = " (to continue past the last key, use Extend Motion)" if not len(after) else ""
    raise PVREDError(f"frame {frame:g} is not between two keys of {obj.name}: put the current frame inside the "
                     f"gap, or select the keys at both of its ends{past}")
