"""Undo in a real Blender window (3.4 under Xvfb): one Extend Motion (or Fill Gap) is one undo step.

xvfb-run -a blender --factory-startup --python undo_check.py -- MODEL OUT.json
Background Blender has no undo stack, so this runs with a window; the work is done from a timer
once the window exists. The operator is called with undo=True, as a click in the UI does.
"""
import json
import os
import sys
import traceback

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)  # a script Blender runs: the repository's packages from this checkout

import bpy

ARGS = sys.argv[sys.argv.index("--") + 1:]


def run():
    model, out = ARGS
    result = {}
    try:
        import numpy as np

        import pvred_blender
        from pvred_blender import api, compat, preview
        from pvred_blender.core import clips
        from tests.blender.blender_helpers import snapshot
        pvred_blender.register()
        bpy.context.scene.render.fps = 25
        obj = api.create_armature(model, name="Rig")
        sample = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz")
        api.keyframe_clip(obj, clips.read_clip(sample, 117)[::2][:60], model)
        bpy.context.view_layer.objects.active = obj
        bpy.ops.ed.undo_push(message="keyed")
        before = snapshot(obj)
        win = bpy.context.window_manager.windows[0]
        # a Dope Sheet in the window: after a click it must be redrawn (operators.tag_redraw)
        win.screen.areas[0].type = "DOPESHEET_EDITOR"
        from pvred_blender import operators
        tagged = []
        real_tag_redraw = operators.tag_redraw

        def recording_tag_redraw(context):
            areas = real_tag_redraw(context)
            tagged.extend(a.type for a in areas)
            return areas
        operators.tag_redraw = recording_tag_redraw
        with bpy.context.temp_override(window=win):
            r = bpy.ops.pvred.extend_motion("EXEC_DEFAULT", True, model="FILE", model_path=model, frames=10)
        operators.tag_redraw = real_tag_redraw
        result["redrawn"] = sorted(set(tagged))
        after = snapshot(bpy.data.objects["Rig"])
        result["finished"] = r == {"FINISHED"}
        result["changed"] = any(len(after[k]) != len(before[k]) for k in before)
        with bpy.context.temp_override(window=win):
            bpy.ops.ed.undo()
        undone = snapshot(bpy.data.objects["Rig"])
        result["restored"] = (undone.keys() == before.keys()
                              and all(np.array_equal(undone[k], before[k]) for k in before))
        # a preview is one undo step too, and so is discarding it
        with bpy.context.temp_override(window=win):
            bpy.ops.pvred.preview_motion("EXEC_DEFAULT", True, model="FILE", model_path=model, frames=10)
            previewed = snapshot(bpy.data.objects["Rig"])
            bpy.ops.pvred.discard_preview("EXEC_DEFAULT", True)
            discarded = snapshot(bpy.data.objects["Rig"])
            bpy.ops.ed.undo()
            back = snapshot(bpy.data.objects["Rig"])
        same = lambda a, b: a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)  # noqa: E731
        result["preview_steps"] = (not same(previewed, before) and same(discarded, before) and same(back, previewed))
        # Fill Gap: keys cut out of the walk (one step), the gap filled (one more), undone
        rig = bpy.data.objects["Rig"]
        preview.apply_preview(rig)  # the undo above brought the preview back
        for fc in compat.action_fcurves(rig):
            for k in range(len(fc.keyframe_points) - 1, -1, -1):
                if 8 < fc.keyframe_points[k].co[0] < 16:
                    fc.keyframe_points.remove(fc.keyframe_points[k], fast=True)
            fc.update()
        bpy.ops.ed.undo_push(message="cut")
        cut = snapshot(rig)
        with bpy.context.temp_override(window=win):
            r = bpy.ops.pvred.fill_gap("EXEC_DEFAULT", True, model="FILE", model_path=model, first_frame=8,
                                       last_frame=16)
            filled = snapshot(bpy.data.objects["Rig"])
            bpy.ops.ed.undo()
        undone = snapshot(bpy.data.objects["Rig"])
        result["fill_step"] = r == {"FINISHED"} and not same(filled, cut) and same(undone, cut)
    except Exception:
        result["error"] = traceback.format_exc()
    with open(out, "w") as f:
        json.dump(result, f)
    sys.stdout.flush()
    os._exit(0)


bpy.app.timers.register(run, first_interval=0.5)
