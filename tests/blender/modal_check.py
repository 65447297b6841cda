"""A click on Extend Motion in a real Blender window (3.4 under Xvfb): the call runs in parts between
window updates (its progress shows), and Esc stops it with nothing changed.

xvfb-run -a blender --factory-startup --enable-event-simulate --python modal_check.py -- MODEL OUT.json
Input is simulated (Window.event_simulate, which needs --enable-event-simulate); the steps run
from an application timer, so the window's event loop runs between them.
"""
import json
import os
import sys
import traceback

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, ROOT)  # a script Blender runs: the repository's packages from this checkout

import bpy

ARGS = sys.argv[sys.argv.index("--") + 1:]
STATE = {"step": 0, "ticks": 0, "result": {}}
FRAMES = 1800  # 30 s at 60 fps with Reduce Keys: several seconds of work, in parts


def _window():
    return bpy.context.window_manager.windows[0]


def _click():
    """Extend Motion as a click invokes it (INVOKE_DEFAULT, undo on)."""
    model = ARGS[0]
    with bpy.context.temp_override(window=_window()):
        return bpy.ops.pvred.extend_motion("INVOKE_DEFAULT", True, model="FILE", model_path=model, frames=FRAMES,
                                           reduce_keys=True)


def _last_key():
    from pvred_blender import compat
    obj = bpy.data.objects["Rig"]
    return float(compat.find_fcurve(obj, obj.pose.bones["root"].path_from_id("location"), 0).keyframe_points[-1].co[0])


def _running():
    from pvred_blender import operators
    return bool(operators._RUNNING)


def setup():
    import pvred_blender
    from pvred_blender import api
    from tests.blender.blender_helpers import cmu_clip, snapshot
    pvred_blender.register()
    bpy.context.scene.render.fps = 60
    obj = api.create_armature(ARGS[0], name="Rig")
    api.keyframe_clip(obj, cmu_clip()[:120], ARGS[0])
    bpy.context.view_layer.objects.active = obj
    STATE["before"], STATE["last_key"] = snapshot(obj), _last_key()
    STATE["frame_end"] = bpy.context.scene.frame_end
    STATE["result"]["first_click"] = sorted(_click())


def unchanged():
    import numpy as np

    from tests.blender.blender_helpers import snapshot
    now, before = snapshot(bpy.data.objects["Rig"]), STATE["before"]
    return (now.keys() == before.keys() and all(np.array_equal(now[k], before[k]) for k in before)
            and not len(bpy.context.scene.timeline_markers) and bpy.context.scene.frame_end == STATE["frame_end"])


def step():
    """One state per timer call; returns the seconds to the next, or None when done."""
    s, result = STATE["step"], STATE["result"]
    if s == 0:
        setup()
    elif s == 1:  # the call is running: Esc
        result["running_before_esc"] = _running()
        _window().event_simulate(type="ESC", value="PRESS")
        _window().event_simulate(type="ESC", value="RELEASE")
    elif s == 2:
        result["stopped_by_esc"] = not _running()
        result["nothing_changed"] = unchanged()
        result["second_click"] = sorted(_click())
    else:  # wait for the second click to finish, counting the window updates it took
        if _running() and STATE["ticks"] < 600:
            STATE["ticks"] += 1
            return 0.05
        result["ticks"] = STATE["ticks"]
        result["keyed_frames"] = _last_key() - STATE["last_key"]
        return None
    STATE["step"] += 1
    return 0.3


def run():
    try:
        wait = step()
        if wait is not None:
            return wait
    except Exception:
        STATE["result"]["error"] = traceback.format_exc()
    with open(ARGS[1], "w") as f:
        json.dump(STATE["result"], f)
    sys.stdout.flush()
    os._exit(0)


bpy.app.timers.register(run, first_interval=0.5)
