"""The README's screenshots, made in Blender 3.4 with a window under Xvfb:
xvfb-run -a -s "-screen 0 1200x800x24" blender --factory-startup --python docs/screenshots.py -- docs/img

A CMU armature playing the shipped walk, extended by the sidebar's Extend Motion; then the
window with the Dope Sheet (its PVRED sidebar, the predicted keys typed Generated/Jitter, the
PVRED marker) and the 3D viewport's Pose menu open. Work runs from timers, one step per redraw.
"""
import os
import sys
import traceback

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy  # noqa: E402  (after the path: the package is imported from this checkout)

OUT = os.path.abspath(sys.argv[sys.argv.index("--") + 1] if "--" in sys.argv else os.path.join(ROOT, "docs", "img"))
STATE = {"step": 0}


def _areas():
    win = bpy.context.window_manager.windows[0]
    return win, win.screen.areas


def _override(area=None):
    win, _ = _areas()
    region = None if area is None else next(r for r in area.regions if r.type == "WINDOW")
    return bpy.context.temp_override(window=win, area=area, region=region) if area else \
        bpy.context.temp_override(window=win)


def _largest(areas, kind):
    return max((a for a in areas if a.type == kind), key=lambda a: a.width * a.height)


def setup():
    bpy.ops.wm.read_factory_settings()  # also closes the splash screen
    bpy.context.preferences.view.show_splash = False
    import pvred_blender
    pvred_blender.register()
    win, _ = _areas()
    win.workspace = bpy.data.workspaces["Animation"]  # a 3D viewport over a Dope Sheet


def add_walker():
    """The CMU armature, not animated yet: the Dope Sheet's sidebar shows the PVRED tab (3.4
    cannot pick a sidebar tab from Python, and an action adds an Action tab before it)."""
    from pvred_blender import api
    scene = bpy.context.scene
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob)
    scene.render.fps = 60
    obj = api.create_armature("cmu", name="Walker")
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    win, areas = _areas()
    viewport, dopesheet = _largest(areas, "VIEW_3D"), _largest(areas, "DOPESHEET_EDITOR")
    dopesheet.spaces[0].show_region_ui = True
    STATE.update(obj=obj, viewport=viewport, dopesheet=dopesheet)
    scene.pvred.frames = 60
    scene.pvred.reduce_keys = True


def keyframe_and_extend():
    from pvred_blender import api
    from pvred_blender.core import clips
    scene, obj, dopesheet = bpy.context.scene, STATE["obj"], STATE["dopesheet"]
    sample = os.path.join(ROOT, "pvred_blender", "samples", "cmu_walking_5.txt.gz")
    last = api.keyframe_clip(obj, clips.read_clip(sample, 117)[::2][:90], "cmu")
    scene.frame_start, scene.frame_end = 1, int(last) + 60
    with _override(dopesheet):
        bpy.ops.pvred.extend_motion()
    scene.frame_set(int(last) + 20)
    bpy.context.view_layer.update()


def frame_views():
    """Once the new pose is evaluated: the viewport on the walker, the Dope Sheet on every key."""
    STATE["dopesheet"].spaces[0].dopesheet.show_only_selected = False
    with _override(STATE["viewport"]):
        bpy.ops.view3d.view_selected()
    with _override(STATE["dopesheet"]):
        bpy.ops.action.view_all()


def print_labels_cut(area):
    """The sidebar's setting labels wider than their column at the sidebar's width (its default
    here), printed for tests/test_blender.py."""
    from tests.blender.blender_helpers import labels_cut
    region = next(r for r in area.regions if r.type == "UI")
    cut = labels_cut(region.width, bpy.context.preferences.system.ui_scale)
    print(f"sidebar width {region.width} px; labels cut: {cut or 'none'}")


def shoot(name, area=None):
    """The whole window, or one area (smaller files)."""
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, name)
    with _override(area):
        if area is None:
            bpy.ops.screen.screenshot(filepath=path)
        else:
            bpy.ops.screen.screenshot_area(filepath=path)
    print("wrote", path)


def step():
    try:
        s = STATE["step"]
        STATE["step"] += 1
        if s == 0:
            setup()
        elif s == 1:
            add_walker()
        elif s == 2:  # the tall viewport as a Dope Sheet for a moment: the whole panel in view
            STATE["viewport"].type = "DOPESHEET_EDITOR"
            STATE["viewport"].spaces[0].show_region_ui = True
        elif s == 3:
            print_labels_cut(STATE["viewport"])
            shoot("panel.png", STATE["viewport"])
            STATE["viewport"].type = "VIEW_3D"
        elif s == 4:
            keyframe_and_extend()
        elif s == 5:
            frame_views()
        elif s == 7:
            shoot("predicted_keys.png", STATE["dopesheet"])
        elif s == 8:
            with _override(STATE["viewport"]):
                bpy.ops.object.mode_set(mode="POSE")
                bpy.ops.wm.call_menu(name="VIEW3D_MT_pose")
        elif s == 10:
            shoot("pose_menu.png")
        elif s > 10:
            sys.stdout.flush()
            os._exit(0)
    except Exception:
        traceback.print_exc()
        sys.stdout.flush()
        os._exit(1)
    return 1.0


bpy.app.timers.register(step, first_interval=1.0, persistent=True)  # survives the factory reset
