"""The summary dict extend_motion returns and its one-line report, built in one place from what
the call planned (extension_call.Call), predicted (the MotionPlan) and wrote (extension_call.Written)."""
import math
import os

from .core.modelfile import research_only
from .registry import AUTO_SHORT, MODELS_DIR


def _shown(names, limit=4):
    return ", ".join(names[:limit]) + (", ..." if len(names) > limit else "")


def summary_of(call, plan, written, timings):
    """The dict extend_motion returns; summary["report"] is the line the operator shows."""
    mf, target, o = call.model_file, call.target, call.options
    skel = target.skeleton
    seconds = call.frames / call.fps
    n_bones = len(target.mapped)
    missing = [skel.joint_names[j] for j, b in enumerate(target.joint_bones) if b is None]
    observed_seconds = call.n_observed / mf.meta["fps"]
    free = [pb.name for pb in written.free_bones]
    names = target.rig.names
    summary = {
        "bones": n_bones, "frames": call.frames, "seconds": seconds, "model": mf.name,
        "first_frame": float(plan.key_times[0]), "last_frame": float(plan.key_times[-1]),
        "keyed_frames": len(plan.key_times), "observed": call.n_observed, "observed_seconds": observed_seconds,
        "unmapped_joints": missing,
        "controls": list(written.controls), "switched_to_fk": list(written.switched),
        "mapping": target.joint_names_to_bones(),
        "mapping_source": target.source, "unmapped_bones": free,
        "unmapped_mode": o.unmapped, "timings": timings,
        "keyed_bones": [names[b] for b in call.keyed], "replaced_keys": written.replaced,
        "never_keyed_bones": [names[b] for b in call.never_keyed],
        "root_motion": o.root_motion, "blend": o.blend, "marked": o.mark, "still": plan.still,
        "frame_end": written.frame_end,
    }
    if plan.fallback is not None:  # a long extension: what it eased into past the measured horizon
        f, fps = plan.fallback, mf.meta["fps"]
        summary["long_run"] = {"kind": f.kind, "from_seconds": f.start / fps, "ease_seconds": f.ease / fps,
                               "period_seconds": f.period / fps if f.kind == "loop" else None}
    if plan.check is not None:
        summary["self_check"] = {"cuts": plan.check.cuts, "network_weight": plan.check.weights_for(
            len(plan.check.weights))[:, 0].tolist(), "model_fps": plan.check.fps}
    if o.reduce and not target.is_rigify:
        kept, of = written.reduction
        summary["reduced_keys"] = {"kept": kept, "of": of, "tolerance_degrees": o.reduce}
    in_place = o.root_motion == "in_place"
    summary["moving_root_parents"] = written.moving_parents
    summary["travel_continued_on"] = [] if in_place else written.travelling
    summary["overridden_bones"] = call.overridden
    if call.auto_reason is not None:
        summary["auto_reason"] = call.auto_reason
    summary["licence"] = mf.meta.get("licence")
    summary["report"] = "; ".join(_report_parts(call, plan, written, summary, missing))
    summary["status"] = status_line(call, plan, written)
    return summary


STATUS_LIMIT = 100  # characters: what Blender's status bar shows of a report without cutting it
PREFIX_ROOM = len("Preview: ")  # left free for preview.preview_motion's prefix
MODEL_NAMES = {"cmu": "CMU", "cmu_extra": "CMU + Extra", "h36m": "Human3.6M", "humanoid": "Humanoid"}


def model_label(mf):
    """The model as an animator reads it: a bundled one by its data ("the CMU model"), a file by
    its name ("model my_take.npz")."""
    path = os.path.abspath(mf.path) if mf.path else ""
    if os.path.dirname(path) == os.path.abspath(MODELS_DIR) and mf.name in MODEL_NAMES:
        return f"the {MODEL_NAMES[mf.name]} model"
    name = os.path.basename(path) or mf.name
    return f"model {name if len(name) <= 24 else name[:21] + '...'}"


def status_line(call, plan, written):
    """The status bar's line, at most STATUS_LIMIT characters: what was extended, by how long and
    with which model (and why, under Auto); the rest is the full report's."""
    n_keyed, n_mapped = len(call.keyed), len(call.target.mapped)
    if call.target.is_rigify:
        what = f"{len(written.controls)} Rigify controls"
    else:
        what = f"{n_keyed} bones" if n_keyed == n_mapped else f"{n_keyed} of {n_mapped} bones"
    limit = STATUS_LIMIT - PREFIX_ROOM
    line = f"Extended {what} by {_seconds(call.frames / call.fps)} with {model_label(call.model_file)}"
    extras = []
    if call.auto_reason is not None:
        extras.append("Auto: " + AUTO_SHORT.get(call.auto_reason, "other skeleton"))
    if research_only(call.model_file):
        extras.append("research use only")
    if plan.still:
        extras.append("pose held")
    if plan.fallback is not None:
        extras.append(f"{'loops' if plan.fallback.kind == 'loop' else 'holds'} after "
                      f"{plan.fallback.start / call.model_file.meta['fps']:.0f} s")
    while extras and len(line) + len(", ".join(extras)) + 3 > limit:
        extras.pop()
    line += f" ({', '.join(extras)})" if extras else ""
    return line if len(line) <= limit else line[:limit - 3] + "..."


def _seconds(seconds):
    """A duration for the report: tenths of a second, hundredths under 0.1 s (one frame is not 0.0 s)."""
    return f"{seconds:.2f} s" if seconds < 0.095 else f"{seconds:.1f} s"


def _report_parts(call, plan, written, summary, missing):
    """The report line's parts, in the order the line reads."""
    mf, target, o = call.model_file, call.target, call.options
    n_keyed, n_mapped = len(call.keyed), len(target.mapped)
    what = f"{len(written.controls)} Rigify controls (moving {n_mapped} bones)" if target.is_rigify else \
        f"{n_mapped} bones" if n_keyed == n_mapped else f"{n_keyed} of the {n_mapped} mapped bones"
    frames = f"{call.frames} frame{'' if call.frames == 1 else 's'} ({_seconds(summary['seconds'])})"
    parts = [f"Extended {what} by {frames} with {model_label(mf)} "
             f"(bones found by {_readable_source(target.source)}) from {summary['observed_seconds']:.1f} s observed "
             f"(the network's context)"]
    if written.switched:
        parts.append(f"switched the {', '.join(written.switched)} from IK to FK at frame {plan.key_times[0]:g}")
    if missing:
        parts.append(f"{len(missing)} of the model's {mf.skeleton.n_joints} joints have no bone on this rig "
                     f"({_shown(missing)}): the others carry the motion")
    if written.free_bones:
        what = {"keep": "left alone", "hold": "held", "damped": "continued (damped)"}[o.unmapped]
        n_free = len(written.free_bones)
        parts.append(f"{n_free} animated bone{'' if n_free == 1 else 's'} outside the mapping {what}: "
                     f"{_shown(summary['unmapped_bones'])}")
    if written.replaced:  # start at the current frame, or an observed range, over later keys: say what went
        parts.append(f"replaced {written.replaced} F-curve keys after frame {call.end:g}")
    if plan.check is not None:
        parts.append(plan.check.summary(max(1, int(math.ceil(call.frames / call.step)))))
    if plan.still:
        parts.append("the pose is held: the character stood still over the last 0.5 s observed")
    if plan.fallback is not None:
        parts.append(plan.fallback.phrase(mf.meta["fps"]))
    parts += _bone_parts(call, summary)
    if o.blend * call.fps:
        parts.append(f"blended in over {o.blend:g} s")
    if o.reduce and not target.is_rigify:
        kept, of = written.reduction
        parts.append(f"kept {kept} of {of} rotation keys (within {o.reduce:g}\u00b0)")
    parts += _travel_parts(call, written)
    if call.overridden:
        parts.append(f"warning: constraints on {len(call.overridden)} mapped bones may override the new keys "
                     f"({_shown(call.overridden)})")
    if research_only(mf):
        parts.append(f"the {mf.name} model is for research use only (trained on Human3.6M motion)")
    if call.auto_reason is not None:
        parts.append(f"Auto chose {mf.name}: {call.auto_reason}")
    return parts


PRESET_WORDS = {"dataset": "the model's joint names", "mixamo": "Mixamo names", "cmu_bvh": "CMU BVH names",
                "rigify": "Rigify names"}


def _readable_source(source):
    """summary["mapping_source"] in an animator's words ("preset mixamo": "Mixamo names")."""
    if source.startswith("preset "):
        return PRESET_WORDS.get(source[len("preset "):], source)
    return source


def _bone_parts(call, summary):
    """Which of the mapped bones got keys, and whether the root stayed in place."""
    n_keyed, n_mapped = len(call.keyed), len(call.target.mapped)
    parts = []
    if call.never_keyed:
        parts.append(f"{len(call.never_keyed)} mapped bones have no keys in the action and were left as they are "
                     f"({_shown(summary['never_keyed_bones'])})")
    elif n_keyed < n_mapped:
        parts.append(f"the other {n_mapped - n_keyed} mapped bones were left alone")
    if call.options.root_motion == "in_place" and call.target.root_bone in call.keyed:
        parts.append("root kept in place")
    return parts


def _travel_parts(call, written):
    """The travel of moving parents above the root bone: continued, or a warning that it is not."""
    if call.options.root_motion == "in_place":
        return []
    root = call.target.rig.names[call.target.root_bone]
    parts = []
    if written.travelling:
        parts.append(f"the travel of {', '.join(written.travelling)} above the root bone {root} continued "
                     f"straight on at its mean speed over the last second observed")
    if written.not_continued:
        verb = "moves and is" if len(written.not_continued) == 1 else "move and are"
        parts.append(f"warning: {', '.join(written.not_continued)} above the root bone {root} {verb} not "
                     f"continued (not selected, or below another bone): the character's travel after "
                     f"the seam is not predicted")
    return parts
