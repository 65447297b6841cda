"""The summary dict extend_motion returns and its one-line report, built in one place from what
the call planned (api.Call), predicted (the MotionPlan) and wrote (api.Written)."""
import math

from .core.modelfile import research_only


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
        "converted_to_quaternion": [] if target.is_rigify else written.converted,
        "controls": written.converted if target.is_rigify else [], "switched_to_fk": list(written.switched),
        "mapping": target.joint_names_to_bones(),
        "mapping_source": target.source, "unmapped_bones": free,
        "unmapped_mode": o.unmapped, "timings": timings,
        "keyed_bones": [names[b] for b in call.keyed], "replaced_keys": written.replaced,
        "never_keyed_bones": [names[b] for b in call.never_keyed],
        "root_motion": o.root_motion, "blend": o.blend, "marked": o.mark, "still": plan.still,
        "frame_end": written.frame_end,
    }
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
    return summary


def _report_parts(call, plan, written, summary, missing):
    """The report line's parts, in the order the line reads."""
    mf, target, o = call.model_file, call.target, call.options
    parts = [f"Extended {summary['bones']} bones by {call.frames} frames ({summary['seconds']:.1f} s) with PVRED "
             f"{mf.name} ({target.source}) from {summary['observed_seconds']:.1f} s observed"]
    if target.is_rigify:
        parts.append(f"keyed {len(written.converted)} controls")
    if written.switched:
        parts.append(f"switched the {', '.join(written.switched)} from IK to FK at frame {plan.key_times[0]:g}")
    if missing:
        parts.append(f"{len(missing)} model joints have no bone")
    if written.free_bones:
        what = {"keep": "left alone", "hold": "held", "damped": "continued (damped)"}[o.unmapped]
        parts.append(f"{len(written.free_bones)} animated bones outside the mapping {what}: "
                     f"{_shown(summary['unmapped_bones'])}")
    if written.replaced:  # start at the current frame, or an observed range, over later keys: say what went
        parts.append(f"replaced {written.replaced} F-curve keys after frame {call.end:g}")
    if plan.check is not None:
        parts.append(plan.check.summary(max(1, int(math.ceil(call.frames / call.step)))))
    if plan.still:
        parts.append("the pose is held: the character stood still over the last 0.5 s observed")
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


def _bone_parts(call, summary):
    """Which of the mapped bones got keys, and whether the root stayed in place."""
    n_keyed, n_mapped = len(call.keyed), len(call.target.mapped)
    parts = []
    if call.never_keyed:
        parts.append(f"keyed {n_keyed} of the {n_mapped} bones: {len(call.never_keyed)} have no keys in the action "
                     f"and were left as they are ({_shown(summary['never_keyed_bones'])})")
    elif n_keyed < n_mapped:
        parts.append(f"keyed {n_keyed} of the {n_mapped} bones (the others left alone)")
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
