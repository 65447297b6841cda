"""Preview: Extend Motion and Fill Gap that can be taken back (the batch API; the operators are
thin wrappers).

preview_motion (preview_fill for Fill Gap) keys into the armature's own action, so it plays in
every editor and viewport as the real thing would, after keeping a copy of the action as it was
(with a fake user, named in the object's PREVIEW_KEY property) and of each pose bone's rotation
mode (Discard puts them back whatever changed them). apply_preview forgets the copy;
discard_preview puts it back under the original name, restores the rotation modes, removes the
marker the preview made and the bone list it stored (when the armature had none). Each is one
operator call, so one undo step.
"""
import json

import bpy

from . import compat, rig
from .core.errors import PVREDError

PREVIEW_KEY = "pvred_preview"


def pending(obj):
    """The object's pending preview ({"backup", "action", "modes", "marker"}) or None."""
    text = obj.get(PREVIEW_KEY) if obj is not None else None
    return json.loads(text) if isinstance(text, str) else None


def preview_motion(obj, frames, *, context=None, options=None, **settings):
    """Extend Motion (api.extend_motion's arguments) with a way back; returns its summary."""
    import pvred_blender.api as api  # the one package the operators and batch mode share
    return api.run_steps(preview_steps(obj, frames, context=context, options=options, **settings))


def preview_steps(obj, frames, *, context=None, options=None, **settings):
    """preview_motion as api.extension_steps' generator: stopped early, it leaves nothing behind
    (the action's copy is removed)."""
    import pvred_blender.api as api
    return previewed(obj, lambda: api.extension_steps(obj, frames, context=context, options=options, **settings),
                     context)


def preview_fill(obj, first, last, *, context=None, options=None, **settings):
    """Fill Gap (api.fill_gap's arguments) with a way back; returns its summary."""
    import pvred_blender.api as api
    return api.run_steps(preview_fill_steps(obj, first, last, context=context, options=options, **settings))


def preview_fill_steps(obj, first, last, *, context=None, options=None, **settings):
    """preview_fill as api.fill_steps' generator."""
    import pvred_blender.api as api
    return previewed(obj, lambda: api.fill_steps(obj, first, last, context=context, options=options, **settings),
                     context, "fill")


def previewed(obj, make_steps, context=None, doing="extend"):
    """The steps of a call that keys the armature's action (make_steps() makes them), run after
    keeping a copy of the action to go back to."""
    import pvred_blender.api as api
    if pending(obj) is not None:
        raise PVREDError(f"{obj.name} already shows a preview: apply or discard it first")
    api.check_object(obj, doing=doing)
    action = obj.animation_data.action
    backup = action.copy()
    backup.use_fake_user = True
    backup.name = f"{action.name} (before PVRED preview)"
    modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    stored = getattr(obj, "pvred_mapping", None)
    had_list = stored is not None and len(stored.pairs) > 0
    # what Discard puts back (the call may move the scene's End frame, and it moves the PVRED
    # marker an earlier extension left), the new marker once known
    scene = (context or bpy.context).scene
    state = {"backup": backup.name, "action": action.name, "modes": modes, "marker": None,
             "fake_user": action.use_fake_user, "had_list": had_list, "frame_end": scene.frame_end,
             "markers_before": [m.frame for m in scene.timeline_markers if m.name == "PVRED"]}
    try:
        summary = yield from make_steps()
    except (PVREDError, GeneratorExit):
        bpy.data.actions.remove(backup)  # refused or stopped before writing: nothing to take back
        raise
    except Exception:  # failed while writing: put the action back as it was, then report
        obj[PREVIEW_KEY] = json.dumps(state)
        discard_preview(obj, context=context)
        raise
    state["marker"] = int(summary["first_frame"]) if summary.get("marked") else None
    obj[PREVIEW_KEY] = json.dumps(state)
    summary["report"] = "Preview: " + summary["report"] + "; apply or discard it in the PVRED panel"
    summary["status"] = "Preview: " + summary["status"]  # report.status_line leaves room for this
    return summary


def _take(obj):
    state = pending(obj)
    if state is None:
        raise PVREDError(f"{obj.name if obj else 'nothing'}: no preview to apply or discard")
    backup = bpy.data.actions.get(state["backup"])
    if backup is None:
        del obj[PREVIEW_KEY]
        raise PVREDError(f"{obj.name}: the preview's copy of the action ({state['backup']}) is gone; "
                         f"the keys stay as they are")
    return state, backup


def apply_preview(obj):
    """Keep the previewed keys; returns the report line."""
    state, backup = _take(obj)
    bpy.data.actions.remove(backup)
    del obj[PREVIEW_KEY]
    return f"Applied the PVRED preview on {obj.name}"


def discard_preview(obj, *, context=None):
    """Put the action back as it was before the preview; returns the report line."""
    state, backup = _take(obj)
    extended = obj.animation_data.action
    if extended is None or extended.name != state["action"]:
        raise PVREDError(f"{obj.name} plays another action now ({extended.name if extended else 'none'}): assign "
                         f"{state['action']} back to discard its preview, or apply it")
    compat.play_instead(obj, backup)
    if extended is not None:
        extended.use_fake_user = False  # an animator's protected action: its copy takes the flag back below
        if extended.users == 0:
            bpy.data.actions.remove(extended)
    backup.use_fake_user = bool(state.get("fake_user", False))
    backup.name = state["action"]
    for name, mode in state["modes"].items():
        if name in obj.pose.bones:
            obj.pose.bones[name].rotation_mode = mode
    scene = (context or bpy.context).scene
    if state.get("frame_end") is not None:
        scene.frame_end = state["frame_end"]
    markers = scene.timeline_markers
    for m in [m for m in markers if m.name == "PVRED" and m.frame == state["marker"]][:1]:
        markers.remove(m)
    for frame in state.get("markers_before", []):  # the earlier extensions' markers the call took away
        if not any(m.name == "PVRED" and m.frame == frame for m in markers):
            markers.new("PVRED", frame=int(frame))
    if not state.get("had_list", True):  # the bone list the run stored goes too
        rig.clear_mapping(obj)
    del obj[PREVIEW_KEY]
    return f"Discarded the PVRED preview on {obj.name}: its action is as it was"
